"""Q-learning and MINT-RL (Algs. 1-5) against the NumPy reference; the MINT trial end to end."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.advisors.oracle import Oracle
from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.teacher import NO_ADVICE, REJECT
from hrljax.core.types import EnvSpec, EpisodeContext, Transition
from hrljax.envs.bag_shake import KinematicBagShake
from hrljax.envs.kitchen import Kitchen
from hrljax.envs.sorting import Sorting
from hrljax.learners.mint import Mint
from hrljax.learners.q_lambda import QLambda
from hrljax.learners.q_learning import QLearning
from hrljax.reference.kitchen_numpy import KitchenNumpy
from hrljax.reference.mint_numpy import MintNumpy, QLearningNumpy
from hrljax.trials.episodic import EpisodicTrial
from hrljax.trials.mint import MintTrial
from mint_runs import Runs, first_episode

# A hand-made 4-state, 3-action task: state 3 allows only actions 0 and 2.
S, A = 4, 3
MASKS = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 0, 1]], bool)
N_SAMPLES = 20_000


def leaves(component, **over):
    return component.schema.leaves(**over)


def transition(s, a, r, s2, terminal=False, valid=True, truncated=False):
    return Transition(jnp.int32(s), jnp.int32(a), jnp.float32(r), jnp.int32(s2), jnp.bool_(terminal),
                      jnp.bool_(truncated), jnp.int32(0), jnp.bool_(True), jnp.asarray(MASKS[s2]), jnp.bool_(valid))


def scripted(rng, n=120):
    out = []
    for _ in range(n):
        s = int(rng.integers(S))
        a = int(rng.choice(np.flatnonzero(MASKS[s])))
        out.append((s, a, float(rng.choice([0.0, 1.0, -2.0, 5.0])), int(rng.integers(S)), bool(rng.random() < 0.15)))
    return out


def assert_fits(samples, probs, what=""):
    """Sampled actions follow the exact distribution ``probs`` (goodness of fit)."""
    counts = np.bincount(np.asarray(samples), minlength=len(probs))
    support = probs > 0
    assert counts[~support].sum() == 0, f"{what}: drew an action of probability 0: {counts}"
    if support.sum() > 1:
        p = stats.chisquare(counts[support], probs[support] * counts.sum()).pvalue
        assert p > 1e-4, f"{what}: counts {counts} vs {probs * counts.sum()} (p = {p:.2g})"


def sample_keys(seed=0, n=N_SAMPLES):
    return jax.random.split(jax.random.key(seed), n)


MINT, QL = Mint(), QLearning()
HP_MINT, HP_QL = leaves(MINT), leaves(QL)


@jax.jit
def mint_act_samples(ks, ls, mask):
    return jax.vmap(lambda k: MINT.act(k, ls, jnp.int32(1), mask, HP_MINT))(ks)


@jax.jit
def mint_greedy_samples(ks, ls, mask):
    return jax.vmap(lambda k: MINT.greedy_act(k, ls, jnp.int32(1), mask, HP_MINT))(ks)


@jax.jit
def ql_act_samples(ks, ls, obs, mask):
    return jax.vmap(lambda k: QL.act(k, ls, obs, mask, HP_QL))(ks)


@jax.jit
def ql_greedy_samples(ks, ls, obs, mask):
    return jax.vmap(lambda k: QL.greedy_act(k, ls, obs, mask, HP_QL))(ks)


@jax.jit
def resolve_samples(ks, ls, a_pi, a_h, p_accept, hp):
    def one(k):
        k_res, k_acc = jax.random.split(k)
        accepts = jax.random.uniform(k_acc) < p_accept  # the human's answer, drawn independently
        res = MINT.resolve(k_res, ls, jnp.int32(1), jnp.ones(A, bool), a_pi, a_h, accepts, hp)
        return res.action, res.executed, res.questioned

    return jax.vmap(one)(ks)


# -- Alg. 2: tabular Q-learning --------------------------------------------------------
def test_q_learning_update_matches_numpy_step_by_step():
    learner = QLearning()
    hp = leaves(learner, gamma=0.8)
    ls = learner.init(None, EnvSpec(S, A), hp)
    ref = QLearningNumpy(S, A, 0.8)
    update = jax.jit(learner.update)
    for s, a, r, s2, terminal in scripted(np.random.default_rng(0)):
        ls = update(ls, transition(s, a, r, s2, terminal), hp)
        ref.update(s, a, r, s2, terminal, MASKS[s2])
        np.testing.assert_allclose(np.asarray(ls.q), ref.Q, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(np.asarray(ls.visits), ref.nu)
    assert ref.nu.min() > 10  # alpha really decayed


def test_q_learning_invalid_step_changes_nothing_and_terminal_does_not_bootstrap():
    learner = QLearning()
    hp = leaves(learner, gamma=0.9)
    ls = learner.init(None, EnvSpec(S, A), hp)
    ls = ls.replace(q=jnp.arange(S * A, dtype=jnp.float32).reshape(S, A), visits=jnp.array([3, 1, 0, 2], jnp.int32))
    out = learner.update(ls, transition(1, 2, 5.0, 0, valid=False), hp)
    jax.tree.map(np.testing.assert_array_equal, out, ls)
    end = learner.update(ls, transition(0, 1, 4.0, 2, terminal=True), hp)
    assert float(end.q[0, 1]) == pytest.approx(1.0 + (4.0 - 1.0) / 4)  # alpha = 1/(3+1), no gamma * Q(2)
    cut = learner.update(ls, transition(0, 1, 4.0, 3, truncated=True), hp)  # a time limit bootstraps
    assert float(cut.q[0, 1]) == pytest.approx(1.0 + (4.0 + 0.9 * 11.0 - 1.0) / 4)  # max over legal 9, 11


@pytest.mark.parametrize("visits", [0, 3, 24])
def test_q_learning_explores_with_one_over_sqrt_visits(visits):
    ls = QL.init(None, EnvSpec(S, A), HP_QL)
    ls = ls.replace(q=ls.q.at[0].set(jnp.array([1.0, 3.0, 3.0])), visits=ls.visits.at[0].set(visits))
    ref = QLearningNumpy(S, A, 0.9)
    ref.Q[0] = [1.0, 3.0, 3.0]
    ref.nu[0] = visits
    actions, _ = ql_act_samples(sample_keys(), ls, jnp.int32(0), jnp.ones(A, bool))
    assert_fits(actions, ref.action_probs(0, np.ones(A, bool)), f"visits={visits}")


def test_q_learning_runs_alone_in_the_episodic_trial():
    env, learner = Kitchen(), QLearning()
    trial = EpisodicTrial({"episodes": 60}).make(env, learner)
    out = jax.jit(jax.vmap(trial, in_axes=(0, None)))(
        keys.run_keys(0, np.zeros(4), np.arange(4)), {"env": leaves(env), "learner": leaves(learner)})
    r = np.asarray(out["reward"])
    assert r.shape == (4, 60) and set(np.unique(r)) <= {-100.0, 0.0, 100.0}
    assert r[:, :10].mean() < r[:, -20:].mean()  # it learns


# -- Alg. 4: shared control --------------------------------------------------------------
SHARED_CASES = [
    # (Q row, A row, mask, beta, visits)
    ([1.0, 3.0, 3.0], [0.0, 0.0, 0.0], [1, 1, 1], 0.0, 2),  # A indifferent: plain epsilon-greedy
    ([1.0, 3.0, 3.0], [2.0, 0.0, 0.0], [1, 1, 1], 0.0, 5),  # a single A-best action
    ([1.0, 3.0, 0.5], [1.0, 1.0, -1.0], [1, 1, 1], 0.0, 3),  # A ties, broken by Q
    ([1.0, 3.0, 0.5], [1.0, 1.0, -1.0], [1, 1, 1], 0.4, 3),  # shared with beta
    ([0.0, 3.0, 2.0], [0.0, 5.0, 1.0], [1, 0, 1], 0.7, 8),  # the A-best action is unavailable
    ([2.0, 0.0, 2.0], [0.0, 1.0, 0.0], [1, 1, 1], 1.0, 0),  # beta = 1: A ignored
]


def mint_state(learner, q_row, a_row, beta, visits, hp):
    ls = learner.init(None, EnvSpec(S, A), hp)
    return ls.replace(rl=ls.rl.replace(q=ls.rl.q.at[1].set(jnp.array(q_row)), visits=ls.rl.visits.at[1].set(visits)),
                      advice=ls.advice.at[1].set(jnp.array(a_row)), beta=jnp.float32(beta))


def mint_ref(q_row, a_row, beta, visits):
    ref = MintNumpy(S, A, 0.9, beta=beta)
    ref.rl.Q[1], ref.A[1], ref.rl.nu[1] = q_row, a_row, visits
    return ref


@pytest.mark.parametrize("case", SHARED_CASES)
def test_shared_control_matches_alg4(case):
    q_row, a_row, mask, beta, visits = case
    ls = mint_state(MINT, q_row, a_row, beta, visits, HP_MINT)
    mask = np.asarray(mask, bool)
    ref = mint_ref(q_row, a_row, beta, visits)
    actions, greedy = mint_act_samples(sample_keys(), ls, jnp.asarray(mask))
    assert_fits(actions, ref.proposal_probs(1, mask), f"Alg. 4 {case}")
    q_best = np.asarray(q_row) == max(q for q, m in zip(q_row, mask) if m)
    np.testing.assert_array_equal(np.asarray(greedy), q_best[np.asarray(actions)])
    g_actions, _ = mint_greedy_samples(sample_keys(1), ls, jnp.asarray(mask))
    assert_fits(g_actions, ref.greedy_probs(1, mask), f"greedy {case}")


def test_without_advice_mint_is_q_learning_draw_for_draw():
    rng = np.random.default_rng(3)
    ks = sample_keys(5)
    for beta in (0.0, 0.6):
        ls = MINT.init(None, EnvSpec(S, A), HP_MINT).replace(beta=jnp.float32(beta))
        ls = ls.replace(rl=ls.rl.replace(q=jnp.asarray(rng.integers(0, 3, (S, A)), jnp.float32),
                                         visits=jnp.asarray(rng.integers(0, 9, S), jnp.int32)))
        ls = ls.replace(rl=ls.rl.replace(q=ls.rl.q.at[1].set(ls.rl.q[3])))  # state 1 of the samplers
        m = mint_act_samples(ks, ls, jnp.asarray(MASKS[3]))
        q = ql_act_samples(ks, ls.rl, jnp.int32(1), jnp.asarray(MASKS[3]))
        jax.tree.map(np.testing.assert_array_equal, m, q)
        mg = mint_greedy_samples(ks, ls, jnp.asarray(MASKS[3]))
        qg = ql_greedy_samples(ks, ls.rl, jnp.int32(1), jnp.asarray(MASKS[3]))
        np.testing.assert_array_equal(np.asarray(mg[0]), np.asarray(qg[0]))


def test_evaluation_with_and_without_the_stored_advice():
    """beta = 0 and A prefers action 0 while Q prefers action 1: the shared evaluation
    policy follows A, the Q-only one (trial eval_policy = "q") follows Q, draw for draw."""
    ls = mint_state(MINT, [0.0, 2.0, 1.0], [1.0, 0.0, 0.0], 0.0, 4, HP_MINT)
    mask = jnp.ones(A, bool)
    ks = sample_keys(7, 256)
    shared = jax.vmap(lambda k: MINT.greedy_act(k, ls, jnp.int32(1), mask, HP_MINT))(ks)[0]
    q_only = jax.vmap(lambda k: MINT.greedy_act(k, ls, jnp.int32(1), mask, HP_MINT, use_advice=False))(ks)[0]
    np.testing.assert_array_equal(np.asarray(shared), 0)
    np.testing.assert_array_equal(np.asarray(q_only), 1)
    half = ls.replace(beta=jnp.float32(0.5))  # A is followed with probability 1 - beta
    mixed = np.asarray(jax.vmap(lambda k: MINT.greedy_act(k, half, jnp.int32(1), mask, HP_MINT))(ks)[0])
    assert set(np.unique(mixed)) == {0, 1} and 0.35 < (mixed == 0).mean() < 0.65


# -- Alg. 1 lines 9-23: arbitration ------------------------------------------------------
RESOLVE_CASES = [
    # (Q row, beta, a_pi, a_h, p_accept)
    ([0.0, 2.0, 1.0], 0.5, 2, NO_ADVICE, 1.0),  # no advice: a_pi
    ([0.0, 2.0, 1.0], 0.5, 2, REJECT, 1.0),  # rejected: nothing executed
    ([0.0, 2.0, 1.0], 0.9, 2, 1, 0.0),  # a Q-optimal suggestion is never questioned
    ([0.0, 2.0, 1.0], 0.0, 2, 0, 1.0),  # beta = 0: a sub-optimal suggestion is followed (line 21 reading)
    ([0.0, 2.0, 1.0], 0.6, 2, 0, 1.0),  # questioned w.p. beta, human always accepts
    ([0.0, 2.0, 1.0], 0.6, 1, 2, 0.3),  # questioned w.p. beta, accepted w.p. 0.3
    ([0.0, 2.0, 1.0], 0.9, 0, 0, 1.0),  # the human endorses a sub-optimal proposal: not questioned
    ([2.0, 2.0, 0.0], 0.7, 0, 2, 0.6),  # accepted: a_pi, or one of two Q-best actions
]


@pytest.mark.parametrize("questioned_action", ["proposal", "q_greedy"])
@pytest.mark.parametrize("case", RESOLVE_CASES)
def test_arbitration_matches_alg1(case, questioned_action):
    q_row, beta, a_pi, a_h, p_accept = case
    hp = leaves(MINT, questioned_action=questioned_action)
    ls = mint_state(MINT, q_row, [0.0] * 3, beta, 4, hp)
    ref = mint_ref(q_row, [0.0] * 3, beta, 4).resolve_probs(1, np.ones(A, bool), a_pi, a_h, p_accept,
                                                            questioned_action)
    out = resolve_samples(sample_keys(), ls, jnp.int32(a_pi), jnp.int32(a_h), jnp.float32(p_accept), hp)
    a, ex, qu = (np.asarray(x) for x in out)
    outcomes = list(ref)
    codes = np.full(len(a), -1)
    for j, (ra, rex, rqu) in enumerate(outcomes):
        codes[(a == ra) & (ex == rex) & (qu == rqu)] = j
    assert (codes >= 0).all(), f"outcomes outside {outcomes}"
    assert_fits(codes, np.array([ref[o] for o in outcomes]), f"Alg. 1 {case}")


# -- Algs. 2 + 3 with Eq. 6, step by step ------------------------------------------------
def test_q_and_advice_module_match_the_reference_step_by_step():
    learner = Mint()
    hp = leaves(learner, gamma=0.9, eta=10.0)
    ls = learner.init(None, EnvSpec(S, A), hp)
    ref = MintNumpy(S, A, 0.9, eta=10.0)
    update = jax.jit(learner.update)
    advise = jax.jit(learner.advise_update)
    rng = np.random.default_rng(7)
    kinds = {"none": 0, "reject": 0, "suggest": 0, "feedback": 0}
    for t in range(200):
        s = int(rng.integers(S))
        legal = np.flatnonzero(MASKS[s])
        a_pi = int(rng.choice(legal))
        a_h = int(rng.choice([NO_ADVICE, REJECT, rng.choice(legal)]))
        a = a_pi if a_h < 0 else a_h
        executed = a_h != REJECT
        f_h = float(rng.choice([-1.0, 0.0, 1.0])) if executed else 0.0
        r, r_sg = float(rng.choice([0.0, 100.0, -100.0])), float(rng.choice([0.0, 1.0]))
        s2, terminal = int(rng.integers(S)), bool(rng.random() < 0.1)
        kinds["none" if a_h == NO_ADVICE else "reject" if a_h == REJECT else "suggest"] += 1
        kinds["feedback"] += f_h != 0
        tr = transition(s, a, float(learner.shaped_reward(jnp.float32(r), jnp.float32(r_sg), hp)), s2, terminal,
                        valid=executed)
        ls = update(ls, tr, hp)
        ls = advise(ls, jnp.int32(s), jnp.int32(a_pi), jnp.int32(a_h), jnp.int32(a), jnp.float32(f_h), jnp.bool_(True))
        ref.learn(s, a_pi, a_h, a, executed, r, r_sg, s2, terminal, f_h, MASKS[s2])
        np.testing.assert_allclose(np.asarray(ls.rl.q), ref.rl.Q, rtol=1e-5, atol=1e-4, err_msg=f"step {t}")
        np.testing.assert_array_equal(np.asarray(ls.rl.visits), ref.rl.nu)
        np.testing.assert_array_equal(np.asarray(ls.advice), ref.A)
    assert min(kinds.values()) > 20
    frozen = advise(ls, jnp.int32(0), jnp.int32(1), jnp.int32(2), jnp.int32(2), jnp.float32(1.0), jnp.bool_(False))
    np.testing.assert_array_equal(np.asarray(frozen.advice), np.asarray(ls.advice))


# -- Alg. 5: self-confidence -------------------------------------------------------------
@pytest.mark.parametrize("delta, i_min, beta0", [(0.2, 7, 0.0), (0.15, 2, 0.1), (0.0, 7, 0.0)])
def test_self_confidence_follows_alg5(delta, i_min, beta0):
    learner = Mint()
    hp = leaves(learner, beta_increase=delta, beta_warmup=i_min, beta_init=beta0)
    ls = learner.init(None, EnvSpec(S, A), hp)
    ref = MintNumpy(S, A, 0.9, beta=beta0, delta=delta, i_min=i_min)
    seen = []
    for i in range(20):
        ls, m = learner.end_episode(None, ls, EpisodeContext(jnp.int32(i), 20), {}, hp)
        seen.append(float(m["beta"]))
        ref.end_episode(i)
        assert float(ls.beta) == pytest.approx(ref.beta, abs=1e-6)
    if (delta, i_min) == (0.2, 7):  # the paper: questioning can start in the 10th episode
        assert seen[:9] == [0.0] * 9 and seen[9] == pytest.approx(0.2) and seen[13:] == [1.0] * 7


# -- the MINT trial ------------------------------------------------------------------------
# One compiled program per task, vmapped over (run key, cell settings); every trial test
# reads these runs. Each cell is (learner settings, advisor settings).
KITCHEN_EPISODES, KITCHEN_SEEDS = 40, 8
KITCHEN_CELLS = [
    ({"beta_increase": 0.0}, {}),  # no input
    ({"beta_increase": 0.0}, {"p_suggest": 1.0}),  # a perfect suggester (Fig. 3B)
    ({"beta_increase": 0.0}, {"p_reject": 1.0}),  # rejection of disasters only (Fig. 3B)
    ({}, {"p_suggest": 0.2, "temperature": 1.5, "p_feedback": 0.5, "feedback_accuracy": 0.8,
          "myopic": True, "p_undo": 0.3, "subgoals": True}),  # a bit of everything
    ({"beta_increase": 0.0}, {"p_suggest": 1.0, "subgoals": True}),  # perfect, with subgoal rewards
    ({"beta_increase": 0.0}, {"p_undo": 1.0, "p_reject": 1.0}),  # every mistake undone or stopped
]
@pytest.fixture(scope="module")
def kitchen_runs():
    return Runs(Kitchen(), KITCHEN_CELLS, KITCHEN_EPISODES, KITCHEN_SEEDS)


def test_a_perfect_suggester_teaches_the_kitchen_in_about_ten_episodes(kitchen_runs):
    """Sec. 4.1: with human advice "an average maximum reward of 100 after only 10
    episodes"; Fig. 3B: suggestions speed learning up to 10x over the 111 episodes of no input."""
    alone, taught = kitchen_runs[0], kitchen_runs[1]
    to_max = [first_episode(c, 100.0) for c in taught["eval_reward"]]
    assert np.median(to_max) <= 20 and max(to_max) <= 40, to_max
    assert taught["eval_reward"][:, -5:].mean() > 95.0
    assert alone["eval_reward"][:, -5:].mean() < 50.0  # no input is far from it by then
    assert (taught["advice_given"] > 0).all() and (taught["robot_rejections"] == 0).all()
    assert (taught["beta"] == 0).all() and (alone["advice_given"] == 0).all()


