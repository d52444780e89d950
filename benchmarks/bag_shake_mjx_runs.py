"""Runs behind the MJX bag-shaking report (not an experiment file: the engine's format is
not final). Standalone: ``python benchmarks/bag_shake_mjx_runs.py calibration|substeps|q_lambda``.

``calibration`` repeats, on both backends, the two statistics the kinematic backend's
time-scale constants were chosen by (kinematic module docstring): the share of random
shaking episodes whose knot opens within 100 actions (asked: at most 15 %) and the share
of sustained Y3/Y-3 shaking episodes that open (asked: at least 90 %).

``substeps`` is the convergence study of the MJX step length: the same episodes (same
keys, so the same random actions) at several ``mjx_substeps``, random and sustained Y
shaking, each compared with the finest: the share of knots opened and of bags emptied
(Wilson 95 % intervals), the mean time to empty with its 95 % interval, and, paired
episode by episode, how often the outcome (emptied or not) differs from the finest and
the mean difference in time to empty where both emptied.

``q_lambda`` runs Watkins' Q(lambda) with the paper's settings (50 episodes, epsilon 0.1
then 5 greedy) through the episodic trial, vmapped over seeds and knot axis angles, on
both backends, and writes per-episode metrics to an ``.npz`` and a summary JSON.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from hrljax.core import keys
from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import KinematicBagShake
from hrljax.learners.q_lambda import QLambda
from hrljax.learners.tabular import uniform_choice
from hrljax.trials.episodic import EpisodicTrial


def defaults(component, **over):
    out = component.schema.leaves()
    out.update({k: jnp.asarray(v, out[k].dtype) for k, v in over.items()})
    return out


def scripted(env, policy, n_runs, seed, overrides):
    """Episodes of ``env.max_steps`` actions under ``policy(key, state) -> action``."""
    p = defaults(env, **overrides)

    def episode(key):
        _, st = env.reset(keys.stream(key, keys.ENV), p)

        def body(st, t):
            a = policy(keys.step_key(keys.stream(key, keys.LEARNER), t), st)
            _, st2, r, done, info = env.step(None, st, a, p)
            return st2, (info["knot_opened"], info["success"], info["duration_s"])

        _, (opened, success, duration) = jax.lax.scan(body, st, jnp.arange(env.max_steps))
        first = jnp.argmax(success > 0)
        return opened[-1], success[-1], jnp.where(success[-1] > 0, duration[first], jnp.inf)

    run_keys = keys.run_keys(seed, np.zeros(n_runs, np.uint32), np.arange(n_runs, dtype=np.uint32))
    t0 = time.time()
    out = jax.tree.map(np.asarray, jax.jit(jax.vmap(episode))(run_keys))
    return out, time.time() - t0


def random_policy(key, st):
    return uniform_choice(key, jnp.asarray(grid.LEGAL)[st.pos])


Y3, YM3 = grid.state_index(1, 3), grid.state_index(1, -3)


def y_policy(key, st):
    return jnp.where(st.pos == Y3, YM3, Y3).astype(jnp.int32)


POLICIES = {"random": random_policy, "y3_shaking": y_policy}


def calibration(args):
    result = {}
    for backend in args.backends.split(","):
        env = KinematicBagShake.build({"backend": backend})
        for name, policy in POLICIES.items():
            (opened, success, t_empty), wall = scripted(env, policy, args.runs, args.seed, overrides(args))
            result[f"{backend}/{name}"] = {
                "runs": args.runs, "opened": float(opened.mean()), "emptied": float(success.mean()),
                "median_time_to_empty_s": float(np.median(t_empty)), "wall_s": wall,
            }
            print(backend, name, result[f"{backend}/{name}"], flush=True)
    return result


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a share ``k / n``."""
    p, d = k / n, 1 + z * z / n
    c, h = (p + z * z / (2 * n)) / d, z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return float(c - h), float(c + h)


