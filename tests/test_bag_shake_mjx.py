"""The MJX bag-shaking backend against the knot paper's physics (Sec. V) and CPU MuJoCo.

Every test here drives the physics through the same three jitted, vmapped functions
(reset, the gripper's reference of a move, and ``simulate`` with its per-physics-step
trace) on a batch of ``B`` bags, so the file compiles one MJX program. The contract
(trial, learner, batch invariance) is in ``test_bag_shake_mjx_contract.py``.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.envs.bag_shake import grid, knot
from hrljax.envs.bag_shake.kinematic import EpisodeNoise, KinematicBagShake
from hrljax.reference.bag_shake_mujoco import BagShakeMujocoReference

B = 16
ENV = KinematicBagShake.build({"backend": "mjx"})
DEFAULTS = {k: np.asarray(v) for k, v in ENV.schema.leaves().items()}  # host values: the checks compute with them
N_OBJ = int(ENV.static["n_objects"])
G = knot.G

_reset = jax.jit(jax.vmap(ENV.reset_with))
_reference = jax.jit(jax.vmap(ENV.move_reference))
_simulate = jax.jit(jax.vmap(partial(ENV.simulate, trace=True)))


def batch_params(**over):
    """Env params for ``B`` bags: defaults, overridden by scalars or length-B lists."""
    out = {}
    for name, default in DEFAULTS.items():
        value = np.broadcast_to(np.asarray(over.pop(name, default), np.asarray(default).dtype), (B,))
        out[name] = jnp.asarray(value)
    assert not over, f"unknown settings {over}"
    return out


def noise(friction, knot_length_mm, thresholds=(0.2, 0.5, 0.9, 1.4, 2.2)):
    f = np.broadcast_to(np.asarray(friction, np.float32), (B,))
    length = np.broadcast_to(np.asarray(knot_length_mm, np.float32), (B,))
    th = np.broadcast_to(np.asarray(thresholds, np.float32), (B, N_OBJ))
    return EpisodeNoise(jnp.asarray(f), jnp.asarray(length), jnp.asarray(th))


def act(state, actions, p):
    """One action per bag (``actions``: int[B]); the state, step rewards and trace."""
    actions = jnp.asarray(actions, jnp.int32)
    pos, vel, acc, h = _reference(state, actions, p)
    new, reward, trace = _simulate(state, pos, vel, acc, h, p)
    return new.replace(pos=actions, step=state.step + 1), np.asarray(reward), trace


def shake(axis_of_run, level, moves):
    """Action sequences: from the centre to ``level`` on each run's axis, then mirror moves."""
    first = [grid.state_index(a, level) for a in axis_of_run]
    seqs = [first]
    for i in range(moves - 1):
        sign = -1 if i % 2 == 0 else 1
        seqs.append([grid.state_index(a, sign * level) for a in axis_of_run])
    return seqs


def time_to_empty(state):
    reg = np.asarray(state.reg_s)
    return np.where(np.isfinite(reg).all(axis=1), np.max(np.where(np.isfinite(reg), reg, 0), axis=1), np.inf)


# -- Eq. 6: the hanging bag ------------------------------------------------------------
ALPHAS = np.repeat([10.0, 30.0, 50.0, 65.0], 4)
THRESH = 1.0 / (2.0 * np.cos(np.deg2rad(ALPHAS)))
MUS = THRESH * np.tile([0.9, 0.97, 1.03, 1.1], 4)


def hang(knot_length_mm, holds):
    """Bags hanging still at the centre (``holds`` zero moves of 0.25 s) over the mu x alpha grid.

    Pure Coulomb sliding (Eq. 5): no preload, no elastic spring-back (tau = 1e4 s) and a
    fast slip rate, so any positive excess slides the knot open within a fraction of a
    second and any negative one leaves it exactly where it is.
    """
    p = batch_params(handle_angle_deg=ALPHAS, knot_preload_n=0.0, relax_time_s=1e4, slip_mobility=1e4,
                     dwell_s=0.25)
    _, state = _reset(noise(MUS, knot_length_mm))
    traces = []
    for _ in range(holds):
        state, _, trace = act(state, [grid.CENTRE] * B, p)
        traces.append(trace)
    return state, traces


