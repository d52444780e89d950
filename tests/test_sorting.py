"""The sorting env against the plain reference written from the paper, state by state."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.envs import sorting as S
from hrljax.envs.sorting import Sorting
from hrljax.reference.sorting_numpy import SortingNumpy
from mint_runs import Runs


def params(env, **over):
    return env.schema.leaves(**over)


def state_of(env, p, index, weight=S.LOW, colour=S.ORANGE):
    _, s0 = env.reset(jax.random.key(0), p)
    s0 = s0.replace(weight=jnp.int32(weight), colour=jnp.int32(colour))
    return env.set_state(s0, index, p).replace(weight=jnp.int32(weight) if index < 4 else jnp.int32(index // 4))


def test_twelve_states_six_actions():
    env = Sorting()
    assert env.spec.num_states == 12 == len(SortingNumpy.states())
    assert env.spec.num_actions == 6 == len(S.ACTION_NAMES)


def test_masks_allow_exactly_the_available_actions_in_all_12_states():
    env, ref = Sorting(), SortingNumpy()
    p = params(env)
    for st in ref.states():
        i = ref.index(st)
        mask = np.asarray(env.action_mask(state_of(env, p, i), p))
        expected = np.zeros(6, bool)
        expected[ref.available(st)] = True
        np.testing.assert_array_equal(mask, expected, err_msg=str(st))
        if st[0] == S.EMPTY:
            assert not mask[S.DROP]  # only drop what was grasped
        if not (st[0] == S.EMPTY and st[1] == S.OBJECT):
            assert not mask[S.PICK_UP]  # only pick up next to the object, empty-handed


@pytest.mark.parametrize("weight", [S.LOW, S.HIGH])
def test_every_transition_matches_the_reference(weight):
    env, ref = Sorting(), SortingNumpy()
    p = params(env)
    n = 0
    for st in ref.states():
        if st[0] not in (S.EMPTY, weight):
            continue  # the arm can only hold this episode's object
        s = state_of(env, p, ref.index(st), weight=weight)
        for a in ref.available(st):
            obs, _, r, done, info = env.step(None, s, a, p)
            s2, r_ref, d_ref, ok = ref.step(st, a, weight)
            assert (float(r), bool(done), bool(info["success"])) == (r_ref, d_ref, ok), (st, a)
            if not d_ref:
                assert int(obs) == ref.index(s2), (st, a)
            n += 1
    assert n > 20


def test_weight_is_hidden_until_lifted_and_decides_the_box():
    env = Sorting()
    p = params(env)
    keys = jax.random.split(jax.random.key(4), 2000)
    obs, st = jax.vmap(lambda k: env.reset(k, p))(keys)
    assert (np.asarray(obs) == 0).all()  # EMPTY at HOME whatever the weight

    def sort_into(s, box_action):
        for a in (S.GO_TO_OBJECT, S.PICK_UP, box_action, S.DROP):
            o, s, r, done, info = env.step(None, s, a, p)
            if a == S.PICK_UP:
                lifted = o
        return lifted, r

    lifted, r1 = jax.vmap(lambda s: sort_into(s, S.GO_TO_BOX1))(st)
    _, r2 = jax.vmap(lambda s: sort_into(s, S.GO_TO_BOX2))(st)
    w = np.asarray(st.weight)
    np.testing.assert_array_equal(np.asarray(lifted), w * 4 + S.OBJECT)  # the robot knows once lifted
    np.testing.assert_array_equal(np.asarray(r1), np.where(w == S.LOW, 10.0, -10.0))
    np.testing.assert_array_equal(np.asarray(r2), np.where(w == S.HIGH, 10.0, -10.0))


def test_colour_is_independent_of_weight():
    env = Sorting()
    p = params(env)
    _, st = jax.vmap(lambda k: env.reset(k, p))(jax.random.split(jax.random.key(5), 8000))
    w, c = np.asarray(st.weight), np.asarray(st.colour)
    table = np.array([[np.sum((w == a) & (c == b)) for b in (S.ORANGE, S.BLUE)] for a in (S.LOW, S.HIGH)])
    assert stats.chi2_contingency(table).pvalue > 1e-3
    assert abs((w == S.HIGH).mean() - 0.5) < 0.03 and abs((c == S.BLUE).mean() - 0.5) < 0.03
    _, st9 = jax.vmap(lambda k: env.reset(k, params(env, p_high=0.9)))(jax.random.split(jax.random.key(6), 4000))
    assert abs((np.asarray(st9.weight) == S.HIGH).mean() - 0.9) < 0.02


@pytest.mark.parametrize("colour", [S.ORANGE, S.BLUE])
def test_teacher_view_is_the_reference_belief(colour):
    env, ref = Sorting(), SortingNumpy(horizon=30)
    p = params(env)
    for st in ref.states():
        v = env.teacher_view(state_of(env, p, ref.index(st), colour=colour), p)
        np.testing.assert_array_equal(np.asarray(v.advantage), ref.advantages(st), err_msg=str(st))
        np.testing.assert_array_equal(np.asarray(v.disaster), ref.disasters(st), err_msg=str(st))
        assert bool(v.unsure) == ref.unsure(st)
        np.testing.assert_array_equal(np.asarray(v.options), ref.options(st), err_msg=str(st))
        np.testing.assert_array_equal(np.asarray(v.hypothesis), ref.hypothesis(st, colour), err_msg=str(st))
        # the view never depends on the hidden weight
        other = env.teacher_view(state_of(env, p, ref.index(st), weight=S.HIGH, colour=colour).replace(
            weight=jnp.int32(S.HIGH)), p)
        jax.tree.map(np.testing.assert_array_equal, v, other)


def test_set_state_puts_an_object_of_that_weight_in_the_arm():
    env = Sorting()
    p = params(env)
    _, s = env.reset(jax.random.key(0), p)
    s = s.replace(weight=jnp.int32(S.LOW))
    s2 = env.set_state(s, S.HIGH * 4 + S.BOX2, p)
    assert (int(s2.held), int(s2.pos), int(s2.weight)) == (S.HIGH, S.BOX2, S.HIGH)
    _, _, r, done, info = env.step(None, s2, S.DROP, p)
    assert float(r) == 10.0 and bool(info["success"])
    s3 = env.set_state(s2, S.OBJECT, p)  # the human takes the object back: its weight stays
    assert (int(s3.held), int(s3.pos), int(s3.weight)) == (S.EMPTY, S.OBJECT, S.HIGH)
    assert [int(env.index(env.set_state(s, i, p))) for i in range(12)] == list(range(12))


def test_truncated_only_after_max_steps():
    env = Sorting({"max_steps": 7})
    p = params(env)
    _, s = env.reset(jax.random.key(0), p)
    for t in range(7):
        _, s, r, done, info = env.step(None, s, S.GO_TO_BOX1 if t % 2 == 0 else S.GO_TO_HOME, p)
        assert not bool(done) and bool(info["truncated"]) == (t == 6)


# -- the paper's sorting claims (Fig. 9), through the MINT trial ----------------------------
NO_SC = {"beta_increase": 0.0}
RANDOM_BOX = {"p_suggest": 1.0, "unsure_input": "random"}
SORTING_CELLS = [
    (NO_SC, RANDOM_BOX),  # Fig. 9B: random box advice, no self-confidence
    ({}, RANDOM_BOX),  # Fig. 9C: the same with self-confidence (delta 0.2, I_min 7)
    ({}, {"p_feedback": 1.0}),  # Fig. 9A: useful structural feedback (box: "I don't know")
    ({}, {}),  # no input
    ({}, {"p_suggest": 1.0, "unsure_input": "hypothesis", "p_accept": 0.5}),  # colour sorter, half-stubborn
]


@pytest.fixture(scope="module")
def sorting_runs():
    return Runs(Sorting(), SORTING_CELLS, episodes=30, seeds=12, n_eval=20)


def test_random_box_input_needs_self_confidence(sorting_runs):
    """Fig. 9B/C: random box advice stalls learning without self-confidence, not with it."""
    without, with_sc = sorting_runs[0], sorting_runs[1]
    assert without["eval_reward"][:, -5:].mean() < 5.0
    assert with_sc["eval_reward"][:, -5:].mean() > 9.0
    assert with_sc["robot_rejections"][:, 9:].sum() > 0 and with_sc["robot_rejections"][:, :9].sum() == 0
    np.testing.assert_array_equal(with_sc["rejections_accepted"], with_sc["robot_rejections"])  # p_accept = 1
    np.testing.assert_allclose(with_sc["beta"][0], np.minimum(np.maximum(np.arange(30) - 8, 0) * 0.2, 1.0),
                               atol=1e-6)


def test_structural_feedback_helps_and_never_names_a_box(sorting_runs):
    """Fig. 9A: feedback on the structure only speeds learning over no input."""
    feedback, alone = sorting_runs[2], sorting_runs[3]
    assert feedback["eval_reward"][:, :10].mean() > alone["eval_reward"][:, :10].mean()
    assert feedback["feedback_given"].sum() > 0 and feedback["advice_given"].sum() == 0
    assert (alone["advice_given"] == 0).all() and (alone["feedback_given"] == 0).all()


def test_a_stubborn_human_refuses_some_questionings(sorting_runs):
    colour = sorting_runs[4]
    asked, accepted = colour["robot_rejections"].sum(), colour["rejections_accepted"].sum()
    assert asked > 20 and 0 < accepted < asked
    assert stats.binomtest(int(accepted), int(asked), 0.5).pvalue > 1e-3
