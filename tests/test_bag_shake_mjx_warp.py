"""The MJX bag-shaking backend on MuJoCo Warp (``env.mjx_impl = "warp"``), on the CPU.

Warp is the implementation of MJX built for GPUs (issue 4's latency target); its kernels
also run on the CPU, slowly, which is what lets these tests check it here: against
MuJoCo's C engine, for batch invariance, for its shared contact pool and for the engine's
chunks. Skipped only where the ``warp-lang`` package is missing (``pip install -e
".[dev]"`` installs it).
"""

from __future__ import annotations

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("warp", reason="MuJoCo Warp needs warp-lang: pip install -e '.[dev]'")

from hrljax.core import keys  # noqa: E402
from hrljax.core.errors import SpecError  # noqa: E402
from hrljax.envs.bag_shake import grid  # noqa: E402
from hrljax.envs.bag_shake import mjx as mjx_env  # noqa: E402
from hrljax.envs.bag_shake.kinematic import EpisodeNoise, KinematicBagShake  # noqa: E402
from hrljax.learners.q_lambda import QLambda  # noqa: E402
from hrljax.reference.bag_shake_mujoco import BagShakeMujocoReference  # noqa: E402
from hrljax.trials.episodic import EpisodicTrial  # noqa: E402

B = 8
WARP = KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp", "mjx_warp_bags": B})
N_OBJ = int(WARP.static["n_objects"])
PARAMS = {k: jnp.asarray(v) for k, v in WARP.schema.leaves().items()}


def act_fn(env):
    """``jit(vmap(...))`` of one action per bag: ``(state, actions) -> (state, reward)``."""

    def act(state, action, p):
        pos, vel, acc, h = env.move_reference(state, action, p)
        new, reward = env.simulate(state, pos, vel, acc, h, p)
        return new.replace(pos=action, step=state.step + 1), reward

    return jax.jit(jax.vmap(act, in_axes=(0, 0, None)))


def test_warp_matches_the_c_engine_to_float32_rounding():
    """Eight episodes against :class:`BagShakeMujocoReference` (MuJoCo's C engine in float64).
    MJX's JAX implementation agrees with it to a few per cent in slip (it leaves out the
    ``connect`` anchors' centripetal acceleration; ``test_bag_shake_mjx.py``); Warp, a port
    of the C engine, to float32 rounding, and on every discrete event."""
    rng = np.random.default_rng(7)
    mus = rng.uniform(0.56, 0.66, B).astype(np.float32)
    lengths = rng.uniform(4.0, 9.0, B).astype(np.float32)
    thresholds = np.sort(rng.exponential(size=(B, N_OBJ)), axis=1).astype(np.float32)
    _, state = jax.vmap(WARP.reset_with)(EpisodeNoise(jnp.asarray(mus), jnp.asarray(lengths), jnp.asarray(thresholds)))
    host = {k: float(v) for k, v in PARAMS.items()}
    refs = [BagShakeMujocoReference(host, mus[i], lengths[i], thresholds[i]) for i in range(B)]
    act = act_fn(WARP)
    axes = [1] * 5 + [0] * 2 + [2]
    seqs = [[grid.state_index(a, 3 * (-1) ** k) for a in axes] for k in range(6)] + [[grid.CENTRE] * B] * 3
    slips = []
    for actions in seqs:
        state, reward = act(state, jnp.asarray(actions, jnp.int32), PARAMS)
        ref_reward = np.array([r.step(a) for r, a in zip(refs, actions)])
        ref_slip = np.array([r.slip for r in refs])
        np.testing.assert_allclose(np.asarray(state.time_s), [r.time for r in refs], rtol=1e-5)
        np.testing.assert_allclose(np.asarray(state.slip_mm), ref_slip, rtol=1e-4, atol=1e-4)  # JAX: 2e-2
        np.testing.assert_array_equal(np.asarray(state.opened), [r.opened for r in refs])
        np.testing.assert_array_equal(np.asarray(state.reg_s), np.array([r.reg for r in refs], np.float32))
        np.testing.assert_allclose(np.asarray(reward), ref_reward, rtol=1e-5)
        slips.append(ref_slip)
    assert np.asarray(state.opened).sum() >= 3 and np.isfinite(np.asarray(state.reg_s)).sum() >= 5
    assert np.max(slips) > 2.0  # the slip compared is large enough for rtol to mean something


