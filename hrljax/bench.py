"""``hrljax bench``: agent-steps per second of an experiment's program, against NumPy.

For each requested number of runs N the experiment's first program is compiled for N
runs and timed (compile time reported separately; the fastest of a few calls is
kept). The baseline is a plain NumPy loop of the same algorithm, one run at a time
(:mod:`hrljax.reference`: the float64 bag model and Watkins Q(lambda) with per-step
whole-array updates), timed in the same process, so the ratio compares like with like
on the same machine. Two throughputs are given: agent-steps actually taken (an episode
ends when the bag is empty) and step slots (runs x episodes x horizon), which is what
the fixed-length scan executes.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from hrljax.core.errors import SpecError
from hrljax.experiment.grid import resolve
from hrljax.experiment.results import environment_record
from hrljax.experiment.runner import MIN_BATCH, batch_of, bench_program
from hrljax.experiment.spec import load_spec


def numpy_baseline(spec, runs: int) -> dict | None:
    """Time ``runs`` runs of Q(lambda) on the kinematic bag in plain NumPy (None if unsupported)."""
    from hrljax.reference.bag_shake_numpy import BagShakeNumpy, legal
    from hrljax.reference.q_lambda_numpy import QLambdaNumpy

    grid = resolve(spec)
    cell = grid.cells[0]
    st = cell.settings
    if (st.get("env.name"), st.get("env.backend"), st.get("learner.name"), st.get("trial.name")) != (
            "bag_shake", "kinematic", "q_lambda", "episodic"):
        return None
    env_p = {k.split(".", 1)[1]: v for k, v in st.items() if k.startswith("env.") and isinstance(v, float)}
    n_obj, horizon, substeps = st["env.n_objects"], st["env.max_actions"], st["env.substeps"]
    episodes = st["trial.episodes"]
    masks = np.array([[legal(s, a) for a in range(19)] for s in range(19)])
    steps, t0 = 0, time.perf_counter()
    for r in range(runs):
        rng = np.random.default_rng(r)
        env = BagShakeNumpy(env_p, n_obj, horizon, substeps)
        ql = QLambdaNumpy(19, 19, st["learner.alpha"], st["learner.gamma"], st["learner.lambda"], st["learner.q_init"])
        for e in range(episodes):
            eps = 0.0 if e >= episodes - st["learner.greedy_last"] else st["learner.epsilon"]
            mu = env_p["friction"] * np.exp(env_p["friction_sd"] * rng.normal())
            length = env_p["knot_length_mm"] * np.exp(env_p["knot_sd"] * rng.normal())
            s = env.reset(mu, length, np.sort(rng.exponential(size=n_obj)))
            ql.begin_episode()
            a = ql.act(rng, s, masks[s], eps)
            for _ in range(horizon):
                s2, rew, term, trunc, _ = env.step(a)
                a2 = ql.act(rng, s2, masks[s2], eps)
                ql.update(s, a, rew, s2, term, a2, masks[s2], vectorised=True)
                steps += 1
                s, a = s2, a2
                if term or trunc:
                    break
    dt = time.perf_counter() - t0
    return {"runs": runs, "run_s": dt, "agent_steps": steps, "agent_steps_per_s": steps / dt}


def run_bench(experiment: str, runs: list[int], numpy_runs: int = 2, episodes: int | None = None,
              overrides: list[str] = (), out: Path | None = None) -> list[dict]:
    overrides = list(overrides) + ([f"trial.episodes={episodes}"] if episodes is not None else [])
    if out is not None:  # before the timing, not after it
        try:
            with open(out, "a"):
                pass
        except OSError as e:
            raise SpecError(f"--out {out}: cannot be written ({e.strerror}); give a file in a folder that exists") from None
    spec = load_spec(experiment, overrides=overrides, replicates=1)
    try:
        grid = resolve(spec)
    except SpecError as e:
        if episodes is not None and "trial.episodes" in str(e):
            raise SpecError(f"--episodes {episodes} sets trial.episodes: {e}") from None
        raise
    env_rec = environment_record()
    base = numpy_baseline(spec, numpy_runs) if numpy_runs > 0 else None
    group = grid.groups[0]
    comps = group.build()
    # the action slots of one run: an episodic trial's episodes times the env's horizon (the
    # program steps them all, masked after an episode ends); other trials: not counted
    episodic = comps["trial"].name == "episodic"
    slots_per_run = int(comps["trial"].static["episodes"]) * int(comps["env"].max_steps) if episodic else None
    print(f"device: {env_rec['devices'][0]} x{env_rec['device_count']}, jax {env_rec['jax']}, "
          f"experiment {spec.name} {overrides or ''}")
    if base:
        print(f"NumPy baseline (one run at a time, {base['runs']} runs): {base['agent_steps_per_s']:,.0f} agent-steps/s")
    elif numpy_runs > 0:
        print("no NumPy baseline for this experiment (there is one for Q(lambda) on the kinematic bag): "
              "the 'x NumPy' column is '-'")
    else:
        print("no NumPy baseline (--numpy-runs 0): the 'x NumPy' column is '-'")
    timed = f"program 1 ({grid.program_label(group)}), its runs spread over its {len(group.cells)} cell(s)"
    if len(grid.groups) > 1:
        timed += f"; the grid's other {len(grid.groups) - 1} program(s) are not timed: narrow it with --set to time one"
    print(f"timed: {timed}")
    if episodic:
        print("slots/s: the horizon's action slots a second, those after a run's episode ended included "
              "(the program steps them, masked)")
    else:
        print(f"slots/s: '-' (trial {comps['trial'].name} has no fixed horizon of action slots)")
    n_dev = env_rec["device_count"]
    padded = any(batch_of(n, n_dev) != n for n in runs)  # as the runner pads a chunk
    if padded:
        print(f"runs are padded as the runner pads a chunk, to a multiple of the {n_dev} device(s) with at least "
              f"{MIN_BATCH} on each (the padding's steps are not counted, its time is): 'computed' gives the "
              "runs the program stepped")
    header = f"{'runs':>9} {'compile s':>10} {'run s':>9} {'agent-steps/s':>15} {'slots/s':>14} {'x NumPy':>9}"
    print(header + (f" {'computed':>9}" if padded else ""))
    records = []
    for n in runs:
        res = bench_program(spec, n, repeats=2 if n <= 100_000 else 1)
        rate = res["agent_steps"] / res["run_s"]
        slots = n * slots_per_run / res["run_s"] if slots_per_run else float("nan")
        ratio = rate / base["agent_steps_per_s"] if base else float("nan")
        shown = f"{ratio:>9.1f}" if base else f"{'-':>9}"
        slots_shown = f"{slots:>14,.0f}" if slots_per_run else f"{'-':>14}"
        print(f"{n:>9} {res['compile_s']:>10.1f} {res['run_s']:>9.3f} {rate:>15,.0f} {slots_shown} {shown}"
              + (f" {res['batch']:>9}" if padded else ""), flush=True)
        rec = {"experiment": spec.name, "overrides": overrides, "program": grid.program_label(group), **res,
               "agent_steps_per_s": rate, "slots_per_s": slots, "numpy": base, "speedup_vs_numpy": ratio,
               "env": env_rec}
        records.append(rec)
        if out is not None:
            with open(out, "a") as f:
                f.write(json.dumps(rec, default=repr) + "\n")
    return records
