"""The MJX backend's fast numerics against the slower ones they replaced (2026-12-14, -16).

One Newton iteration with one line-search step and frictionless table contacts (the
defaults) against two iterations of four line-search steps with MuJoCo's default
friction: the same episodes (numerics settings do not choose run keys) must give the
same knot openings, registrations and times to empty, and nearly the same slip. The argument for why one iteration suffices is in the docstring of
``hrljax.envs.bag_shake.mjx``; this checks it on sustained Y shaking, where every knot is
loaded and most open and empty within the episode. Each speed setting alone (an unrolled
substep loop; four line-search steps; no warm start) must not change the physics either.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.core import keys
from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import KinematicBagShake
from hrljax.experiment.grid import resolve
from hrljax.experiment.spec import load_spec
from tests.helpers import tiny

RUNS, ACTIONS = 8, 60
Y3, YM3 = grid.state_index(1, 3), grid.state_index(1, -3)


def y_shaking(static):
    env = KinematicBagShake.build({"backend": "mjx", **static})
    p = env.schema.leaves()

    def episode(key):
        _, st = env.reset(key, p)

        def body(st, t):
            a = jnp.where(t % 2 == 0, Y3, YM3).astype(jnp.int32)
            _, st, r, _, info = env.step(None, st, a, p)
            return st, (r, info["knot_opened"], info["objects_out"], st.slip_mm)

        return jax.lax.scan(body, st, jnp.arange(ACTIONS))

    run_keys = keys.run_keys(0, np.zeros(RUNS, np.uint32), np.arange(RUNS, dtype=np.uint32))
    st, (reward, opened, out, slip) = jax.jit(jax.vmap(episode))(run_keys)
    return jax.tree.map(np.asarray, (st.reg_s, reward, opened, out, slip))


@functools.lru_cache(maxsize=1)
def y_shaking_defaults():
    return y_shaking({})


def test_one_newton_iteration_frictionless_matches_two_with_friction():
    reg_fast, r_fast, open_fast, out_fast, slip_fast = y_shaking_defaults()
    reg_ref, r_ref, open_ref, out_ref, slip_ref = y_shaking(
        {"mjx_iterations": 2, "mjx_table_contact": "friction", "mjx_ls_iterations": 4})
    assert open_fast[:, -1].sum() >= RUNS // 2  # the check is about knots that open
    np.testing.assert_array_equal(open_fast, open_ref)  # the knot opens at the same action
    np.testing.assert_array_equal(out_fast, out_ref)  # the scale registers at the same readings
    np.testing.assert_array_equal(reg_fast, reg_ref)
    np.testing.assert_allclose(r_fast, r_ref, rtol=1e-5)
    closed = open_fast == 0
    np.testing.assert_allclose(slip_fast[closed], slip_ref[closed], rtol=2e-3, atol=1e-3)


@pytest.mark.parametrize("static", [
    {"mjx_unroll": 3},  # regroups the substep loop; 3 does not divide 48, so the remainder path runs too
    {"mjx_ls_iterations": 4},  # MuJoCo's default, ours before 2026-12-16
    {"mjx_warmstart": False},  # Newton from the unconstrained acceleration
], ids=["unroll3", "4_line_search_steps", "no_warm_start"])
def test_speed_settings_are_the_same_physics(static):
    """GPU speed settings must not change the physics: same events, the same slip and
    reward to rounding. For the solver the argument is the module docstring's: while the
    objects are held its cost is quadratic, and one Newton step with one line-search
    step is its minimum from any start."""
    reg_1, r_1, open_1, out_1, slip_1 = y_shaking_defaults()
    reg_v, r_v, open_v, out_v, slip_v = y_shaking(static)
    np.testing.assert_array_equal(open_v, open_1)
    np.testing.assert_array_equal(out_v, out_1)
    np.testing.assert_array_equal(reg_v, reg_1)
    np.testing.assert_allclose(r_v, r_1, rtol=1e-6)
    np.testing.assert_allclose(slip_v, slip_1, rtol=1e-5, atol=1e-5)


def test_numerics_settings_do_not_change_run_keys():
    base = resolve(load_spec(tiny())).cells[0]
    for over in ({"env__substeps": 8}, {"env__mjx_iterations": 3}, {"env__mjx_table_contact": "friction"},
                 {"env__mjx_unroll": 4}, {"env__mjx_ls_iterations": 4}, {"env__mjx_warmstart": False}):
        cell = resolve(load_spec(tiny(**over))).cells[0]
        assert cell.key_id == base.key_id, over
        assert cell.settings != base.settings  # the setting did change the cell