def test_a_contact_pool_too_small_gives_no_result_not_wrong_physics():
    """Warp keeps one contact pool for the whole batch. With room for two bags, a third
    bag's landed objects would fall through the table (their contacts are dropped), so
    every bag of that program reads NaN (the engine flags such runs); the same three bags
    with room for three land and are all registered."""
    p = dict(PARAMS, knot_preload_n=0.0, relax_time_s=1e4, slip_mobility=1e4, dwell_s=0.25)
    thresholds = jnp.asarray([0.05, 0.1, 0.15, 0.2, 0.25], jnp.float32)  # all five leave at once
    mus = jnp.asarray([0.30, 0.31, 0.32], jnp.float32)  # below Eq. 6's 0.53: the hanging bags open
    out = {}
    for bags in (2, 3):
        env = KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp", "mjx_warp_bags": bags})
        assert env.max_runs_per_program == bags
        _, state = jax.vmap(env.reset_with)(EpisodeNoise(mus, jnp.full(3, 5.0), jnp.tile(thresholds, (3, 1))))
        act = act_fn(env)
        for _ in range(4):  # 1 s at the centre: open, leave, land (0.5 s), registered
            state, _ = act(state, jnp.full(3, grid.CENTRE, jnp.int32), p)
        out[bags] = np.asarray(state.time_s), np.asarray(state.reg_s)
    assert np.all(np.isnan(out[2][0]))
    assert np.all(np.isfinite(out[3][0])) and np.all(np.isfinite(out[3][1]))


def _trial(env):
    learner = QLambda(QLambda.resolve_static({}, {"gamma": [0.9], "lambda": [0.5]}))
    trial = EpisodicTrial({"episodes": 1}).make(env, learner)
    params = {"env": env.schema.leaves(knot_length_mm=4.0), "learner": learner.schema.leaves(),
              "advisor": {}, "trial": {}}
    return trial, params


def test_a_run_is_the_same_in_another_batch_on_warp():
    """Bit for bit, Q(lambda) in the episodic trial: runs in other places of a batch of the
    same size (Warp's contacts, constraint rows and reductions are in its deterministic
    mode); alone, every count equal and the rest to float rounding."""
    env = KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp", "mjx_warp_bags": 4, "max_actions": 8})
    trial, params = _trial(env)
    run_keys = keys.run_keys(11, np.zeros(6, np.uint32), np.arange(6, dtype=np.uint32))
    batched = jax.jit(jax.vmap(trial, in_axes=(0, None)))
    m = jax.tree.map(np.asarray, batched(run_keys[np.array([0, 1, 2, 3])], params))
    m2 = jax.tree.map(np.asarray, batched(run_keys[np.array([2, 5, 0, 4])], params))
    alone = jax.tree.map(np.asarray, jax.jit(trial)(run_keys[1], params))
    assert m["objects_out"].sum() > 0  # objects landed: the contacts are part of what is compared
    for name in m:
        np.testing.assert_array_equal(m2[name][2], m[name][0], err_msg=name)
        np.testing.assert_array_equal(m2[name][0], m[name][2], err_msg=name)
    for name in ("steps", "moves_x", "moves_y", "moves_z", "objects_out", "success", "knot_opened"):
        np.testing.assert_array_equal(alone[name], m[name][1], err_msg=name)
    for name in ("reward", "duration_s"):
        np.testing.assert_allclose(alone[name], m[name][1], rtol=1e-5, err_msg=name)


def test_warp_is_refused_without_the_package_or_with_several_devices_or_mixed_releases(monkeypatch):
    real_find_spec = mjx_env.importlib.util.find_spec
    monkeypatch.setattr(mjx_env.importlib.util, "find_spec",
                        lambda name, *a: None if name == "warp" else real_find_spec(name, *a))
    with pytest.raises(SpecError, match=r"env.mjx_impl = 'warp' needs NVIDIA Warp.*pip install"):
        KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp"})
    monkeypatch.undo()
    monkeypatch.setattr(mjx_env.jax, "device_count", lambda: 4)
    with pytest.raises(SpecError, match=r"runs on one device, and this process has 4"):
        KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp"})
    monkeypatch.undo()
    from hrljax.experiment import results

    monkeypatch.setattr(results, "installed_version", {"mujoco": "4.2.0", "mujoco-mjx": "4.1.0"}.get)
    with pytest.raises(SpecError, match=r"mujoco and mujoco-mjx of one release.*mujoco 4.2.0 with mujoco-mjx 4.1.0"):
        KinematicBagShake.build({"backend": "mjx", "mjx_impl": "warp"})


