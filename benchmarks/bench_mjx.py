"""Throughput of the MJX bag-shaking backend at N parallel bags, against CPU MuJoCo.

For each N in ``--runs`` the MJX environment (``bag_shake`` with ``backend = "mjx"``, all
defaults) runs ``--actions`` random legal actions on N bags at once: one
``jit(vmap(...))`` program, its compile time measured apart from its run time (the run is
repeated ``--repeats`` times and the best is kept). Reported: physics steps per second
(N x actions x mjx_substeps / run time) and agent steps per second (N x actions / run
time); the env step includes the knot, the hazard and the scale, not only the physics.

The baseline is MuJoCo's C engine on the same machine in the same run:
``mujoco.rollout`` over all CPU cores (one ``MjData`` per thread) stepping the same
model with the same servo reference (open loop, Y3/Y-3 shaking, the physics step of a
48-substep 0.33 s move), physics only, so the comparison flatters the CPU. Its rate does
not depend on N once N exceeds the cores, so it is measured on ``min(N, --cpu-max-bags)``
bags and reported as steps per second and as the projected time for all N.

Prints a table and writes ``--out`` (JSON) with the device, the CPU, and the versions.
On a machine without ``mujoco``/``mujoco-mjx``, install them from wheels first.

    python benchmarks/bench_mjx.py --runs 1,1000,10000,32000 --out bench_mjx_h100.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from hrljax.core.errors import SpecError
from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import KinematicBagShake
from hrljax.experiment.results import installed_version
from hrljax.experiment.spec import parse_value

LONG_MOVE_S = 0.33  # a 180 mm move at the defaults: the physics step of both baselines


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _jaxlib_version():
    try:
        import jaxlib

        return jaxlib.__version__
    except Exception:  # very old or unusual installs
        return None


def mjx_program(env, n, actions):
    """``run(keys) -> total reward``: n bags, ``actions`` random legal actions each."""
    p = env.schema.leaves()
    legal = jnp.asarray(grid.LEGAL)

    def episode(key):
        _, st = env.reset(jax.random.fold_in(key, 0), p)

        def body(carry, t):
            st, ret = carry
            a = jax.random.categorical(jax.random.fold_in(key, t + 1), jnp.where(legal[st.pos], 0.0, -jnp.inf))
            _, st, r, _, _ = env.step(None, st, a.astype(jnp.int32), p)
            return (st, ret + r), None

        (st, ret), _ = jax.lax.scan(body, (st, jnp.float32(0.0)), jnp.arange(actions))
        return ret + st.slip_mm + st.time_s  # something of every bag's physics, so nothing is pruned

    return jax.jit(lambda keys: jnp.sum(jax.vmap(episode)(keys)))


def physics_program(env, n, actions):
    """``run(keys) -> sum of qpos``: ``mjx.step`` alone, ``actions * mjx_substeps`` times on n
    bags (the env's model at the defaults, a 180 mm move's step), without the knot, the
    scale or the servo reference: the share of the env step that is MuJoCo's."""
    from mujoco import mjx

    p = env.schema.leaves()
    mx = env.physics_model(p, LONG_MOVE_S / env.n_sub)
    nstep = actions * env.n_sub

    def rollout_one(key):
        d = env.data0.replace(ctrl=jax.random.uniform(key, (env.mj_model.nu,), minval=-0.01, maxval=0.01))

        def body(d, _):
            return mjx.step(mx, d), None

        with jax.default_matmul_precision("highest"):
            d, _ = jax.lax.scan(body, d, None, length=nstep, unroll=env.unroll)
        return jnp.sum(d.qpos)

    return jax.jit(lambda keys: jnp.sum(jax.vmap(rollout_one)(keys)))


def bench_mjx(env, n, actions, repeats, physics_only=False):
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(jnp.arange(n))
    fn = (physics_program if physics_only else mjx_program)(env, n, actions)
    t0 = time.perf_counter()
    compiled = fn.lower(keys).compile()
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        total = jax.block_until_ready(compiled(keys))
        times.append(time.perf_counter() - t0)
    run_s = min(times)
    substeps = int(env.static["mjx_substeps"])
    return {
        "compile_s": compile_s, "run_s": run_s, "run_s_all": times, "finite": bool(np.isfinite(total)),
        "physics_steps_per_s": n * actions * substeps / run_s, "agent_steps_per_s": n * actions / run_s,
    }


