"""The MJX bag-shaking backend keeps the Env contract: same spec, metrics and info as the
kinematic backend, Q(lambda) and the episodic trial run on it unchanged under vmap, and a
run's numbers do not depend on its place in a batch."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import KinematicBagShake
from hrljax.envs.bag_shake.mjx import MjxBagShake, load_mj_model, object_offsets
from hrljax.learners.q_lambda import QLambda
from hrljax.reference.bag_shake_mujoco import BagShakeMujocoReference
from hrljax.trials.episodic import EpisodicTrial

STATIC = {"backend": "mjx", "max_actions": 12}


def test_one_setting_switches_the_backend():
    env = KinematicBagShake.build({"backend": "mjx"})
    assert isinstance(env, MjxBagShake) and env.name == "bag_shake"
    kin = KinematicBagShake.build({})
    assert env.spec == kin.spec and env.spec.num_states == 19 and env.spec.num_actions == 19
    assert env.metrics == kin.metrics and env.max_steps == kin.max_steps == 100


def test_step_outputs_match_the_kinematic_backend():
    """obs, reward, done and every ``info`` entry: same names, shapes and dtypes."""
    params = KinematicBagShake.schema.leaves()
    out = {}
    for name, env in (("kin", KinematicBagShake.build({})), ("mjx", KinematicBagShake.build({"backend": "mjx"}))):
        def one(key, env=env):
            obs, state = env.reset(key, params)
            mask = env.action_mask(state, params)
            return obs, mask, env.step(key, state, jnp.int32(grid.state_index(1, 3)), params)
        out[name] = jax.eval_shape(one, jax.random.key(0))
    shapes = jax.tree.map(lambda s: (s.shape, s.dtype), out)
    assert shapes["kin"][:2] == shapes["mjx"][:2]
    kin_obs, _, kin_r, kin_done, kin_info = shapes["kin"][2]
    mjx_obs, _, mjx_r, mjx_done, mjx_info = shapes["mjx"][2]
    assert (kin_obs, kin_r, kin_done) == (mjx_obs, mjx_r, mjx_done)
    assert kin_info == mjx_info
    assert set(mjx_info) >= {m.name for m in MjxBagShake.metrics} | {"truncated"}


def test_mjx_settings_are_checked():
    schema = KinematicBagShake.schema
    with pytest.raises(SpecError, match="mjx_substeps"):
        schema["mjx_substeps"].check(1, "env.mjx_substeps")
    with pytest.raises(SpecError, match="servo_hz"):
        schema["servo_hz"].check(0.0, "env.servo_hz")
    with pytest.raises(SpecError, match="mjx_iterations"):
        schema["mjx_iterations"].check(0, "env.mjx_iterations")
    with pytest.raises(SpecError, match="bag_mass_g"):
        schema["bag_mass_g"].check(-1.0, "env.bag_mass_g")
    with pytest.raises(SpecError, match="mjx_table_contact"):
        schema["mjx_table_contact"].check("sticky", "env.mjx_table_contact")
    numerics = ("mjx_substeps", "mjx_iterations", "mjx_ls_iterations", "mjx_warmstart", "mjx_unroll",
                "mjx_table_contact")
    assert all(schema[n].static and not schema[n].keyed for n in numerics)
    assert not schema["servo_hz"].static and not schema["bag_mass_g"].static


def test_the_servo_stability_bound_is_where_semi_implicit_euler_turns_unstable():
    """Independently of the closed form: the spectral radius of one semi-implicit Euler
    step (v first, then x) of the critically damped servo crosses 1 at SERVO_STABLE_WH."""
    from hrljax.envs.bag_shake.mjx import SERVO_STABLE_WH

    def radius(wh, w=2 * np.pi * 10.0):
        h = wh / w
        kp, kv = w * w, 2.0 * w  # per unit mass
        # state (x, v): v' = v + h (-kp x - kv v); x' = x + h v'
        step = np.array([[1.0 - h * h * kp, h * (1.0 - h * kv)], [-h * kp, 1.0 - h * kv]])
        return np.max(np.abs(np.linalg.eigvals(step)))

    assert radius(SERVO_STABLE_WH * 0.999) < 1.0 < radius(SERVO_STABLE_WH * 1.001)
    assert radius(0.43) < 0.8  # the default's longest step (48 a move, 10 Hz): well inside


def test_too_few_physics_steps_for_the_servo_is_a_named_error(capsys):
    """Through the CLI: 25 steps a move at 10 Hz is refused with the allowed range, 26 is
    accepted; a slower servo (5 Hz) allows 24; a grid cell with a faster servo is caught
    even when the others are fine; the kinematic backend is not concerned."""
    from hrljax.cli import main

    def show(*sets):
        code = main(["show", "q_lambda_bag_shake_mjx", *[a for s in sets for a in ("--set", s)]])
        return code, capsys.readouterr().err

    code, err = show("env.mjx_substeps=25")
    assert code == 2 and "env.mjx_substeps = 25" in err and "mjx_substeps >= 26" in err and "Traceback" not in err
    assert show("env.mjx_substeps=26")[0] == 0
    assert show("env.mjx_substeps=24", "env.servo_hz=5")[0] == 0
    code, err = show("env.servo_hz=[10,20]")  # 20 Hz at the default 48 steps: w h = 0.86
    assert code == 2 and "servo_hz = 20" in err and "mjx_substeps >= 51" in err
    for huge in ("env.spacing_mm=1e30", "env.bag_length_m=1e30"):  # allowed values: an OverflowError's traceback
        code, err = show(huge)
        assert code == 2 and "no mjx_substeps up to its bound of 4096" in err and "Traceback" not in err, err
    assert main(["show", "q_lambda_bag_shake", "--set", "env.mjx_substeps=4"]) == 0


def test_the_empty_bags_swing_bound_is_read_from_mujocos_own_model(capsys):
    """From a user walkthrough: at 30 g objects, zeta 0.9, a 1 g bag or 20 objects the
    physics turned NaN once the bag emptied (the damping is set for the loaded bag and
    integrated explicitly), and the run wrote ordinary-looking numbers. The check's c h / I
    equals the one MuJoCo's C model gives (its damping written by the reference, the
    inertia 1 / (M^-1)_hh of the empty bag's swing hinge); past the bound the CLI refuses
    in one line, with the steps that would do; the defaults are far inside."""
    import mujoco

    from hrljax.cli import main
    from hrljax.envs.bag_shake.mjx import SWING_STABLE_CH_I, empty_swing_ratio, longest_move

    defaults = {k: float(v) for k, v in KinematicBagShake.schema.defaults().items() if isinstance(v, (int, float))}
    for over in ({}, {"object_mass_g": 30.0}, {"swing_damping": 0.9, "bag_length_m": 0.4}, {"bag_mass_g": 1.0}):
        p = dict(defaults, **over)
        ref = BagShakeMujocoReference(p, 0.6, 1e3, np.ones(5, np.float32))
        mujoco.mj_forward(ref.m, ref.d)
        dof = ref._dof("swing_x")
        unit = np.zeros(ref.m.nv)
        unit[dof] = 1.0
        inv = np.zeros(ref.m.nv)
        mujoco.mj_solveM(ref.m, ref.d, inv.reshape(1, -1), unit.reshape(1, -1))
        h = longest_move(p)[1] / 48
        assert empty_swing_ratio(48, 5, p) == pytest.approx(ref.m.dof_damping[dof] * h * inv[dof], rel=1e-3), over
    assert empty_swing_ratio(48, 5, defaults) < 0.45 * SWING_STABLE_CH_I

    def show(*sets):
        code = main(["show", "q_lambda_bag_shake_mjx", *[a for s in sets for a in ("--set", s)]])
        return code, capsys.readouterr().err

    for bad, need in (("env.object_mass_g=30", 60), ("env.swing_damping=0.9", 62), ("env.n_objects=20", 80)):
        code, err = show(bad)
        assert code == 2 and "once the bag is empty" in err and f"mjx_substeps >= {need}" in err, err
        assert "Traceback" not in err and err.count("\n") <= 3
        assert show(bad, f"env.mjx_substeps={need}")[0] == 0
    assert show("env.object_mass_g=20")[0] == 0  # 1.6: inside the bound
    assert main(["show", "q_lambda_bag_shake", "--set", "env.object_mass_g=30"]) == 0  # kinematic: not concerned


def test_a_run_whose_physics_goes_non_finite_has_a_nan_time():
    """Past every bound (2 kg objects, which the check above refuses): the physics is NaN
    within the first move, and the step's time to empty says so, so that the runner counts
    the run among the non-finite ones instead of a bag that never emptied."""
    env = KinematicBagShake.build(STATIC)
    ok, bad = (KinematicBagShake.schema.leaves(**over) for over in ({}, {"object_mass_g": 2000.0}))

    def one(p):
        _, state = env.reset(jax.random.key(0), p)
        return env.step(jax.random.key(0), state, jnp.int32(grid.state_index(1, 3)), p)

    for p, finite in ((ok, True), (bad, False)):
        _, state, _, _, info = jax.jit(one)(p)
        assert bool(jnp.all(jnp.isfinite(state.qpos))) is finite
        assert bool(jnp.isfinite(info["duration_s"])) is finite


def test_reference_refuses_another_object_count():
    p = {s.name: float(s.default) for s in KinematicBagShake.schema if s.kind == "float"}
    with pytest.raises(ValueError, match="five objects"):
        BagShakeMujocoReference(p, 0.6, 20.0, [0.1, 0.2, 0.3])


@pytest.mark.parametrize("n", [1, 3, 8])
def test_other_object_counts_build_the_same_scene(n):
    m = load_mj_model(n)
    assert (m.nbody, m.neq, m.npair, m.nv) == (3 + n, n, n, 5 + 3 * n)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)  # only the pairs collide
    np.testing.assert_allclose(m.eq_data[:, 3:5], object_offsets(n), atol=1e-9)  # each on the knot


# -- Q(lambda) and the episodic trial, unchanged --------------------------------------
def make_trial():
    env = KinematicBagShake.build(STATIC)
    learner = QLambda(QLambda.resolve_static({}, {"gamma": [0.9], "lambda": [0.5]}))
    trial = EpisodicTrial({"episodes": 2}).make(env, learner)
    # a short knot (4 mm) so that bags empty within the 12-action horizon
    env_params = env.schema.leaves(knot_length_mm=4.0)
    params = {"env": env_params, "learner": learner.schema.leaves(), "advisor": {}, "trial": {}}
    return env, trial, params


ENV, TRIAL, PARAMS = make_trial()
RUN_KEYS = keys.run_keys(11, np.zeros(6, np.uint32), np.arange(6, dtype=np.uint32))
_batched = jax.jit(jax.vmap(TRIAL, in_axes=(0, None)))


@pytest.fixture(scope="module")
def batch():
    idx = np.array([0, 1, 2, 3])
    return idx, jax.tree.map(np.asarray, _batched(RUN_KEYS[idx], PARAMS))


def test_q_lambda_and_the_episodic_trial_run_on_mjx(batch):
    _, m = batch
    names = {s.name for s in EpisodicTrial({"episodes": 2}).metric_specs(ENV, QLambda({}))}
    assert set(m) == names
    for name, v in m.items():
        assert v.shape == (4, 2) and np.all(np.isfinite(v)), name
    steps = m["steps"]
    assert np.all((steps >= 1) & (steps <= 12))
    # every legal action is a move along exactly one axis
    np.testing.assert_array_equal(m["moves_x"] + m["moves_y"] + m["moves_z"], steps)
    assert np.all(m["duration_s"] >= 0.16 * (steps - 1) - 1e-4)  # no move is shorter than 0.16 s
    assert m["success"].sum() >= 1 and (m["success"] == 0).sum() >= 1  # both endings happen
    np.testing.assert_array_equal(m["reward"] > 0, m["objects_out"] > 0)
    np.testing.assert_array_equal(m["success"] == 1, m["objects_out"] == 5)
    assert len({tuple(r) for r in m["moves_y"]}) > 1  # seeds explore differently


def test_a_run_is_the_same_in_another_batch(batch):
    """Bit for bit: runs 0 and 2 inside a batch of other runs, in other places."""
    idx, m = batch
    other = np.array([2, 5, 0, 4])
    m2 = jax.tree.map(np.asarray, _batched(RUN_KEYS[other], PARAMS))
    for name in m:
        np.testing.assert_array_equal(m2[name][2], m[name][0], err_msg=name)
        np.testing.assert_array_equal(m2[name][0], m[name][2], err_msg=name)


@pytest.mark.slow
def test_a_run_alone_matches_its_batch(batch):
    """A run alone against the same run inside the batch of four.

    Not bit for bit on the CPU: XLA compiles MJX's constraint solver differently for a
    different batch size, which moves the physics state at the 1e-7 level (the
    same-size batch above is bitwise); the metrics of this short run agree to float
    rounding and every count is equal."""
    _, m = batch
    alone = jax.tree.map(np.asarray, jax.jit(TRIAL)(RUN_KEYS[1], PARAMS))
    for name in ("steps", "moves_x", "moves_y", "moves_z", "objects_out", "success", "knot_opened"):
        np.testing.assert_array_equal(alone[name], m[name][1], err_msg=name)
    for name in ("reward", "duration_s"):
        np.testing.assert_allclose(alone[name], m[name][1], rtol=1e-5, err_msg=name)