def test_the_engine_cuts_its_chunks_to_the_contact_pool():
    from hrljax.experiment.runner import wanted_chunk

    assert wanted_chunk(10_000, 1, None, "gpu", max_chunk=3000) == 3000
    assert wanted_chunk(100, 1, None, "cpu", max_chunk=8) == 8
    assert wanted_chunk(100, 1, 8, "cpu", max_chunk=8) == 8
    with pytest.raises(SpecError, match=r"--chunk-size 9: .* at most 8 runs in one program.*allowed: 1 to 8"):
        wanted_chunk(100, 1, 9, "cpu", max_chunk=8)
    assert KinematicBagShake.build({"backend": "mjx"}).max_runs_per_program is None  # the JAX implementation: any


def test_a_chunk_in_progress_larger_than_the_pool_is_not_continued(tmp_path):
    """``env.mjx_warp_bags`` changes no result (not in the run keys), so a rerun with a
    smaller pool finds the runs of a larger chunk in progress; continuing that chunk would
    overflow the pool, so it is started again in chunks that fit."""
    from types import SimpleNamespace

    from hrljax.experiment.runner import resumable_partial

    path = tmp_path / "partial.npz"
    path.write_bytes(b"")
    group = SimpleNamespace(index=0, cells=[SimpleNamespace(cell_id=7)])
    chunk = SimpleNamespace(cell_ids=[7] * 8, replicates=list(range(8)), size=8, path=path)
    store = SimpleNamespace(partials=lambda index: [chunk])
    todo, logged = [(0, r) for r in range(16)], []
    assert resumable_partial(store, group, todo, 1, logged.append, max_chunk=8)[0] is chunk
    assert path.exists() and not logged
    assert resumable_partial(store, group, todo, 1, logged.append, max_chunk=4) is None
    assert not path.exists() and "does not continue" in logged[0]


def test_reset_and_step_have_the_jax_implementations_shapes():
    """Same contract: the state pytree and the step outputs of the two implementations
    have the same structure, shapes and dtypes (a learner cannot tell them apart)."""
    jax_env = KinematicBagShake.build({"backend": "mjx"})
    key = jax.random.key(3)
    shapes = {}
    for name, env in (("jax", jax_env), ("warp", WARP)):
        def one(k, env=env):
            obs, st = env.reset(k, env.schema.leaves())
            return env.step(None, st, jnp.int32(grid.state_index(1, 2)), env.schema.leaves())
        shapes[name] = jax.eval_shape(one, key)
    assert jax.tree.structure(shapes["jax"]) == jax.tree.structure(shapes["warp"])
    assert jax.tree.leaves(shapes["jax"]) == jax.tree.leaves(shapes["warp"])


KERNEL = """
import warp as wp
from hrljax.experiment.cache import configure_warp

configure_warp()
wp.init()
configure_warp()  # a second env built in the same process


@wp.kernel
def twice(a: wp.array(dtype=float)):
    i = wp.tid()
    a[i] = 2.0 * a[i]


a = wp.ones(3, dtype=float)
wp.launch(twice, dim=3, inputs=[a])
print(a.numpy().tolist())
print(wp.config.version)
"""


def test_warp_keeps_its_kernels_in_its_versioned_cache_folder(tmp_path):
    """Every kernel of a process lands in ``$HRLJAX_CACHE_DIR/warp/<warp version>``, also
    those built after a second env is configured (``cache.configure_warp``), so that the
    next process finds them whatever order it builds them in."""
    script = tmp_path / "kernel.py"
    script.write_text(KERNEL)
    env = {k: v for k, v in os.environ.items() if k != "HRLJAX_NO_CACHE"}
    env["HRLJAX_CACHE_DIR"] = str(tmp_path / "cache")
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    values, version = out.stdout.split()[-4:-1], out.stdout.split()[-1]
    assert " ".join(values) == "[2.0, 2.0, 2.0]"
    base = tmp_path / "cache" / "warp"
    assert sorted(p.name for p in base.iterdir()) == [version]
    assert any(p.name.startswith("wp_") for p in (base / version).iterdir())
    assert "previous Warp version" not in out.stderr
