"""The picture of the MJX scene: a trajectory of given actions, drawn without GL."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import EpisodeNoise, KinematicBagShake
from hrljax.envs.bag_shake.render import action_index, render_png, simulate_actions

ENV = KinematicBagShake.build({"backend": "mjx"})
PARAMS = ENV.schema.leaves()
NOISE = EpisodeNoise(jnp.float32(0.6), jnp.float32(5.0), jnp.asarray([0.1, 0.2, 0.3, 0.4, 0.5], jnp.float32))
ACTIONS = [action_index(a) for a in "Y3,Y-3,Y3,Y-3,C,Z-2,C".split(",")]


def test_action_names():
    assert action_index("C") == grid.CENTRE
    assert [grid.NAMES[action_index(n)] for n in ("Y3", "x-2", "Z1")] == ["Y+3", "X-2", "Z+1"]
    with pytest.raises(ValueError):
        action_index("W2")


@pytest.fixture(scope="module")
def traced():
    return simulate_actions(ENV, PARAMS, ACTIONS, noise=NOISE)


def test_trajectory_is_the_simulated_scene(traced):
    trace, states, taken = traced
    assert taken == ACTIONS
    n_steps = len(ACTIONS) * ENV.n_sub
    assert trace["time_s"].shape == (n_steps,) and trace["qpos"].shape == (n_steps, ENV.mj_model.nq)
    assert np.all(np.diff(trace["time_s"]) > 0)
    # the bag keeps its length: the knot hangs bag_length_m from the gripper
    grip = trace["grip_pos"] + np.array([0.0, 0.0, float(PARAMS["drop_height_m"])])
    np.testing.assert_allclose(np.linalg.norm(trace["knot_pos"] - grip, axis=1), 0.25, atol=1e-4)
    # the gripper follows its reference within a few millimetres
    assert np.abs(trace["grip_pos"] - trace["ref_pos"]).max() < 3e-3
    # the short knot opens during the Y shaking and the objects end on the table
    assert bool(states[3].opened)
    assert np.all(trace["obj_pos"][-1, :, 2] < 0.01)


def test_a_policy_is_followed_until_the_bag_is_empty(traced):
    """A policy (the policy figure's greedy one) drives the same steps as its actions given
    in advance, and its rollout stops at the action that empties the bag."""
    trace, states, _ = traced
    emptied = [bool(np.all(np.isfinite(np.asarray(s.reg_s)))) for s in states]
    expected = emptied.index(True) + 1 if any(emptied) else len(ACTIONS)
    replay = lambda obs, state: ACTIONS[int(state.step)]  # noqa: E731
    got, got_states, taken = simulate_actions(ENV, PARAMS, replay, noise=NOISE, steps=len(ACTIONS))
    assert taken == ACTIONS[:expected]
    np.testing.assert_array_equal(got["qpos"], trace["qpos"][: len(got["qpos"])])
    np.testing.assert_array_equal(np.asarray(got_states[-1].reg_s), np.asarray(states[expected - 1].reg_s))
    with pytest.raises(ValueError, match="no action to take"):
        simulate_actions(ENV, PARAMS, replay, noise=NOISE)  # a policy without steps


def test_png_without_gl(tmp_path, traced):
    path = tmp_path / "bag.png"
    used = render_png(path, ENV, PARAMS, ACTIONS, frames=3, how="matplotlib", traced=traced)
    assert used == "matplotlib"
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_the_frames_look_across_the_gripper_s_main_motion(traced):
    """Y shaking is drawn from the side camera (looking along X), X shaking from the front one
    (looking along Y): from the side a policy that shakes along X, the knot turned to 90 deg,
    showed frames without motion."""
    import mujoco

    from hrljax.envs.bag_shake.render import VIEWS, view_axis

    trace, _, _ = traced
    assert view_axis(trace) == 1 and VIEWS[1][0] == "side"
    along_x = {"grip_pos": trace["grip_pos"][:, [1, 0, 2]]}  # the same course turned onto X
    assert view_axis(along_x) == 0 and VIEWS[0][0] == "front"
    for camera, _ in VIEWS.values():
        assert mujoco.mj_name2id(ENV.mj_model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0, camera
