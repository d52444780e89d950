"""The bag-shaking environment: geometry, knot physics (Eqs. 3-17), reward (Eq. 7)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.envs.bag_shake import grid, knot
from hrljax.envs.bag_shake.kinematic import EpisodeNoise, KinematicBagShake, move_phases, swing_propagator
from hrljax.reference.bag_shake_numpy import BagShakeNumpy, legal

ENV = KinematicBagShake({})


def test_nineteen_states_and_legal_moves():
    assert grid.NUM_STATES == 19 and grid.NUM_ACTIONS == 19
    assert grid.LEGAL[0].sum() == 18 and not grid.LEGAL[0, 0]
    for s in range(1, 19):
        assert set(np.flatnonzero(grid.LEGAL[s])) == {0, int(grid.MIRROR[s])}
        assert grid.AXIS[grid.MIRROR[s]] == grid.AXIS[s] and grid.LEVEL[grid.MIRROR[s]] == -grid.LEVEL[s]
        for a in range(19):
            assert grid.LEGAL[s, a] == legal(s, a)
    assert grid.NUM_LEGAL_PAIRS == 54
    # spacing: adjacent states 30 mm apart, Y+3 is 90 mm from the centre
    assert np.abs(grid.UNIT_POS[grid.state_index(1, 3)]).sum() * 30 == 90


def test_trapezoid_and_triangle_profiles():
    for d in (0.03, 0.06, 0.18):
        durations, accels = move_phases(jnp.array([0.0, d, 0.0]), 1.0, 10.0, 0.05)
        durations = np.asarray(durations)
        # distance covered by the profile equals the move
        t_a, t_c = durations[0], durations[1]
        v_peak = 10.0 * t_a
        covered = 10.0 * t_a**2 + v_peak * t_c
        assert covered == pytest.approx(d, rel=1e-5)
        assert v_peak <= 1.0 + 1e-6
        assert durations[3] == pytest.approx(0.05)


def test_swing_propagator_matches_matrix_exponential():
    from scipy.linalg import expm

    omega, zeta, h = 6.3, 0.3, 0.037
    c, s = swing_propagator(jnp.float32(omega), jnp.float32(zeta), jnp.float32(h))
    m = expm(np.array([[0, 1], [-omega**2, -2 * zeta * omega]]) * h)
    y0, v0 = 0.02, -0.1
    y1 = float(c) * y0 + float(s) * (v0 + zeta * omega * y0)
    v1 = float(c) * v0 - float(s) * (omega**2 * y0 + zeta * omega * v0)
    np.testing.assert_allclose([y1, v1], m @ [y0, v0], rtol=1e-5)


@pytest.mark.parametrize("alpha_deg", [5.0, 20.0, 40.0, 60.0])
def test_static_knot_closed_iff_eq6(alpha_deg):
    """Eq. 6: hanging still, the knot holds iff mu >= 1 / (2 cos alpha) (no preload)."""
    alpha = np.deg2rad(alpha_deg)
    mu_star = 1 / (2 * np.cos(alpha))
    u, v = knot.knot_frame(0.0)
    force = knot.load_force(0.05, jnp.zeros(3))
    for mu in (mu_star * 0.9, mu_star * 0.99, mu_star * 1.01, mu_star * 1.2):
        e = float(knot.excess_force(force, mu, alpha, np.deg2rad(15), 0.0, u, v))
        assert (e <= 0) == bool(knot.static_closed(mu, alpha)) == (mu >= mu_star)


def test_vertical_shaking_alone_never_opens_a_closed_knot():
    u, v = knot.knot_frame(0.0)
    for a_z in np.linspace(-9.0, 20.0, 30):
        force = knot.load_force(0.05, jnp.array([0.0, 0.0, a_z]))
        assert float(knot.excess_force(force, 0.6, np.deg2rad(20), np.deg2rad(15), 0.1, u, v)) <= 0


def test_along_the_knot_beats_across_and_downward_acceleration_helps():
    alpha, theta = np.deg2rad(20), np.deg2rad(15)
    u, v = knot.knot_frame(0.0)

    def excess(acc):
        return float(knot.excess_force(knot.load_force(0.05, jnp.array(acc)), 0.6, alpha, theta, 0.05, u, v))

    assert excess([0.0, 3.0, 0.0]) > excess([3.0, 0.0, 0.0])  # Y (knot axis) vs X
    # Section V: for the same sideways pull, a downward acceleration raises the excess
    values = [excess([0.0, 3.0, a_z]) for a_z in (0.0, -3.0, -6.0)]
    assert values[0] < values[1] < values[2]
    # a knot tied along X prefers X
    u90, v90 = knot.knot_frame(90.0)
    along_x = float(knot.excess_force(knot.load_force(0.05, jnp.array([3.0, 0, 0])), 0.6, alpha, theta, 0.05, u90, v90))
    assert along_x == pytest.approx(excess([0.0, 3.0, 0.0]), rel=1e-5)


def params():
    return ENV.schema.leaves()


def test_step_matches_numpy_reference():
    """The JAX env and the independent float64 NumPy model agree step by step."""
    p = params()
    p["slip_mobility"] = jnp.float32(160.0)  # open more often so ejection and the scale are exercised
    p["reward_timing"] = jnp.int32(1)  # per_reading: compare the scale step by step
    ref = BagShakeNumpy({k: float(v) for k, v in p.items() if k != "reward_timing"})
    step = jax.jit(ENV.step)
    rng = np.random.default_rng(1)
    opened_episodes = 0
    for ep in range(8):
        noise = EpisodeNoise(jnp.float32(0.6 * np.exp(0.05 * rng.normal())), jnp.float32(20.0),
                             jnp.asarray(np.sort(rng.exponential(size=5)), jnp.float32))
        _, state = ENV.reset_with(noise)
        ref.reset(float(noise.friction), float(noise.knot_length_mm), np.asarray(noise.thresholds))
        y3, ym3 = grid.state_index(1, 3), grid.state_index(1, -3)
        for t in range(60):
            mask = grid.LEGAL[int(state.pos)]
            if ep % 2 == 0:  # sustained Y shaking with random detours
                a = ym3 if int(state.pos) == y3 else y3
                if rng.random() < 0.2:
                    a = int(rng.choice(np.flatnonzero(mask)))
            else:
                a = int(rng.choice(np.flatnonzero(mask)))
            obs, state, r, done, info = step(None, state, jnp.int32(a), p)
            _, r_ref, done_ref, trunc_ref, info_ref = ref.step(a)
            assert int(obs) == a
            assert bool(state.opened) == info_ref["knot_opened"], (ep, t)
            assert float(r) == pytest.approx(r_ref, rel=1e-4, abs=1e-4), (ep, t)
            assert float(state.time_s) == pytest.approx(ref.t, rel=1e-5)
            assert float(state.slip_mm) == pytest.approx(ref.slip, rel=1e-3, abs=1e-3)
            assert int(info["objects_out"]) == info_ref["objects_out"]
            assert bool(done) == done_ref and bool(info["truncated"]) == trunc_ref
            if done_ref:
                assert float(info["duration_s"]) == pytest.approx(info_ref["duration_s"], rel=1e-5)
                break
        opened_episodes += bool(state.opened)
    assert opened_episodes >= 2


def test_episode_rewards_sum_to_eq7():
    """Per-step rewards add up to R_n = sum_j (W_j - W_j-1) / w / t_j with t_j in minutes."""
    p = params()
    p["slip_mobility"] = jnp.float32(160.0)
    noise = EpisodeNoise(jnp.float32(0.6), jnp.float32(20.0), jnp.asarray([0.1, 0.4, 0.8, 1.5, 2.5], jnp.float32))
    _, state = ENV.reset_with(noise)
    y3, ym3 = grid.state_index(1, 3), grid.state_index(1, -3)
    total, a, rewards = 0.0, y3, []
    for _ in range(100):
        _, state, r, done, info = ENV.step(None, state, jnp.int32(a), p)
        total += float(r)
        rewards.append(float(r))
        a = ym3 if a == y3 else y3
        if bool(done):
            break
    assert bool(done)
    # reward_timing = "episode_end" (the default): R_n arrives with the last step only
    assert all(r == 0.0 for r in rewards[:-1]) and rewards[-1] > 0
    land = np.asarray(state.leave_s) + np.sqrt(2 * 0.5 / 9.81)
    t_j = np.ceil(land / 0.25 - 1e-6) * 0.25
    assert total == pytest.approx(np.sum(60.0 / t_j), rel=1e-5)
    assert float(info["duration_s"]) == pytest.approx(t_j.max())


def test_random_policy_rarely_opens_but_y_shaking_does():
    """The two statements the time-scale constants were chosen from (docs/modelling.md)."""
    p = params()
    legal_j = jnp.asarray(grid.LEGAL)
    y3, ym3 = grid.state_index(1, 3), grid.state_index(1, -3)

    def episode(key, policy):
        _, st = ENV.reset(jax.random.fold_in(key, 0), p)

        def body(st, t):
            rand = jax.random.categorical(jax.random.fold_in(key, t + 1), jnp.where(legal_j[st.pos], 0.0, -jnp.inf))
            a = jnp.where(policy == 0, rand, jnp.where(st.pos == y3, ym3, y3))
            _, st, _, _, _ = ENV.step(None, st, a, p)
            return st, None

        st, _ = jax.lax.scan(body, st, jnp.arange(100))
        return st.opened, st.open_s

    keys = jax.random.split(jax.random.key(5), 300)
    run = jax.jit(jax.vmap(episode, in_axes=(0, None)))
    opened_random, _ = run(keys, 0)
    opened_y, t_open = run(keys, 1)
    assert float(opened_random.mean()) <= 0.2
    assert float(opened_y.mean()) >= 0.9
    assert float(jnp.median(jnp.where(opened_y, t_open, 1e9))) < 5.0
