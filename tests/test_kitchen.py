"""The kitchen env against the plain reference written from the paper, state by state."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.core.errors import SpecError
from hrljax.envs import kitchen as K
from hrljax.envs.kitchen import Kitchen
from hrljax.reference.kitchen_numpy import KitchenNumpy


def params(env, **over):
    return env.schema.leaves(**over)


def recipe_set(mask, n=3):
    return tuple(i for i in range(n) if mask >> i & 1)


def states_by_index(env, p):
    """The env state of every index (via the state-modification channel, Eq. 5)."""
    _, s0 = env.reset(jax.random.key(0), p)
    idx = jnp.arange(env.spec.num_states)
    return idx, jax.vmap(lambda i: env.set_state(s0, i, p))(idx)


@pytest.mark.parametrize("n, states, actions", [(3, 648, 7), (2, 108, 6), (1, 18, 5)])
def test_state_and_action_counts(n, states, actions):
    env = Kitchen({"n_objects": n})
    assert env.spec.num_states == states == 3 * 3**n * 2**n
    assert env.spec.num_actions == actions == 4 + n
    assert len(list(KitchenNumpy(n).states())) == states and KitchenNumpy(n).num_actions == actions


def test_index_roundtrip_and_layout_match_the_reference():
    env, ref = Kitchen(), KitchenNumpy(3)
    p = params(env)
    idx, states = states_by_index(env, p)
    np.testing.assert_array_equal(np.asarray(jax.vmap(env.index)(states)), np.arange(648))
    ref_states = list(ref.states())
    assert sorted(ref.index(s) for s in ref_states) == list(range(648))
    for s in ref_states:
        i = ref.index(s)
        assert int(states.arm[i]) == s[0]
        assert tuple(np.asarray(states.pos[i])) == s[1]
        assert recipe_set(int(states.bowl[i])) == tuple(sorted(s[2]))


def test_masks_allow_exactly_the_available_actions_in_all_648_states():
    env, ref = Kitchen(), KitchenNumpy(3)
    p = params(env)
    _, states = states_by_index(env, p)
    masks = np.asarray(jax.vmap(lambda s: env.action_mask(s, p))(states))
    for s in ref.states():
        expected = np.zeros(7, bool)
        expected[ref.available(s)] = True
        np.testing.assert_array_equal(masks[ref.index(s)], expected, err_msg=str(s))
    # the paper's examples, stated directly
    arm = np.asarray(states.arm)
    holding = (np.asarray(states.pos) == K.IN_ARM).any(1)
    assert not masks[arm == K.ARM_HOME][:, 2:5].any()  # nothing to grasp at home
    assert not masks[~holding][:, 5:].any()  # pour / put down only with an object grasped
    assert not masks[holding][:, 2:5].any()  # one object at a time
    assert masks.any(1).all()  # never a state without an action


@pytest.mark.parametrize("recipe", [0b011, 0b101, 0b110, 0b111, 0b100])
def test_every_transition_matches_the_reference(recipe):
    env, ref = Kitchen(), KitchenNumpy(3, recipe_set(recipe))
    p = params(env, recipe=recipe)
    _, states = states_by_index(env, p)
    step = jax.jit(jax.vmap(lambda s, a: env.step(None, s, a, p), in_axes=(None, 0)))
    actions = jnp.arange(7)
    checked = 0
    for s in ref.states():
        if ref.is_terminal(s):
            continue
        i = ref.index(s)
        obs, _, reward, done, info = step(jax.tree.map(lambda x: x[i], states), actions)
        for a in ref.available(s):
            s2, r, d, ok = ref.step(s, a)
            assert int(obs[a]) == ref.index(s2), (s, a)
            assert float(reward[a]) == r and bool(done[a]) == d and bool(info["success"][a]) == ok, (s, a)
            checked += 1
    assert checked > 200  # every non-terminal state with each of its actions


def test_reset_follows_the_paper_placement_rule():
    env = Kitchen()
    p = params(env)
    reset = jax.jit(jax.vmap(lambda k: env.reset(k, p)))
    obs, st = reset(jax.random.split(jax.random.key(1), 6000))
    pos = np.asarray(st.pos)
    assert (np.asarray(st.arm) == K.ARM_HOME).all() and (np.asarray(st.bowl) == 0).all()
    assert ((pos == K.AT_SHELF) | (pos == K.CLOSE_TO_BOWL)).all()
    assert ((pos == K.AT_SHELF).any(1) & (pos == K.CLOSE_TO_BOWL).any(1)).all()  # one at each location
    codes = (pos == K.CLOSE_TO_BOWL) @ (2 ** np.arange(3))
    counts = np.bincount(codes, minlength=8)
    assert counts[0] == counts[7] == 0
    assert stats.chisquare(counts[1:7]).pvalue > 1e-3  # uniform over the 6 placements
    # 'any' reaches all 8, 'fixed' gives the mask
    _, st_any = jax.vmap(lambda k: env.reset(k, params(env, placement="any")))(jax.random.split(jax.random.key(2), 400))
    assert len(np.unique((np.asarray(st_any.pos) == K.CLOSE_TO_BOWL) @ (2 ** np.arange(3)))) == 8
    _, st_fix = env.reset(jax.random.key(3), params(env, placement="fixed", placement_mask=0b110))
    assert tuple(np.asarray(st_fix.pos)) == (K.AT_SHELF, K.CLOSE_TO_BOWL, K.CLOSE_TO_BOWL)


def test_truncated_only_after_max_steps():
    env = Kitchen({"max_steps": 30})
    p = params(env)
    obs, s = env.reset(jax.random.key(0), p)
    for t in range(30):
        a = K.GO_TO_BOWL if t % 2 == 0 else K.GO_TO_SHELF
        obs, s, r, done, info = env.step(None, s, a, p)
        assert not bool(done) and float(r) == 0.0
        assert bool(info["truncated"]) == (t == 29)


@pytest.mark.parametrize("recipe", [0b011, 0b101])
def test_teacher_view_is_the_reference_shortest_path(recipe):
    env, ref = Kitchen(), KitchenNumpy(3, recipe_set(recipe), horizon=30)
    p = params(env, recipe=recipe)
    _, states = states_by_index(env, p)
    views = jax.jit(jax.vmap(lambda s: env.teacher_view(s, p)))(states)
    dist = ref.steps_to_success()
    starts = [s for s in ref.states() if s[0] == 0 and s[2] == frozenset() and all(x != 2 for x in s[1])]
    assert all(s in dist for s in starts)
    for s in ref.states():
        if ref.is_terminal(s):
            continue
        i = ref.index(s)
        np.testing.assert_array_equal(np.asarray(views.advantage[i]), ref.advantages(s, dist), err_msg=str(s))
        np.testing.assert_array_equal(np.asarray(views.disaster[i])[ref.available(s)],
                                      np.asarray(ref.disasters(s))[ref.available(s)], err_msg=str(s))
    assert not np.asarray(views.unsure).any() and not Kitchen.teacher_can_be_unsure  # what the note below rests on


def test_an_unsure_input_setting_on_the_kitchen_is_named_as_changing_nothing():
    """From a user walkthrough: an unsure_input axis on the kitchen gave pairs of identical
    cells with no word; its human is never unsure (the test above), so the grid says so."""
    from hrljax.experiment.grid import resolve
    from hrljax.experiment.spec import load_spec

    swept = resolve(load_spec("mint_kitchen_advice", overrides=['advisor.unsure_input=["skip","random"]']))
    assert any("advisor.unsure_input matters only where the human can be unsure" in n for n in swept.notes)
    assert not any("unsure_input" in n for n in resolve(load_spec("mint_kitchen_advice")).notes)


def test_subgoal_flags_name_the_recipe_ingredients_in_the_bowl():
    env = Kitchen()
    p = params(env, recipe=0b011)
    _, s = env.reset(jax.random.key(0), p)
    for bowl, expected in [(0b000, [0, 0, 0]), (0b001, [1, 0, 0]), (0b011, [1, 1, 0]), (0b100, [0, 0, 0])]:
        np.testing.assert_array_equal(np.asarray(env.subgoal_flags(s.replace(bowl=jnp.int32(bowl)), p)), expected)


def test_bad_settings_are_refused():
    with pytest.raises(SpecError, match="recipe"):
        Kitchen.resolve_static({"n_objects": 3}, {"recipe": [3, 8]})
    with pytest.raises(SpecError, match="recipe"):
        Kitchen.resolve_static({"n_objects": 3}, {"recipe": [0]})
    with pytest.raises(SpecError, match="placement_mask"):
        Kitchen.resolve_static({"n_objects": 2}, {"placement_mask": [4]})
    with pytest.raises(SpecError, match="mixed"):
        Kitchen.resolve_static({"n_objects": 1}, {"placement": ["mixed"], "recipe": [1]})
    with pytest.raises(SpecError, match="n_objects"):
        Kitchen.schema["n_objects"].check(6, "env.n_objects")
    assert Kitchen.resolve_static({"n_objects": 3}, {"recipe": [1, 7], "placement_mask": [0, 7]}) == {"n_objects": 3}
