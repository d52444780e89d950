"""CQ(lambda): linguistic commands and switching logic against the NumPy reference, and
whole runs on the bag-shaking task against Q(lambda)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.advisors import linguistic as ling
from hrljax.advisors.linguistic import LinguisticAdvisor
from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.types import EnvSpec, EpisodeContext
from hrljax.envs.bag_shake import KinematicBagShake
from hrljax.learners.cq_lambda import CQLambda, apply_commands
from hrljax.learners.q_lambda import QLambda
from hrljax.reference.cq_lambda_numpy import SwitchingNumpy, apply_advice
from hrljax.trials.episodic import EpisodicTrial

SPEC = EnvSpec(19, 19)
EXPERT = np.array([[3, 1, 4], [2, 4, 0]])  # Sec. 5, written out: centre +10/-10/+50 %, swing keep/+50/-50 %


def leaves(component, **over):
    return component.schema.leaves(**over)


def hand_q(seed=0):
    """A 19 x 19 table with positive, negative and zero entries (and a -0.0)."""
    rng = np.random.default_rng(seed)
    q = rng.integers(-4, 12, size=(19, 19)).astype(np.float32) / 4.0
    q[rng.random((19, 19)) < 0.3] = 0.0
    q[0, 7] = -0.0
    return q


# -- linguistic commands --------------------------------------------------------------


@pytest.mark.parametrize("centre_control", ["outward", "return"])
@pytest.mark.parametrize("floor", [0.0, 0.75])
def test_each_command_matches_numpy(centre_control, floor):
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5})
    hp = leaves(learner, centre_control=centre_control, advice_floor=floor)
    q = hand_q(1)
    run = jax.jit(apply_commands)
    for row in range(2):
        for axis in range(3):
            for option in range(5):
                advice = np.full((2, 3), ling.KEEP)
                advice[row, axis] = option
                got, delta = run(jnp.asarray(q), jnp.asarray(advice, jnp.int32), hp)
                want, want_delta = apply_advice(q, advice, floor=floor, centre_control=centre_control)
                np.testing.assert_allclose(np.asarray(got), want, rtol=1e-6, atol=1e-7)
                np.testing.assert_allclose(np.asarray(delta), want_delta, rtol=1e-6, atol=1e-7)
    rng = np.random.default_rng(2)
    for _ in range(20):  # whole grids of six commands at once
        advice = rng.integers(0, 5, size=(2, 3))
        got, _ = run(jnp.asarray(q), jnp.asarray(advice, jnp.int32), hp)
        want, _ = apply_advice(q, advice, floor=floor, centre_control=centre_control)
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-6, atol=1e-7)


def test_commands_change_the_pairs_section_4_3_names():
    """Checked by hand on a table of ones (state indices from Table 1: C=0, X 1-6, Y 7-12, Z 13-18)."""
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5})
    ones = jnp.ones((19, 19), jnp.float32)

    def only(row, axis, option, **kw):
        advice = np.full((2, 3), ling.KEEP)
        advice[row, axis] = option
        q, _ = apply_commands(ones, jnp.asarray(advice, jnp.int32), leaves(learner, **kw))
        q = np.asarray(q)
        return {(int(s), int(a)): round(float(q[s, a]), 6) for s, a in zip(*np.nonzero(q != 1.0))}

    # Swing Y, significantly increase: the six moves to the mirror state, +50 %
    assert only(1, 1, 4) == {(7, 12): 1.5, (8, 11): 1.5, (9, 10): 1.5, (10, 9): 1.5, (11, 8): 1.5, (12, 7): 1.5}
    # Swing Z, slightly decrease
    assert only(1, 2, 1) == {(13, 18): 0.9, (14, 17): 0.9, (15, 16): 0.9, (16, 15): 0.9, (17, 14): 0.9, (18, 13): 0.9}
    # Centre X, slightly decrease: from the centre to the six X states (Sec. 4.3) ...
    assert only(0, 0, 1) == {(0, s): 0.9 for s in range(1, 7)}
    # ... or, in the reading of Sec. 5, from the six X states back to the centre
    assert only(0, 0, 1, centre_control="return") == {(s, 0): 0.9 for s in range(1, 7)}
    # the fractions are settings
    assert only(0, 2, 4, significant=0.25) == {(0, s): 1.25 for s in range(13, 19)}


def test_zero_and_negative_entries():
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5})
    q = jnp.zeros((19, 19), jnp.float32).at[7, 12].set(-2.0).at[8, 11].set(4.0)
    advice = jnp.asarray([[2, 2, 2], [2, 4, 2]], jnp.int32)  # swing Y +50 %
    out, _ = apply_commands(q, advice, leaves(learner))
    assert float(out[7, 12]) == -1.0  # "increase" makes a negative value less negative
    assert float(out[8, 11]) == 6.0
    assert float(out[9, 10]) == 0.0  # relative rule: a zero entry stays zero
    out, _ = apply_commands(q, advice, leaves(learner, advice_floor=2.0))
    assert float(out[9, 10]) == 1.0  # 0 + 0.5 * max(0, 2)
    assert float(out[7, 12]) == -1.0 and float(out[8, 11]) == 6.0
    down = jnp.asarray([[2, 2, 2], [2, 0, 2]], jnp.int32)  # swing Y -50 %
    out, _ = apply_commands(q, down, leaves(learner))
    assert float(out[7, 12]) == -3.0 and float(out[8, 11]) == 2.0


def test_keep_everywhere_leaves_q_bit_for_bit():
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5})
    q = jnp.asarray(hand_q(3))
    out, delta = apply_commands(q, jnp.full((2, 3), ling.KEEP, jnp.int32), leaves(learner, advice_floor=1.0))
    assert np.asarray(out).tobytes() == np.asarray(q).tobytes()
    assert not np.any(np.asarray(delta))


# -- switching logic, driven through the hooks with hand-made rewards --------------------


class SpyAdvisor(LinguisticAdvisor):
    """The expert, recording in its state the episodes at which it was consulted."""

    def init(self, key, aparams):
        return {"inner": super().init(key, aparams), "seen": jnp.zeros(64, bool)}

    def advise(self, key, astate, context, aparams):
        advice, inner = super().advise(key, astate["inner"], context, aparams)
        return advice, {"inner": inner, "seen": astate["seen"].at[context.episode].set(True)}


def drive(settings, rewards, learning=0.25, q0=None):
    """Run the episode hooks over ``rewards`` with the NumPy reference beside them.

    Between the hooks Q is changed by a hand-made "learning" increment, so that the back-up
    can be seen to keep what was learned and remove only the advice.
    """
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 8}).bind(SpyAdvisor({}))
    advisor = SpyAdvisor({})
    hp = dict(leaves(learner, **settings), advisor=leaves(advisor, kind="expert"))
    ref = SwitchingNumpy(
        N=settings.get("window", 5), R_bar=settings.get("success_reward", 20.0),
        Lambda=settings.get("performance_threshold", 0.6), K=settings.get("forced_autonomous", 10),
        adaptive=settings.get("adaptive", False), epsilon=settings.get("adapt_epsilon", 0.1),
        backup=settings.get("backup", False), cooldown=settings.get("backup_cooldown", 1),
    )
    cs = learner.init(jax.random.key(0), SPEC, hp)
    q0 = hand_q(4) if q0 is None else q0
    cs = cs.replace(ql=cs.ql.replace(q=jnp.asarray(q0)))
    q_ref = np.asarray(q0, np.float64)
    bump = np.zeros((19, 19), np.float32)
    bump[0, 10], bump[10, 9] = learning, 2 * learning
    begin, end = jax.jit(learner.begin_episode), jax.jit(learner.end_episode)
    rows = []
    for n, reward in enumerate(rewards):
        ctx = EpisodeContext(jnp.int32(n), len(rewards))
        d = ref.decide(n)
        cs = begin(jax.random.key(n), cs, ctx, hp)
        delta = None
        if d["advised"]:
            q_ref, delta = apply_advice(q_ref, EXPERT)
        np.testing.assert_allclose(np.asarray(cs.ql.q), q_ref, rtol=1e-6, atol=1e-6)
        cs = cs.replace(ql=cs.ql.replace(q=cs.ql.q + bump))
        q_ref = q_ref + bump
        cs, m = end(jax.random.key(n), cs, ctx, {"reward": jnp.float32(reward)}, hp)
        q_ref, backed = ref.finish(n, reward, q_ref, delta)
        np.testing.assert_allclose(np.asarray(cs.ql.q), q_ref, rtol=1e-6, atol=1e-6)
        row = {k: float(v) for k, v in m.items()}
        assert row["advised"] == float(d["advised"]), (n, row, d)
        assert row["l_ave"] == pytest.approx(d["l_ave"]), (n, row, d)
        assert row["lambda_threshold"] == pytest.approx(d["lambda"]), (n, row, d)
        assert row["backup"] == float(backed), (n, row, d)
        rows.append(row)
    seen = np.asarray(cs.astate["seen"])[: len(rewards)]
    advised = np.array([r["advised"] for r in rows], bool)
    np.testing.assert_array_equal(seen, advised)  # consulted exactly in the advised episodes
    return rows


REWARDS = [0, 0, 25, 0, 30, 0, 0, 21, 40, 35, 0, 30, 20, 45, 50, 0, 0, 10, 60, 70, 55, 0, 5, 80, 90]


@pytest.mark.parametrize("settings", [
    {},
    {"window": 3, "forced_autonomous": 2, "performance_threshold": 0.5},
    {"window": 2, "forced_autonomous": 0, "performance_threshold": 0.9, "success_reward": 24.0},
    {"window": 3, "forced_autonomous": 4, "adaptive": True},
    {"window": 2, "forced_autonomous": 0, "adaptive": True, "adapt_epsilon": 0.6},
    {"window": 3, "forced_autonomous": 2, "backup": True},
    {"window": 4, "forced_autonomous": 3, "backup": True, "backup_cooldown": 2, "adaptive": True},
    # a negative R-bar before the window fills: the episodes before the first are failures
    # (the buffer's zeros counted as successes and no one was asked)
    {"window": 4, "forced_autonomous": 1, "success_reward": -5.0},
])
def test_switching_matches_numpy(settings):
    rows = drive(settings, REWARDS)
    advised = [r["advised"] for r in rows]
    assert 0 < sum(advised) < len(rows)  # the sequence exercises both modes
    if settings.get("backup"):
        assert sum(r["backup"] for r in rows) > 0


def test_never_consulted_while_l_ave_high_or_forced():
    rows = drive({"window": 3, "forced_autonomous": 6}, REWARDS)
    for n, r in enumerate(rows):
        if n < 6 or r["l_ave"] >= 0.6:
            assert r["advised"] == 0.0, n
        else:
            assert r["advised"] == 1.0, n


def test_adaptive_lambda_on_a_hand_made_sequence():
    """Fig. 10 with N = 2, K = 2, epsilon 0.1, R-bar 20, worked through by hand.

    e0, e1 fail (init); Lambda = (1 + 0) / 2. e2 advised, succeeds: L = 0.5 >= 0.5, to
    autonomous. e3, e4 succeed: L = 1, 1 (flat for N episodes): converged, Lambda = 1,
    semi-autonomous. e5: L = 1 is not < 1, not advised; fails. e6, e7 advised, fail:
    L = 0, 0 flat for N episodes of the phase: stop. e8, e9 autonomous.
    """
    rewards = [0, 0, 30, 30, 30, 0, 0, 0, 0, 0]
    rows = drive({"window": 2, "forced_autonomous": 2, "adaptive": True, "adapt_epsilon": 0.1}, rewards)
    assert [r["advised"] for r in rows] == [0, 0, 1, 0, 0, 0, 1, 1, 0, 0]
    assert [r["lambda_threshold"] for r in rows] == pytest.approx([0.6, 0.6, 0.5, 0.5, 0.5, 1, 1, 1, 1, 1])
    assert [r["adapt_phase"] for r in rows] == [0, 0, 1, 2, 2, 1, 1, 1, 3, 3]
    assert [r["l_ave"] for r in rows] == pytest.approx([0, 0, 0, 0.5, 1, 1, 0.5, 0, 0, 0])


def test_backup_on_a_hand_made_sequence():
    """N = 2, K = 2: e2 is advised (L = 0.5) after rewards 30, 10 (mean 20) and scores 5:
    its advice is erased and e3 is autonomous (cool-down), although L = 0 then. e4 is
    advised and scores 50 > mean(10, 5): kept."""
    q0 = np.zeros((19, 19), np.float32)
    q0[0, 1:] = 4.0
    q0[7:13, 0] = 2.0
    for s, m in [(7, 12), (8, 11), (9, 10), (10, 9), (11, 8), (12, 7)]:
        q0[s, m] = 8.0
    settings = {"window": 2, "forced_autonomous": 2, "backup": True, "performance_threshold": 0.6}
    rows = drive(settings, [30, 10, 5, 10, 50], learning=0.5, q0=q0)
    assert [r["advised"] for r in rows] == [0, 0, 1, 0, 1]
    assert [r["backup"] for r in rows] == [0, 0, 1, 0, 0]
    assert rows[3]["l_ave"] == 0.0


def test_backup_restores_q_but_keeps_learning():
    """After the reverted episode Q is the table before the advice plus what was learned."""
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 2}).bind(LinguisticAdvisor({}))
    hp = dict(leaves(learner, window=2, forced_autonomous=0, backup=True),
              advisor=leaves(LinguisticAdvisor({}), kind="expert"))
    q0 = jnp.full((19, 19), 3.0, jnp.float32)
    cs = learner.init(jax.random.key(1), SPEC, hp)
    cs = cs.replace(ql=cs.ql.replace(q=q0), rewards=cs.rewards.at[:2].set(jnp.asarray([40.0, 0.0])))
    ctx = EpisodeContext(jnp.int32(5), 50)
    cs = learner.begin_episode(jax.random.key(2), cs, ctx, hp)
    assert bool(cs.advised) and float(cs.ql.q[9, 10]) == 4.5  # swing Y +50 % applied
    learned = jnp.zeros((19, 19), jnp.float32).at[9, 10].set(1.0).at[0, 3].set(-0.5)
    cs = cs.replace(ql=cs.ql.replace(q=cs.ql.q + learned))
    cs, m = learner.end_episode(jax.random.key(2), cs, ctx, {"reward": jnp.float32(5.0)}, hp)
    assert float(m["backup"]) == 1.0
    np.testing.assert_allclose(np.asarray(cs.ql.q), np.asarray(q0 + learned), rtol=1e-6)
    assert int(cs.cooldown) == 1


def test_greedy_when_advised():
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5}).bind(LinguisticAdvisor({}))
    ap = leaves(LinguisticAdvisor({}))
    for flag, index, want in [(True, 20, 0.0), (False, 20, 0.1), (True, 3, 0.1)]:
        hp = dict(leaves(learner, greedy_when_advised=flag), advisor=ap)
        cs = learner.init(jax.random.key(0), SPEC, hp)
        cs = learner.begin_episode(jax.random.key(1), cs, EpisodeContext(jnp.int32(index), 50), hp)
        assert bool(cs.advised) == (index >= 10)
        assert float(cs.ql.epsilon) == pytest.approx(want)


# -- bad inputs --------------------------------------------------------------------------


def test_bad_inputs_are_spec_errors():
    learner = CQLambda({"trace_capacity": 8, "window_capacity": 5})
    with pytest.raises(SpecError, match="advisor"):
        learner.bind(None)
    from hrljax.advisors.oracle import Oracle  # another paper's human: its answers are not commands
    with pytest.raises(SpecError, match="learner cq_lambda needs an advisor that answers CQ.lambda.'s linguistic "
                                        "commands .*: advisor 'oracle' answers MINT-RL's channels .*; set "
                                        "advisor.name = 'linguistic' or 'replay'"):
        learner.bind(Oracle({}))
    hp = dict(leaves(learner), advisor=leaves(LinguisticAdvisor({})))
    with pytest.raises(SpecError, match="bind"):
        learner.init(jax.random.key(0), SPEC, hp)
    with pytest.raises(SpecError, match="19-state"):
        learner.bind(LinguisticAdvisor({})).init(jax.random.key(0), EnvSpec(4, 3), hp)
    with pytest.raises(SpecError, match="window_capacity"):
        CQLambda.resolve_static({"window_capacity": 3}, {"gamma": [0.9], "lambda": [0.5], "window": [5]})
    assert CQLambda.resolve_static({"window_capacity": 0}, {"gamma": [0.9], "lambda": [0.5], "window": [3, 7]})[
        "window_capacity"] == 7
    with pytest.raises(SpecError, match="performance_threshold"):
        CQLambda.schema["performance_threshold"].check(1.5, "learner.performance_threshold")
    with pytest.raises(SpecError, match="did you mean 'outward'"):
        CQLambda.schema["centre_control"].check("outwards", "learner.centre_control")


# -- whole runs on the bag-shaking task ------------------------------------------------


class CountingCQ(CQLambda):
    """CQ(lambda) that also reports how often its advisor has been asked (test only)."""

    def end_episode(self, key, cs, ctx, episode_metrics, hp):
        cs, metrics = super().end_episode(key, cs, ctx, episode_metrics, hp)
        return cs, dict(metrics, requests=cs.astate.requests.astype(jnp.float32))


EPISODES = 18
RUNS = 4
ENV = KinematicBagShake({"substeps": 1})  # a smaller program to compile; the physics is not under test
TRIAL = EpisodicTrial({"episodes": EPISODES})
RUN_KEYS = keys.run_keys(0, np.zeros(RUNS), np.arange(RUNS))


@pytest.fixture(scope="module")
def cq_programs():
    learner = CountingCQ(CQLambda.resolve_static({"trace_capacity": 0, "window_capacity": 0},
                                                 {"gamma": [0.9], "lambda": [0.5], "window": [5]}))
    trial = TRIAL.make(ENV, learner, LinguisticAdvisor({}))
    return learner, jax.jit(jax.vmap(trial)), jax.jit(trial)


def cq_params(learner, advisor_overrides, learner_overrides=None):
    return {"env": leaves(ENV), "learner": leaves(learner, **(learner_overrides or {})),
            "advisor": leaves(LinguisticAdvisor({}), **advisor_overrides), "trial": {}}


def stack(trees):
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def test_keep_current_advisor_reproduces_q_lambda(cq_programs):
    learner, batched, _ = cq_programs
    ql = QLambda(QLambda.resolve_static({"trace_capacity": 0}, {"gamma": [0.9], "lambda": [0.5]}))
    q_trial = jax.jit(jax.vmap(TRIAL.make(ENV, ql), in_axes=(0, None)))
    q_out = q_trial(RUN_KEYS, {"env": leaves(ENV), "learner": leaves(ql), "advisor": {}, "trial": {}})
    params = stack([cq_params(learner, {"kind": "keep"})] * RUNS)
    cq_out = batched(RUN_KEYS, params)
    assert float(jnp.sum(cq_out["advised"])) > 5  # the no-op advisor was asked, and it changed nothing
    for name, value in q_out.items():
        assert np.asarray(cq_out[name]).tobytes() == np.asarray(value).tobytes(), name


def test_advisor_consulted_only_when_asked(cq_programs):
    learner, batched, _ = cq_programs
    params = stack([cq_params(learner, {"kind": "random"}, {"performance_threshold": lam, "forced_autonomous": k})
                    for lam, k in [(0.6, 10), (0.9, 3), (0.3, 5), (1.0, 0)]])
    out = jax.tree.map(np.asarray, batched(RUN_KEYS, params))
    consulted = np.diff(out["requests"], axis=1, prepend=0.0)
    np.testing.assert_array_equal(consulted, out["advised"])
    for run, (lam, k) in enumerate([(0.6, 10), (0.9, 3), (0.3, 5), (1.0, 0)]):
        ref = SwitchingNumpy(N=5, R_bar=20.0, Lambda=lam, K=k)
        for n in range(EPISODES):
            d = ref.decide(n)
            assert out["l_ave"][run, n] == pytest.approx(d["l_ave"])
            assert out["advised"][run, n] == float(d["advised"]), (run, n)
            ref.finish(n, float(out["reward"][run, n]), np.zeros((19, 19)))
        assert np.all(out["advised"][run, :k] == 0.0)
    assert out["advised"].sum() > 0


ADVISORS = [
    {"kind": "expert"}, {"kind": "adversarial"}, {"kind": "random"}, {"kind": "keep"},
    {"kind": "expert", "noise": 0.3}, {"kind": "expert", "answer_prob": 0.5},
    {"kind": "expert", "explore_requests": 3},
]


def test_advisor_kind_as_a_vmapped_axis_equals_each_alone(cq_programs):
    learner, batched, alone = cq_programs
    cells = [cq_params(learner, a, {"advice_floor": 5.0, "performance_threshold": 1.0, "forced_autonomous": 3})
             for a in ADVISORS]
    run_keys = jnp.stack([RUN_KEYS[0]] * len(cells))  # the same run key: only the advisor differs
    together = jax.tree.map(np.asarray, batched(run_keys, stack(cells)))
    for i, cell in enumerate(cells):
        single = alone(RUN_KEYS[0], cell)
        for name, value in single.items():
            assert np.asarray(value).tobytes() == together[name][i].tobytes(), (ADVISORS[i], name)
    rewards = together["reward"]
    assert len({r.tobytes() for r in rewards}) > 2  # the kinds really do different things
    assert together["advised"].sum() > 0