def test_rejecting_disasters_keeps_every_training_episode_off_the_floor(kitchen_runs):
    out = kitchen_runs[2]
    assert (out["reward"] >= 0).all()  # no spill, no wrong ingredient: all were rejected
    assert out["human_rejections"].sum() > 0
    np.testing.assert_array_equal(out["advice_given"], out["human_rejections"])
    assert (kitchen_runs[0]["reward"] < 0).any()  # without the human, disasters happen


def test_every_channel_is_used_and_counted(kitchen_runs):
    mixed = kitchen_runs[3]
    for name in ("advice_given", "feedback_given", "state_changes", "robot_rejections"):
        assert mixed[name].sum() > 0, name
    assert (mixed["steps"] >= 1).all() and (mixed["steps"] <= 30).all()
    assert (mixed["rejections_accepted"] == mixed["robot_rejections"]).all()  # p_accept = 1


def start_distances(runs, cell):
    """Fewest actions to success from each training episode's start (independent BFS)."""
    env = runs.env
    ep = runs.rows[cell]["env"]
    ks = runs.keys[cell * runs.seeds:(cell + 1) * runs.seeds]
    episodes = runs.out["reward"].shape[-1]
    _, starts = jax.vmap(lambda k: jax.vmap(lambda e: env.reset(
        keys.stream(keys.episode_key(k, e), keys.ENV), ep))(jnp.arange(episodes)))(ks)
    kref = KitchenNumpy(3, (0, 1))
    dist = kref.steps_to_success()
    pos = np.asarray(starts.pos)
    return np.vectorize(lambda i, e: dist[(0, tuple(int(x) for x in pos[i, e]), frozenset())])(
        *np.meshgrid(np.arange(runs.seeds), np.arange(episodes), indexing="ij"))