def test_simulated_hanging_load_gives_eq6_excess():
    """The handles' force on the still-hanging objects, from the simulation, is their weight,
    and the knot model turns it into ``E = m g (1 / (2 cos alpha) - mu)`` (Eqs. 4-6)."""
    _, (trace,) = hang(knot_length_mm=1e6, holds=1)
    settled = slice(ENV.n_sub // 2, None)  # after the soft holds' first 0.1 s of settling
    load = np.asarray(trace.load)[:, settled].mean(axis=1)
    weight = N_OBJ * DEFAULTS["object_mass_g"] * 1e-3 * G
    np.testing.assert_allclose(load[:, 2], weight, rtol=2e-3)
    np.testing.assert_allclose(load[:, :2], 0.0, atol=1e-6)
    excess = np.asarray(trace.excess)[:, settled].mean(axis=1)
    expected = weight * (THRESH - MUS)
    np.testing.assert_allclose(excess, expected, rtol=5e-3, atol=2e-5)
    assert np.all(np.sign(excess) == np.sign(expected))


def test_hanging_bag_opens_iff_eq6_fails():
    """Eq. 6 in the model: over a mu x alpha sweep (mu 10 % and 3 % either side of
    1 / (2 cos alpha), alpha 10-65 deg) the still-hanging bag opens iff mu < 1 / (2 cos alpha)."""
    state, _ = hang(knot_length_mm=20.0, holds=4)
    opened = np.asarray(state.opened)
    np.testing.assert_array_equal(opened, ~np.asarray(knot.static_closed(MUS, np.deg2rad(ALPHAS))))
    closed_slip = np.asarray(state.slip_mm)[~opened]
    np.testing.assert_array_equal(closed_slip, 0.0)  # a negative excess never slides the knot
    assert opened.sum() == 8


# -- Section V: the direction of shaking -----------------------------------------------
def shaking_runs(moves=60):
    """Four seeds each: shaking along Y, along Z and along X with the knot along Y (0 deg),
    and along X with the knot along X (90 deg); equal amplitude (+-90 mm) and number of moves."""
    axes = np.repeat([1, 2, 0, 0], 4)
    knot_deg = np.repeat([0.0, 0.0, 0.0, 90.0], 4)
    p = batch_params(knot_axis_deg=knot_deg)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(2024), i))(jnp.tile(jnp.arange(4), 4))
    noise_ = jax.jit(jax.vmap(ENV.sample_noise))(keys, p)
    _, state = _reset(noise_)
    rewards, first_trace = [], None
    for actions in shake(axes, 3, moves):
        state, reward, trace = act(state, actions, p)
        first_trace = trace if first_trace is None else first_trace
        rewards.append(reward)
    return state, np.sum(rewards, axis=0), first_trace


@pytest.fixture(scope="module")
def shaken():
    return shaking_runs()


def progress(state):
    """How far each knot got: 1 once open, else its slip as a fraction of its length."""
    frac = np.asarray(state.slip_mm) / np.asarray(state.noise.knot_length_mm)
    return np.where(np.asarray(state.opened), 1.0, frac).reshape(4, 4)


def test_shaking_along_the_knot_empties_sooner_than_vertically(shaken):
    """Same knots (same seeds), same amplitude and number of moves: along the knot (Y) the
    bag empties sooner (or the knot gets further) than across it (X), and vertical shaking,
    which scales the pull and the normal load together, never moves the knot at all."""
    state, rewards, _ = shaken
    t = time_to_empty(state).reshape(4, 4)  # rows: Y, Z, X (knot along Y), X (knot along X)
    prog = progress(state)
    assert np.isfinite(t[0]).any(), t  # shaking along the knot does empty bags
    assert np.all(t[0] <= t[1]) and np.all(t[0] <= t[2]), t
    assert np.all(prog[0] > prog[2]) and np.all(prog[2] > 0.0), prog
    np.testing.assert_array_equal(prog[1], 0.0)  # vertical: not a micrometre of slip
    assert not np.isfinite(t[1]).any()
    assert rewards.reshape(4, 4)[0].mean() > rewards.reshape(4, 4)[2].mean()


