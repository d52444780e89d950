"""The simulated human against exact probability tables, on hand-made views and on the real tasks."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.advisors.oracle import Oracle
from hrljax.core.errors import SpecError
from hrljax.core.teacher import NO_ADVICE, REJECT, Advice, AfterAction, BeforeAction, Response, TeacherView
from hrljax.envs import sorting as S
from hrljax.envs.kitchen import Kitchen
from hrljax.envs.sorting import Sorting
from hrljax.reference import oracle_numpy as ref
from hrljax.reference.kitchen_numpy import KitchenNumpy

ORACLE = Oracle()
N = 20_000
CODES = [NO_ADVICE, REJECT, 0, 1, 2, 3, 4]


def ap(**over):
    return ORACLE.schema.leaves(**over)


def ref_settings(**over):
    d = ORACLE.schema.defaults()
    d.update(over)
    d["unsure_input"] = ("skip", "random", "hypothesis").index(d["unsure_input"])
    return d


def view(adv, disaster=(0, 0, 0, 0, 0), unsure=False, options=(0, 0, 0, 0, 0), hypothesis=(0, 0, 0, 0, 0)):
    return TeacherView(jnp.asarray(adv, jnp.float32), jnp.asarray(disaster, bool), jnp.bool_(unsure),
                       jnp.asarray(options, bool), jnp.asarray(hypothesis, bool))


def keys_(seed=0):
    return jax.random.split(jax.random.key(seed), N)


@jax.jit
def before_samples(ks, v, a_pi, mask, p):
    return jax.vmap(lambda k: ORACLE.before_action(k, BeforeAction(jnp.int32(0), a_pi, mask, v), p))(ks)


@jax.jit
def after_samples(ks, v, a, mask, reward, r_sg, terminal, p):
    ctx = AfterAction(jnp.int32(7), a, mask, v, reward, r_sg, terminal)
    return jax.vmap(lambda k: ORACLE.after_action(k, ctx, p))(ks)


def assert_fits(samples, probs, what):
    values = sorted(set(probs) | set(np.unique(samples).tolist()))
    counts = np.array([np.sum(samples == v) for v in values])
    expected = np.array([probs.get(v, 0.0) for v in values]) * len(samples)
    assert counts[expected == 0].sum() == 0, f"{what}: impossible outcomes drawn: {dict(zip(values, counts))}"
    keep = expected > 0
    if keep.sum() > 1:
        p = stats.chisquare(counts[keep], expected[keep]).pvalue
        assert p > 1e-4, f"{what}: {dict(zip(values, counts))} vs {probs} (p = {p:.2g})"


# Five actions; action 3 unavailable, action 4 a disaster; 0 and 2 best, 1 one step worse.
MASK = (1, 1, 1, 0, 1)
ADV = (0.0, -1.0, 0.0, -30.0, -30.0)
DIS = (0, 0, 0, 0, 1)
OPTS, HYP = (0, 1, 1, 0, 0), (0, 0, 1, 0, 0)
SUGGEST_CASES = [
    ("endorses a best proposal", dict(adv=ADV, disaster=DIS), 0, dict(p_suggest=1.0)),
    ("replaces a worse proposal", dict(adv=ADV, disaster=DIS), 1, dict(p_suggest=1.0)),
    ("sometimes, sometimes wrong", dict(adv=ADV, disaster=DIS), 1, dict(p_suggest=0.3, suggest_accuracy=0.7)),
    ("Boltzmann", dict(adv=ADV, disaster=DIS), 1, dict(p_suggest=1.0, temperature=1.5)),
    ("equal margin", dict(adv=ADV, disaster=DIS), 1, dict(p_suggest=1.0, equal_margin=1.0)),
    ("rejects a disaster", dict(adv=ADV, disaster=DIS), 4, dict(p_suggest=0.4, p_reject=0.5)),
    ("rejection only", dict(adv=ADV, disaster=DIS), 4, dict(p_reject=1.0)),
    ("unsure: skip", dict(adv=ADV, disaster=DIS, unsure=True, options=OPTS, hypothesis=HYP), 4,
     dict(p_suggest=1.0, p_reject=0.5)),
    ("unsure: random", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 0,
     dict(p_suggest=0.8, unsure_input="random")),
    ("unsure: hypothesis", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 1,
     dict(p_suggest=0.8, unsure_input="hypothesis")),
]


@pytest.mark.parametrize("what, v, a_pi, settings", SUGGEST_CASES, ids=[c[0] for c in SUGGEST_CASES])
def test_advice_on_a_proposal_matches_the_reference(what, v, a_pi, settings):
    out = before_samples(keys_(), view(**v), jnp.int32(a_pi), jnp.asarray(MASK, bool), ap(**settings))
    a_h = np.asarray(out.action)
    full = {"disaster": (0,) * 5, "unsure": False, "options": (0,) * 5, "hypothesis": (0,) * 5, **v}
    probs = ref.suggestion_probs(full["adv"], full["disaster"], full["unsure"], full["options"],
                                 full["hypothesis"], MASK, a_pi, ref_settings(**settings))
    assert_fits(a_h, probs, what)
    assert np.all(np.isin(a_h, CODES)) and not np.any(a_h == 3)  # never an unavailable action


FEEDBACK_CASES = [
    ("praise a best action", dict(adv=ADV), 0, 0.0, dict(p_feedback=1.0)),
    ("blame a worse action", dict(adv=ADV), 1, 0.0, dict(p_feedback=1.0)),
    ("sometimes, sometimes flipped", dict(adv=ADV), 1, 0.0, dict(p_feedback=0.4, feedback_accuracy=0.8)),
    ("equal margin", dict(adv=ADV), 1, 0.0, dict(p_feedback=1.0, equal_margin=1.0)),
    ("myopic, nothing visible", dict(adv=ADV), 1, 0.0, dict(p_feedback=1.0, myopic=True)),
    ("myopic, a success", dict(adv=ADV), 1, 10.0, dict(p_feedback=0.7, myopic=True, feedback_accuracy=0.9)),
    ("unsure: skip", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 1, 0.0, dict(p_feedback=1.0)),
    ("unsure, not an option", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 0, 0.0,
     dict(p_feedback=1.0, unsure_input="random")),
    ("unsure: random", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 2, 0.0,
     dict(p_feedback=0.6, unsure_input="random")),
    ("unsure: hypothesis", dict(adv=ADV, unsure=True, options=OPTS, hypothesis=HYP), 1, 0.0,
     dict(p_feedback=1.0, unsure_input="hypothesis")),
]


@pytest.mark.parametrize("what, v, a, outcome, settings", FEEDBACK_CASES, ids=[c[0] for c in FEEDBACK_CASES])
def test_feedback_matches_the_reference(what, v, a, outcome, settings):
    out = after_samples(keys_(1), view(**v), jnp.int32(a), jnp.asarray(MASK, bool), jnp.float32(outcome),
                        jnp.float32(0.0), jnp.bool_(False), ap(**settings))
    full = {"unsure": False, "options": (0,) * 5, "hypothesis": (0,) * 5, **v}
    probs = ref.feedback_probs(full["adv"], full["unsure"], full["options"], full["hypothesis"], a, outcome,
                               ref_settings(**settings))
    assert_fits(np.asarray(out.feedback).astype(int), probs, what)


@pytest.mark.parametrize("a, terminal, unsure", [(1, False, False), (0, False, False), (1, True, False),
                                                 (1, False, True), (4, False, True)])
def test_undo_happens_as_the_reference_says(a, terminal, unsure):
    s = dict(p_undo=0.35)
    out = after_samples(keys_(2), view(ADV, unsure=unsure, options=OPTS), jnp.int32(a), jnp.asarray(MASK, bool),
                        jnp.float32(0.0), jnp.float32(0.0), jnp.bool_(terminal), ap(**s))
    p_undo = ref.undo_prob(ADV, unsure, OPTS, a, terminal, ref_settings(**s))
    new = np.asarray(out.new_state)
    assert set(np.unique(new)) <= {-1, 7}  # back to the state before (obs 7), or nothing
    assert_fits(new, {7: p_undo, -1: 1.0 - p_undo}, f"undo a={a}")


def test_acceptance_of_questioning_and_silent_defaults():
    v = view(ADV, DIS)
    out = before_samples(keys_(3), v, jnp.int32(4), jnp.asarray(MASK, bool), ap(p_accept=0.3))
    assert stats.binomtest(int(np.asarray(out.accepts).sum()), N, 0.3).pvalue > 1e-4
    silent_b = before_samples(keys_(4), v, jnp.int32(4), jnp.asarray(MASK, bool), ap())
    silent_a = after_samples(keys_(4), v, jnp.int32(1), jnp.asarray(MASK, bool), jnp.float32(-100.0),
                             jnp.float32(0.0), jnp.bool_(False), ap())
    assert (np.asarray(silent_b.action) == NO_ADVICE).all() and np.asarray(silent_b.accepts).all()
    assert (np.asarray(silent_a.feedback) == 0).all() and (np.asarray(silent_a.new_state) == -1).all()
    assert float(ORACLE.subgoal_reward(jnp.array([False]), jnp.array([True]), ap())) == 0.0


def test_subgoal_reward_counts_the_subgoals_entered():
    rng = np.random.default_rng(0)
    for _ in range(50):
        before, after = rng.random(3) < 0.5, rng.random(3) < 0.5
        got = float(ORACLE.subgoal_reward(jnp.asarray(before), jnp.asarray(after), ap(subgoals=True)))
        assert got == ref.subgoal_reward(before, after, True)
    assert float(ORACLE.subgoal_reward(jnp.array([True, False]), jnp.array([True, False]), ap(subgoals=True))) == 0


def test_kitchen_suggestions_are_available_and_shortest_in_every_state():
    env, kref = Kitchen(), KitchenNumpy(3, (0, 1))
    p_env = env.schema.leaves()
    _, s0 = env.reset(jax.random.key(0), p_env)
    dist = kref.steps_to_success()
    live = [s for s in kref.states() if not kref.is_terminal(s)]
    idx = jnp.asarray([kref.index(s) for s in live])
    states = jax.vmap(lambda i: env.set_state(s0, i, p_env))(idx)
    views = jax.vmap(lambda s: env.teacher_view(s, p_env))(states)
    masks = jax.vmap(lambda s: env.action_mask(s, p_env))(states)
    k = jax.random.split(jax.random.key(9), len(live))

    def advise(settings, proposal):
        p = ap(**settings)
        return np.asarray(jax.jit(jax.vmap(lambda kk, v, m: ORACLE.before_action(
            kk, BeforeAction(jnp.int32(0), proposal, m, v), p).action))(k, views, masks))

    bad_proposal = jnp.int32(1)  # GO-TO-SHELF, best in some states and not in others
    perfect = advise(dict(p_suggest=1.0), bad_proposal)
    messy = advise(dict(p_suggest=1.0, suggest_accuracy=0.5, temperature=2.0), bad_proposal)
    masks = np.asarray(masks)
    for j, s in enumerate(live):
        assert masks[j, perfect[j]] and masks[j, messy[j]], s
        s2, _, done, success = kref.step(s, int(perfect[j]))
        assert success or (not done and dist[s2] == dist[s] - 1), (s, perfect[j])  # on a shortest path
    assert (messy != perfect).any()


def test_the_sorting_human_cannot_know_the_box():
    env = Sorting()
    p_env = env.schema.leaves()
    _, s0 = env.reset(jax.random.key(0), p_env)
    mask = jnp.ones(6, bool)
    for weight in (S.LOW, S.HIGH):
        holding = env.set_state(s0, weight * 4 + S.OBJECT, p_env)
        v = env.teacher_view(holding, p_env)
        skip = before_samples(keys_(5)[:2000], v, jnp.int32(S.GO_TO_HOME), mask, ap(p_suggest=1.0))
        assert (np.asarray(skip.action) == NO_ADVICE).all()
        rnd = np.asarray(before_samples(keys_(6), v, jnp.int32(S.GO_TO_HOME), mask,
                                        ap(p_suggest=1.0, unsure_input="random")).action)
        assert set(np.unique(rnd)) == {S.GO_TO_BOX1, S.GO_TO_BOX2}
        assert stats.binomtest(int((rnd == S.GO_TO_BOX1).sum()), N, 0.5).pvalue > 1e-4  # blind to the weight
    empty = env.teacher_view(s0, p_env)  # at home, empty-handed: the structure is known
    sure = np.asarray(before_samples(keys_(7)[:2000], empty, jnp.int32(S.GO_TO_BOX1), mask, ap(p_suggest=1.0)).action)
    assert (sure == S.GO_TO_OBJECT).all()


def test_the_human_is_batch_invariant_over_its_settings():
    """One step of the human alone == the same step inside a vmap over advisor settings."""
    env = Sorting()
    p_env = env.schema.leaves()
    _, s0 = env.reset(jax.random.key(0), p_env)
    cells = [ap(p_suggest=1.0, unsure_input="random"), ap(p_suggest=0.5, temperature=0.7, p_reject=1.0),
             ap(p_feedback=1.0, unsure_input="hypothesis", myopic=True), ap(p_undo=0.5, equal_margin=1.0)]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *cells)

    def both(k, index, v, m, p):
        b = ORACLE.before_action(k, BeforeAction(index, jnp.int32(4), m, v), p)
        a = ORACLE.after_action(k, AfterAction(index, jnp.int32(1), m, v, jnp.float32(0.0), jnp.float32(0.0),
                                               jnp.bool_(False)), p)
        return b, a

    alone_fn = jax.jit(both)
    batched_fn = jax.jit(jax.vmap(both, in_axes=(None, None, None, None, 0)))
    for index in range(12):
        st = env.set_state(s0, index, p_env)
        args = (jax.random.key(index), jnp.int32(index), env.teacher_view(st, p_env), env.action_mask(st, p_env))
        batched = batched_fn(*args, stacked)
        for i, c in enumerate(cells):
            alone = alone_fn(*args, c)
            jax.tree.map(lambda x, y: np.testing.assert_array_equal(np.asarray(x), np.asarray(y)[i]), alone, batched)


def test_contexts_and_settings_are_checked():
    b, _ = ORACLE.advise(jax.random.key(0), (), BeforeAction(jnp.int32(0), jnp.int32(1), jnp.ones(5, bool),
                                                               view(ADV)), ap())
    a, _ = ORACLE.advise(jax.random.key(0), (), AfterAction(jnp.int32(0), jnp.int32(1), jnp.ones(5, bool), view(ADV),
                                                              jnp.float32(0), jnp.float32(0), jnp.bool_(False)), ap())
    assert isinstance(b, Advice) and isinstance(a, Response)
    with pytest.raises(TypeError):
        ORACLE.advise(jax.random.key(0), (), object(), ap())
    sch = Oracle.schema
    with pytest.raises(SpecError, match="p_suggest"):
        sch["p_suggest"].check(1.5, "advisor.p_suggest")
    with pytest.raises(SpecError, match="temperature"):
        sch["temperature"].check(-0.1, "advisor.temperature")
    with pytest.raises(SpecError, match="did you mean 'random'"):
        sch["unsure_input"].check("randon", "advisor.unsure_input")
    assert all(not s.static for s in sch)  # every parameter can be a grid axis
