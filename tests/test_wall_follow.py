"""The wall-following world of IT_bf: sensors, kinematics, laps, the human's relocation."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.envs.wall_follow import MAPS, WallFollow, WallFollowState, ray_distances

ENV = WallFollow({"laser_beams": 9})
P = ENV.schema.leaves()


def state_at(x, y, theta, m=0):
    return WallFollowState(pos=jnp.array([x, y], jnp.float32), theta=jnp.float32(theta), map=jnp.int32(m),
                           arc=jnp.float32(0.0), progress=jnp.float32(0.0))


def test_rays_measure_the_distance_to_the_walls():
    """In the hall (7 x 5 m L-shape) from (2, 1): east 5 m, north 2 m (ceiling at y = 3),
    west 2 m, south 1 m; the 45 deg ray to the south-west corner sqrt(2) m."""
    walls = jnp.asarray(np.stack([np.asarray(MAPS["hall"]), np.roll(np.asarray(MAPS["hall"]), -1, 0)], 1),
                        jnp.float32)
    valid = jnp.ones(len(MAPS["hall"]), bool)
    angles = jnp.array([0.0, math.pi / 2, math.pi, -math.pi / 2, -3 * math.pi / 4])
    d = ray_distances(jnp.array([2.0, 1.0]), angles, walls, valid)
    np.testing.assert_allclose(np.asarray(d), [5.0, 2.0, 2.0, 1.0, math.sqrt(2.0)], rtol=1e-6)


def test_observation_is_laser_then_sonar_scaled_to_the_cap():
    obs = ENV.observe(state_at(2.0, 1.0, 0.0), P)
    assert obs.shape == (9 + 16,)
    # beam 4 of 9 looks straight ahead (0 deg): 5 m, capped at 4 m -> 1.0; the right
    # sonar (-90 deg) sees the wall 1 m away -> 0.25
    assert float(obs[4]) == pytest.approx(1.0)
    assert float(obs[9 + 7]) == pytest.approx(0.25)
    assert np.all((np.asarray(obs) >= 0) & (np.asarray(obs) <= 1))


def test_constant_command_drives_the_exact_arc():
    """Ten periods at omega = +0.8 rad/s from (2, 1) heading east: a circle of radius v/omega."""
    s = state_at(2.0, 1.0, 0.0)
    s = s.replace(arc=ENV.locate(0, s.pos, P)[1])
    for _ in range(10):
        _, s, _, _, info = ENV.step(None, s, ENV.spec.num_actions - 1, P)
    v, w, t = float(P["speed_m_s"]), 0.8, 10 * float(P["control_period_s"])
    r = v / w
    np.testing.assert_allclose(np.asarray(s.pos), [2.0 + r * math.sin(w * t), 1.0 + r * (1 - math.cos(w * t))],
                               atol=1e-5)
    assert float(s.theta) == pytest.approx(w * t, abs=1e-5)
    assert not bool(info["bump"])


def test_a_wall_stops_the_robot_and_counts_a_bump():
    s = state_at(6.74, 1.0, 0.0)  # 0.26 m from the east wall, heading into it
    s = s.replace(arc=ENV.locate(0, s.pos, P)[1])
    _, s2, _, _, info = ENV.step(None, s, ENV.spec.num_actions // 2, P)
    assert bool(info["bump"])
    np.testing.assert_array_equal(np.asarray(s2.pos), np.asarray(s.pos))


@pytest.mark.parametrize("m", [0, 1])
def test_driving_the_path_counts_one_lap_per_path_length(m):
    """Placing the robot along its path in steps of 5 cm accumulates exactly the path's
    length per lap, across corridors whose far lane is within reach (department)."""
    length = float(ENV.path_length(m, P))
    arcs = np.arange(0.0, 1.5 * length, 0.05)
    s = ENV.start(jax.random.key(0), m, P)[1]
    s = s.replace(arc=jnp.float32(0.0), progress=jnp.float32(0.0))
    step = jax.jit(lambda s, arc: _moved_to(s, arc))
    for arc in arcs[1:]:
        s = step(s, jnp.float32(arc))
    assert float(s.progress) == pytest.approx(arcs[-1], abs=1e-2)


def _moved_to(s, arc):
    pos, theta = ENV.place(s.map, arc, P)
    _, new_arc, dev, _ = ENV.locate(s.map, pos, P, s.arc)
    length = ENV.path_length(s.map, P)
    delta = jnp.mod(new_arc - s.arc + 0.5 * length, length) - 0.5 * length
    return s.replace(pos=pos, theta=theta, arc=new_arc, progress=s.progress + delta)


def test_relocation_puts_the_robot_on_the_path_heading_along_it():
    s = state_at(3.0, 1.0, 2.5)  # 0.4 m off the first lane (y = 0.6), facing backwards
    s = s.replace(arc=ENV.locate(0, s.pos, P)[1])
    exact = dict(P, place_noise_m=jnp.float32(0.0), place_noise_deg=jnp.float32(0.0))
    _, r = ENV.relocate(jax.random.key(0), s, exact)
    np.testing.assert_allclose(np.asarray(r.pos), [3.0, 0.6], atol=1e-6)
    assert float(r.theta) == pytest.approx(0.0, abs=1e-6)
    _, _, dev, tangent = ENV.locate(0, r.pos, P, r.arc)
    assert float(dev) == pytest.approx(0.0, abs=1e-6)
    # by hand: scattered about that pose with the placement noise
    poses = jax.vmap(lambda k: ENV.relocate(k, s, P)[1])(jax.random.split(jax.random.key(1), 2000))
    assert float(jnp.std(poses.pos[:, 1])) == pytest.approx(float(P["place_noise_m"]), rel=0.1)
    assert float(jnp.mean(poses.pos[:, 0])) == pytest.approx(3.0, abs=1e-6)
    assert float(jnp.std(poses.theta)) == pytest.approx(math.radians(float(P["place_noise_deg"])), rel=0.1)


def test_reference_paths_are_the_maps_inset_by_the_wall_distance():
    """hall: the lanes of an L-shape 0.6 m in; its length is computed from the polygon."""
    a, b, offsets, length = ENV.path(0, P)
    n = len(MAPS["hall"])
    np.testing.assert_allclose(np.asarray(a[:n]), [[0.6, 0.6], [6.4, 0.6], [6.4, 4.4], [4.6, 4.4], [4.6, 2.4],
                                                   [0.6, 2.4]], atol=1e-6)
    assert float(length) == pytest.approx(5.8 + 3.8 + 1.8 + 2.0 + 4.0 + 1.8, abs=1e-5)


def test_offset_and_drift_are_signed_from_the_path():
    """On the first lane (y = 0.6, heading +x), 0.2 m to the left of it and turned 30 deg
    to the left: offset +0.2 m, drift +v sin 30 deg."""
    s = state_at(3.0, 0.8, math.radians(30.0))
    s = s.replace(arc=ENV.locate(0, s.pos, P)[1])
    straight = ENV.spec.num_actions // 2
    _, s2, _, _, info = ENV.step(None, s, straight, P)
    v = float(P["speed_m_s"])
    assert float(info["offset"]) == pytest.approx(float(s2.pos[1]) - 0.6, abs=1e-6)
    assert float(info["drift"]) == pytest.approx(v * 0.5, rel=1e-5)