def bench_cpu(env, n, actions, threads, max_bags):
    import copy

    m = copy.deepcopy(env.mj_model)
    fields = {k: np.asarray(v) for k, v in env.model_fields(env.schema.leaves()).items()}
    for k, v in fields.items():
        getattr(m, k)[...] = v
    substeps = int(env.static["mjx_substeps"])
    h = LONG_MOVE_S / substeps
    m.opt.timestep = h
    nb = min(n, max_bags)
    nstep = actions * substeps
    # the servo's open-loop reference: Y3 <-> Y-3, trapezoid at 10 m/s^2 up to 1 m/s, dwell
    t = np.arange(nstep) * h
    tau = np.mod(t, LONG_MOVE_S)
    sign = np.where(np.mod(t // LONG_MOVE_S, 2) == 0, 1.0, -1.0)
    s = np.where(tau < 0.1, 5 * tau**2, np.where(tau < 0.18, 0.05 + (tau - 0.1), np.where(tau < 0.28, 0.18 - 5 * (0.28 - tau) ** 2, 0.18)))
    y = sign * (0.09 - s)
    kp = m.actuator_gainprm[0, 0]
    ctrl = np.zeros((1, nstep, m.nu))
    ctrl[0, :, 1] = y
    ctrl[0, :, 2] = 1.055 * 9.81 / kp
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros((1, mujoco.mj_stateSize(m, spec)))
    mujoco.mj_getState(m, d, state0[0], spec)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    state_out = np.empty((nb, nstep, state0.shape[1]))
    rollout.rollout(m, datas, state0, ctrl[:, :10], nstep=10)  # warm the pool
    t0 = time.perf_counter()
    rollout.rollout(m, datas, np.repeat(state0, nb, 0), ctrl, nstep=nstep, state=state_out)
    run_s = time.perf_counter() - t0
    rate = nb * nstep / run_s
    return {
        "bags_measured": nb, "threads": threads, "run_s": run_s, "physics_steps_per_s": rate,
        "projected_s_for_all": n * actions * substeps / rate,
        "finite": bool(np.isfinite(state_out[:, -1]).all()),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default="1,1000,10000,32000", help="comma-separated numbers of parallel bags")
    ap.add_argument("--actions", type=int, default=20, help="agent steps per bag in each measurement")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpu-threads", type=int, default=os.cpu_count())
    ap.add_argument("--cpu-max-bags", type=int, default=2000)
    ap.add_argument("--set", action="append", default=[], metavar="SETTING=VALUE",
                    help="a static env setting of the MJX backend, e.g. mjx_unroll=4 (repeatable)")
    ap.add_argument("--physics-only", action="store_true", help="time mjx.step alone (no knot, scale, servo reference)")
    ap.add_argument("--no-cpu", action="store_true", help="MJX only (a variant measured against a baseline run beside it)")
    ap.add_argument("--out", default="bench_mjx.json")
    args = ap.parse_args()
    runs = [int(x) for x in args.runs.split(",")]
    env_settings = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--set {item!r}: expected SETTING=VALUE, e.g. mjx_unroll=4")
        name, value = name.strip(), value.strip()
        if name not in KinematicBagShake.schema or not KinematicBagShake.schema[name].static:
            static = [s.name for s in KinematicBagShake.schema if s.static]
            ap.error(f"--set {item!r}: {name!r} is not a static setting of bag_shake; those are {static}")
        try:
            env_settings[name] = KinematicBagShake.schema[name].check(parse_value(value), f"env.{name}")
        except SpecError as err:
            ap.error(f"--set {item!r}: {err}")
    env = KinematicBagShake.build({"backend": "mjx", **env_settings})
    dev = jax.devices()[0]
    meta = {
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "jax_devices": len(jax.devices()),
        "jax": jax.__version__, "jaxlib": _jaxlib_version(),
        "mujoco": mujoco.__version__, "cpu": cpu_name(), "cpu_cores": os.cpu_count(),
        "python": platform.python_version(), "env_settings": env_settings, "physics_only": args.physics_only,
        "numerics": {k: v for k, v in env.static.items() if k.startswith("mjx_")},  # mjx_substeps among them
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "actions": args.actions, "platform": platform.platform(),
    }
    meta["mujoco_mjx"] = installed_version("mujoco-mjx")  # None where it ships inside mujoco
    meta["warp"] = installed_version("warp-lang") if env.impl == "warp" else None
    rows = []
    for n in runs:
        if env.impl == "warp" and "mjx_warp_bags" not in env_settings:  # Warp's contact pool, sized to the batch
            env = KinematicBagShake.build({"backend": "mjx", **env_settings, "mjx_warp_bags": n})
        mj = bench_mjx(env, n, args.actions, args.repeats, args.physics_only)
        if args.no_cpu:
            cpu = {"threads": 0, "bags_measured": 0, "physics_steps_per_s": float("nan")}
        else:
            cpu = bench_cpu(env, n, args.actions, args.cpu_threads, args.cpu_max_bags)
        row = {"bags": n, "mjx": mj, "cpu_mujoco": cpu, "speedup_physics": mj["physics_steps_per_s"] / cpu["physics_steps_per_s"]}
        rows.append(row)
        baseline = ("CPU MuJoCo not run (--no-cpu)" if args.no_cpu else
                    f"CPU MuJoCo ({cpu['threads']} threads, {cpu['bags_measured']} bags) "
                    f"{cpu['physics_steps_per_s']:12.0f}/s  x{row['speedup_physics']:.2f}")
        print(f"N={n:>6}  MJX compile {mj['compile_s']:6.1f} s  run {mj['run_s']:8.3f} s  "
              f"physics {mj['physics_steps_per_s']:12.0f}/s  agent {mj['agent_steps_per_s']:10.0f}/s  |  {baseline}",
              flush=True)
        with open(args.out, "w") as f:  # after every size: a run cut short keeps what it measured
            json.dump({"meta": meta, "rows": rows}, f, indent=2)
    print("\n{:>7} {:>10} {:>10} {:>14} {:>12} {:>14} {:>8}".format(
        "bags", "compile_s", "run_s", "mjx_phys/s", "mjx_agent/s", "cpu_phys/s", "speedup"))
    for r in rows:
        print("{:>7} {:>10.1f} {:>10.3f} {:>14.0f} {:>12.0f} {:>14.0f} {:>8.2f}".format(
            r["bags"], r["mjx"]["compile_s"], r["mjx"]["run_s"], r["mjx"]["physics_steps_per_s"],
            r["mjx"]["agent_steps_per_s"], r["cpu_mujoco"]["physics_steps_per_s"], r["speedup_physics"]))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
