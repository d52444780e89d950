"""Runs behind the MJX bag-shaking report (not an experiment file: the engine's format is
not final). Standalone: ``python benchmarks/bag_shake_mjx_runs.py calibration|q_lambda``.

``calibration`` repeats, on both backends, the two statistics the kinematic backend's
time-scale constants were chosen by (kinematic module docstring): the share of random
shaking episodes whose knot opens within 100 actions (asked: at most 15 %) and the share
of sustained Y3/Y-3 shaking episodes that open (asked: at least 90 %).

``q_lambda`` runs Watkins' Q(lambda) with the paper's settings (50 episodes, epsilon 0.1
then 5 greedy) through the episodic trial, vmapped over seeds and knot axis angles, on
both backends, and writes per-episode metrics to an ``.npz`` and a summary JSON.
"""

from __future__ import annotations

import argparse
import json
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


def calibration(args):
    result = {}
    for backend in args.backends.split(","):
        env = KinematicBagShake.build({"backend": backend})
        for name, policy in (("random", random_policy), ("y3_shaking", y_policy)):
            (opened, success, t_empty), wall = scripted(env, policy, args.runs, args.seed, overrides(args))
            result[f"{backend}/{name}"] = {
                "runs": args.runs, "opened": float(opened.mean()), "emptied": float(success.mean()),
                "median_time_to_empty_s": float(np.median(t_empty)), "wall_s": wall,
            }
            print(backend, name, result[f"{backend}/{name}"], flush=True)
    return result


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
    ap.add_argument("what", choices=("calibration", "q_lambda"))
    ap.add_argument("--runs", type=int, default=64, help="episodes per policy (calibration)")
    ap.add_argument("--seeds", type=int, default=16, help="seeds per knot angle (q_lambda)")
    ap.add_argument("--knot-axis-deg", default="0,90")
    ap.add_argument("--backends", default="kinematic,mjx")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="env setting override, name=value")
    ap.add_argument("--out", default="bag_shake_mjx_runs.json")
    args = ap.parse_args()
    result = calibration(args) if args.what == "calibration" else q_lambda(args)
    result["meta"] = {"jax": jax.__version__, "device": str(jax.devices()[0]), "platform": platform.platform(),
                      "args": vars(args)}
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