def test_the_step_loop_keeps_alg1_accounting_on_shortest_paths(kitchen_runs):
    """A perfect suggester walks a shortest path every episode (subgoal rewards are not
    part of ``reward``); a human who undoes every mistake and stops every disaster leaves
    exactly the shortest path plus the steps spent on undos and rejections."""
    perfect, d = kitchen_runs[4], start_distances(kitchen_runs, 4)
    assert (perfect["reward"] == 100.0).all() and (perfect["success"] == 1.0).all()
    np.testing.assert_array_equal(perfect["steps"], d)
    np.testing.assert_array_equal(perfect["advice_given"], d)
    careful, d = kitchen_runs[5], start_distances(kitchen_runs, 5)
    assert set(np.unique(careful["reward"])) <= {0.0, 100.0} and careful["state_changes"].sum() > 0
    won = careful["success"] == 1.0
    assert won.sum() > 100
    np.testing.assert_array_equal(careful["steps"][won],
                                  (d + careful["state_changes"] + careful["human_rejections"])[won])
    assert (careful["steps"][~won] == 30).all()


def test_a_run_alone_equals_the_same_run_in_a_batch_over_advisor_settings(kitchen_runs):
    """DESIGN property 2 over advisor axes: cells 1 and 3 differ from their batch mates in
    every advisor setting (suggestion, rejection, feedback, noise, myopia, undo, subgoals)."""
    runs = kitchen_runs
    trial = jax.jit(runs.trial)
    for cell, seed in ((1, 0), (3, runs.seeds - 1)):
        alone = trial(runs.keys[cell * runs.seeds + seed], runs.rows[cell])
        for name, v in alone.items():
            np.testing.assert_array_equal(np.asarray(v), runs.out[name][cell, seed], err_msg=f"{name}, cell {cell}")