def test_the_opening_axis_follows_the_knot(shaken):
    """Turn the knot by 90 deg and shaking along X does what shaking along Y did."""
    state, _, _ = shaken
    t = time_to_empty(state).reshape(4, 4)
    prog = progress(state)
    # same seeds, the scene turned by 90 deg: the bag's two hinges are nested, not
    # symmetric, so the numbers agree closely but not to the bit
    np.testing.assert_allclose(prog[3], prog[0], rtol=0.02)
    np.testing.assert_allclose(t[3], t[0], rtol=0.05)
    assert np.all(prog[3] > prog[2])


def test_eq7_reward_and_scale_from_the_simulated_table(shaken):
    state, rewards, _ = shaken
    reg = np.asarray(state.reg_s)
    done = np.isfinite(reg).all(axis=1)
    assert done.sum() >= 2
    # the rewards summed over the episode are Eq. 7 of the registration times (t_j in minutes)
    expected = np.sum(np.where(np.isfinite(reg), DEFAULTS["reward_time_unit_s"] / np.where(np.isfinite(reg), reg, 1), 0), 1)
    np.testing.assert_allclose(rewards, expected, rtol=1e-5)
    # registrations fall on scale readings, after the objects left the bag
    assert np.all(np.isclose(reg[done] / 0.25, np.round(reg[done] / 0.25), atol=1e-4))
    assert np.all(reg[done] > np.asarray(state.leave_s)[done])
    # long after landing the scale reads the objects' weight (5 x 10 g)
    np.testing.assert_allclose(np.asarray(state.scale_g)[done], N_OBJ * DEFAULTS["object_mass_g"], rtol=0.01)


def test_knot_is_driven_by_the_constraint_forces(shaken):
    """``knot.load_force`` of the simulated accelerations is the holds' constraint force."""
    _, _, trace = shaken
    hold = np.asarray(trace.hold_force).sum(axis=2)  # all objects are held in the first move
    load = np.asarray(trace.load)
    np.testing.assert_allclose(load, hold, rtol=1e-4, atol=1e-6)
    assert np.abs(load[..., 1]).max() > 0.1  # the Y move really pulls sideways


# -- Section V: a downward acceleration ------------------------------------------------
DROP = np.tile([0.0, 0.25, 0.5, 0.75, 0.9, 0.95, 1.0, 0.0], 2) * G


def y_move_while_dropping():
    """A Y3 -> Y-3 move (after C -> Y3) with the gripper also accelerating downwards at
    ``DROP`` the whole move (the knot paper's "accelerate ... downwards at g - eps and
    oscillate it over the Y axis"). The scene is raised (gripper 3 m up) so the drop has
    room; the knot cannot open (l = 1 m) so the slip gained is comparable."""
    p = batch_params(drop_height_m=3.0)
    _, state = _reset(noise(0.6, 1000.0))
    state, _, _ = act(state, [grid.state_index(1, 3)] * B, p)
    pos, vel, acc, h = _reference(state, jnp.full(B, grid.state_index(1, -3), jnp.int32), p)
    t = jnp.arange(ENV.n_sub, dtype=jnp.float32)[None, :] * h[:, None]
    a_d = jnp.asarray(DROP, jnp.float32)[:, None]
    pos = pos.at[..., 2].add(-0.5 * a_d * t * t)
    vel = vel.at[..., 2].add(-a_d * t)
    acc = acc.at[..., 2].add(-a_d)
    new, _, trace = _simulate(state, pos, vel, acc, h, p)
    return np.asarray(new.slip_mm - state.slip_mm)[:7], trace


@pytest.fixture(scope="module")
def dropped():
    return y_move_while_dropping()


def test_downward_acceleration_near_g_removes_the_normal_load(dropped):
    """Eq. 8 in the simulation: the handles' vertical load is m (g - a_d), zero near a_d = g."""
    _, trace = dropped
    fz = np.asarray(trace.load)[:7, :, 2].mean(axis=1)
    weight = N_OBJ * DEFAULTS["object_mass_g"] * 1e-3 * G
    assert np.all(np.diff(fz) < 0)
    assert fz[0] == pytest.approx(weight, rel=0.1)
    assert abs(fz[-1]) < 0.02 * weight