def substeps(args):
    levels = sorted(int(n) for n in args.substeps.split(","))
    finest = levels[-1]
    policies = [(name, POLICIES[name]) for name in args.policies.split(",")]
    raw, result = {}, {}
    for n in levels:
        env = KinematicBagShake.build({"backend": "mjx", "mjx_substeps": n})
        for name, policy in policies:
            raw[n, name], wall = scripted(env, policy, args.runs, args.seed, overrides(args))
            print(f"mjx_substeps {n} {name}: {wall:.0f} s", flush=True)
    for name, _ in policies:
        _, ref_success, ref_t = raw[finest, name]
        for n in levels:
            opened, success, t = raw[n, name]
            done = np.isfinite(t)
            both = done & np.isfinite(ref_t)
            dt = t[both] - ref_t[both]
            row = {
                "mjx_substeps": n, "runs": int(args.runs),
                "opened": float(opened.mean()), "opened_ci95": wilson(int(opened.sum()), args.runs),
                "emptied": float(success.mean()), "emptied_ci95": wilson(int(success.sum()), args.runs),
                "time_to_empty_mean_s": float(t[done].mean()) if done.any() else None,
                "time_to_empty_ci95_s": float(1.96 * t[done].std(ddof=1) / np.sqrt(done.sum())) if done.sum() > 1 else None,
                f"outcome_differs_from_{finest}": float((success != ref_success).mean()),
                f"time_to_empty_minus_{finest}_mean_s": float(dt.mean()) if dt.size else None,
                f"time_to_empty_minus_{finest}_ci95_s": float(1.96 * dt.std(ddof=1) / np.sqrt(dt.size)) if dt.size > 1 else None,
            }
            result[f"{name}/mjx_substeps={n}"] = row
            print(name, json.dumps(row), flush=True)
    return result