def test_another_papers_advisor_is_one_line_before_anything_is_made(tmp_path, capsys):
    """`--set advisor.name=linguistic` on a MINT experiment passed every setting's check (the
    condition sets none of the oracle's) and then failed inside the trace, in 51 lines."""
    from hrljax.cli import main

    out = tmp_path / "o"
    assert main(["run", "mint_kitchen_subgoals", "--quiet", "--seeds", "2", "--set", "advisor.name=linguistic",
                 "--set", "condition=no subgoals", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "trial 'mint' needs an advisor that answers MINT-RL's channels" in err and "'oracle'" in err
    assert "Traceback" not in err and err.count("\n") <= 3 and not out.exists()


def test_metrics_are_declared_and_bad_components_refused(kitchen_runs):
    env, learner = Kitchen(), Mint()
    trial = MintTrial({"episodes": 2})
    assert {m.name for m in trial.metric_specs(env, learner)} == set(kitchen_runs.out)
    for name in ("reward", "eval_reward", "steps", "advice_given", "robot_rejections", "beta"):
        assert kitchen_runs.out[name].shape == (len(KITCHEN_CELLS), KITCHEN_SEEDS, KITCHEN_EPISODES)
    with pytest.raises(SpecError, match="learner"):
        trial.make(env, QLambda({"trace_capacity": 8}), Oracle())
    with pytest.raises(SpecError, match="bag_shake"):
        trial.make(KinematicBagShake(), learner, Oracle())
    from hrljax.advisors.linguistic import LinguisticAdvisor
    from hrljax.advisors.punisher import Punisher
    for other in (LinguisticAdvisor({}), Punisher({})):  # other papers' humans: failed deep in the trace
        with pytest.raises(SpecError, match=f"trial 'mint' needs an advisor that answers MINT-RL's channels .*: "
                                            f"advisor '{other.name}' answers .*; set advisor.name = 'oracle'"):
            trial.make(env, learner, other)
    assert MintTrial({"n_eval": 0}).eval_count(Sorting()) == 50 and MintTrial({"n_eval": 0}).eval_count(env) == 20
    silent = trial.make(env, learner, None)  # no advisor: a silent human (every channel off by default)
    shapes = jax.eval_shape(silent, jax.random.key(0),
                            {"env": leaves(env), "learner": leaves(learner), "advisor": {}, "trial": {}})
    assert set(shapes) == set(kitchen_runs.out) and shapes["eval_reward"].shape == (2,)