def test_dropping_while_shaking_does_not_help_a_hanging_bag(dropped):
    """A finding that disagrees with Section V's "ideal": when the gripper itself drops, the
    swinging bag's sideways pull falls with the normal load (both come from the effective
    gravity g - a_d of a pendulum), so the knot slips *less* the closer a_d is to g."""
    slip, _ = dropped
    assert np.all(np.diff(slip) < 0), slip
    assert slip[-1] < 0.8 * slip[0]  # a drop at g loses over a fifth of the slip


# -- the CPU MuJoCo reference ----------------------------------------------------------
def test_matches_cpu_mujoco_reference_at_other_masses():
    """The reference follows a changed object and bag mass as MJX does (the C engine keeps a
    simple body's mass matrix in dof_M0, which the reference must rewrite): the slip and the
    pendulum after a few moves agree at 25 g objects and an 8 g bag."""
    over = {"object_mass_g": 25.0, "bag_mass_g": 8.0}
    p = batch_params(**over)
    p_host = {k: float(over.get(k, v)) for k, v in DEFAULTS.items()}
    th = (0.2, 0.5, 0.9, 1.4, 2.2)
    _, state = _reset(noise(0.6, 1e3, th))
    ref = BagShakeMujocoReference(p_host, 0.6, 1e3, np.asarray(th, np.float32))
    for actions in shake([1] * B, 3, 3):
        state, _, _ = act(state, actions, p)
        ref.step(actions[0])
        np.testing.assert_allclose(np.asarray(state.slip_mm)[0], ref.slip, rtol=0.05, atol=0.05)
        np.testing.assert_allclose(np.asarray(state.qpos)[0], ref.d.qpos, atol=0.02)


def test_matches_cpu_mujoco_reference_step_by_step():
    """Sixteen short episodes against :class:`BagShakeMujocoReference` (MuJoCo's C engine in
    float64, the bookkeeping rewritten in NumPy). The engines differ slightly in the
    connect constraint (MuJoCo 4's C engine adds the anchors' velocity-product
    acceleration to its reference acceleration, MJX does not), so the slip agrees to a few
    per cent, and every discrete event (opening action, registrations, rewards) exactly."""
    rng = np.random.default_rng(7)
    mus = rng.uniform(0.56, 0.66, B).astype(np.float32)
    lengths = rng.uniform(4.0, 9.0, B).astype(np.float32)
    thresholds = np.sort(rng.exponential(size=(B, N_OBJ)), axis=1).astype(np.float32)
    p = batch_params()
    _, state = _reset(EpisodeNoise(jnp.asarray(mus), jnp.asarray(lengths), jnp.asarray(thresholds)))
    p_host = {k: float(v) for k, v in DEFAULTS.items()}
    refs = [BagShakeMujocoReference(p_host, mus[i], lengths[i], thresholds[i]) for i in range(B)]
    axes = [1] * 10 + [0] * 3 + [2] * 3
    seqs = shake(axes, 3, 6) + [[grid.CENTRE] * B] + shake([1] * B, 2, 5)
    for actions in seqs:
        state, reward, _ = act(state, actions, p)
        ref_reward = np.array([r.step(a) for r, a in zip(refs, actions)])
        np.testing.assert_allclose(np.asarray(state.time_s), [r.time for r in refs], rtol=1e-5)
        np.testing.assert_allclose(np.asarray(state.slip_mm), [r.slip for r in refs], rtol=0.05, atol=0.05)
        np.testing.assert_array_equal(np.asarray(state.opened), [r.opened for r in refs])
        np.testing.assert_array_equal(np.asarray(state.reg_s), np.array([r.reg for r in refs], np.float32))
        np.testing.assert_allclose(reward, ref_reward, rtol=1e-5)
    assert np.asarray(state.opened).sum() >= 6 and np.isfinite(np.asarray(state.reg_s)).sum() >= 10