def plot_substeps(args):
    """The ``substeps`` study as a figure: per policy, from the input whose finest level is
    finest, the share of knots opened (Wilson 95 %), and, paired with the finest level, the
    mean difference in time to empty (95 %) and the share of episodes whose outcome differs."""
    from matplotlib.figure import Figure

    best = {}  # policy -> (finest level, {level: row}) of the input with the finest level
    for path in args.inputs.split(","):
        with open(path) as f:
            r = json.load(f)
        by_policy = {}
        for key, row in r.items():
            if key != "meta":
                by_policy.setdefault(key.split("/")[0], {})[row["mjx_substeps"]] = row
        for policy, rows in by_policy.items():
            if max(rows) > best.get(policy, (0, None))[0]:
                best[policy] = (max(rows), rows)
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    ax_open, ax_dt, ax_diff = fig.subplots(1, 3)
    for policy, (finest, rows) in sorted(best.items()):
        n = np.array(sorted(rows))
        get = lambda k: np.array([rows[i][k] if rows[i][k] is not None else np.nan for i in n], float)
        share, ci = get("opened"), np.array([rows[i]["opened_ci95"] for i in n])
        line = ax_open.errorbar(n, share, yerr=[share - ci[:, 0], ci[:, 1] - share], marker="o", capsize=3,
                                label=f"{policy} ({rows[n[0]]['runs']} episodes a level)")
        dt, dci = get(f"time_to_empty_minus_{finest}_mean_s"), get(f"time_to_empty_minus_{finest}_ci95_s")
        keep = (n < finest) & (n >= args.plot_from)
        ax_dt.errorbar(n[keep], dt[keep], yerr=dci[keep], marker="o", capsize=3, color=line[0].get_color(),
                       label=f"{policy}, against {finest}")
        ax_diff.plot(n[keep], get(f"outcome_differs_from_{finest}")[keep], marker="o", color=line[0].get_color(),
                     label=f"{policy}, against {finest}")
    levels = sorted({n for _, rows in best.values() for n in rows})
    for ax in (ax_open, ax_dt, ax_diff):
        ax.set_xscale("log", base=2)
        ax.set_xticks(levels, [str(n) for n in levels])
        ax.minorticks_off()
        ax.set_xlabel("physics steps per action (dotted: the default, 48)")
        ax.axvline(48, color="grey", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if any(n < args.plot_from for n in levels):
        for ax in (ax_dt, ax_diff):
            ax.set_title(f"paired, from {args.plot_from} steps (coarser: unstable, left)", fontsize=8)
    ax_open.set_ylabel("share of knots opened in 100 actions")
    ax_dt.axhline(0, color="black", lw=0.8)
    ax_dt.set_ylabel("time to empty minus the finest level's (s)\npaired episodes emptied at both")
    ax_diff.set_ylabel("share of episodes emptied at one\nlevel and not at the other")
    with open(args.inputs.split(",")[0]) as f:
        meta = json.load(f)["meta"]
    fig.suptitle(f"MJX bag: convergence in the physics step length (same episodes, same random numbers); "
                 f"{meta['device']} ({meta.get('cpu_count', '?')} cores), jax {meta['jax']}, "
                 f"mujoco-mjx {meta.get('mujoco_mjx', '?')}", fontsize=9)
    fig.savefig(args.out, dpi=120)
    print("figure", args.out)
    return None


def q_lambda(args):
    angles = [float(a) for a in args.knot_axis_deg.split(",")]
    learner = QLambda(QLambda.resolve_static({}, {"gamma": [0.9], "lambda": [0.5]}))
    lp = defaults(learner)
    result, arrays = {}, {}
    for backend in args.backends.split(","):
        env = KinematicBagShake.build({"backend": backend})
        trial = EpisodicTrial({"episodes": 50}).make(env, learner)
        cells = np.repeat(np.arange(len(angles)), args.seeds).astype(np.uint32)
        reps = np.tile(np.arange(args.seeds), len(angles)).astype(np.uint32)
        run_keys = keys.run_keys(args.seed, cells, reps)
        ep = defaults(env, **overrides(args))
        ep_batch = {k: jnp.broadcast_to(v, (len(cells),)) for k, v in ep.items()}
        ep_batch["knot_axis_deg"] = jnp.asarray(np.asarray(angles, np.float32)[cells])
        params = {"env": ep_batch, "learner": lp, "advisor": {}, "trial": {}}
        fn = jax.jit(jax.vmap(trial, in_axes=(0, {"env": 0, "learner": None, "advisor": None, "trial": None})))
        t0 = time.time()
        compiled = fn.lower(run_keys, params).compile()
        t_compile = time.time() - t0
        t0 = time.time()
        m = jax.tree.map(np.asarray, compiled(run_keys, params))
        wall = time.time() - t0
        agent_steps = len(cells) * 50 * env.max_steps  # the trial steps the env every horizon step
        phys = agent_steps * (int(env.static["mjx_substeps"]) if backend == "mjx" else 1)
        for ci, angle in enumerate(angles):
            sel = cells == ci
            moves = np.stack([m["moves_x"][sel], m["moves_y"][sel], m["moves_z"][sel]])  # [3, seeds, 50]
            last = moves[:, :, -10:].sum(axis=2)
            share = last / np.maximum(last.sum(axis=0), 1)
            dur = m["duration_s"][sel]
            rew = m["reward"][sel]
            summary = {
                "seeds": int(sel.sum()),
                "time_to_empty_all50_mean_s": float(dur.mean()),
                "time_to_empty_all50_ci95_s": float(1.96 * dur.mean(axis=1).std(ddof=1) / np.sqrt(sel.sum())),
                "time_to_empty_last10_mean_s": float(dur[:, -10:].mean()),
                "reward_all50_mean": float(rew.mean()),
                "reward_last10_mean": float(rew[:, -10:].mean()),
                "success_all50": float(m["success"][sel].mean()),
                "success_last10": float(m["success"][sel][:, -10:].mean()),
                "first4_episodes_no_reward": float((rew[:, :4] == 0).mean()),
                "last10_share_moves_xyz": [float(x) for x in share.mean(axis=1)],
                "runs_mostly_y_last10": float((share[1] > 0.5).mean()),
                "runs_mostly_x_last10": float((share[0] > 0.5).mean()),
            }
            result[f"{backend}/knot_axis_deg={angle:g}"] = summary
            print(backend, angle, json.dumps(summary), flush=True)
            for k, v in m.items():
                arrays[f"{backend}/{angle:g}/{k}"] = v[sel]
        result[f"{backend}/timing"] = {
            "runs": int(len(cells)), "compile_s": t_compile, "run_s": wall,
            "agent_steps_per_s": agent_steps / wall, "physics_steps_per_s": phys / wall,
        }
        print(backend, result[f"{backend}/timing"], flush=True)
    np.savez_compressed(args.out.replace(".json", ".npz"), **arrays)
    return result


def overrides(args):
    """``--set name=value`` env settings."""
    out = {}
    for item in args.set:
        name, value = item.split("=")
        out[name] = float(value)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("what", choices=("calibration", "substeps", "plot_substeps", "q_lambda"))
    ap.add_argument("--runs", type=int, default=64, help="episodes per policy (calibration)")
    ap.add_argument("--seeds", type=int, default=16, help="seeds per knot angle (q_lambda)")
    ap.add_argument("--substeps", default="24,32,48,96,192", help="mjx_substeps levels (substeps)")
    ap.add_argument("--policies", default="random,y3_shaking", help="scripted policies (substeps)")
    ap.add_argument("--inputs", default="", help="comma-separated substeps JSON files (plot_substeps)")
    ap.add_argument("--plot-from", type=int, default=32,
                    help="coarsest level in the paired panels (plot_substeps; 24 is unstable: random moves open 94 %%)")
    ap.add_argument("--knot-axis-deg", default="0,90")
    ap.add_argument("--backends", default="kinematic,mjx")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="env setting override, name=value")
    ap.add_argument("--out", default="bag_shake_mjx_runs.json")
    args = ap.parse_args()
    result = {"calibration": calibration, "substeps": substeps, "plot_substeps": plot_substeps,
              "q_lambda": q_lambda}[args.what](args)
    if result is None:
        return
    result["meta"] = {"jax": jax.__version__, "mujoco": importlib.metadata.version("mujoco"),
                      "mujoco_mjx": importlib.metadata.version("mujoco-mjx"), "cpu_count": os.cpu_count(),
                      "device": str(jax.devices()[0]), "platform": platform.platform(),
                      "args": vars(args)}
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
