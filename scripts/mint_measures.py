"""The MINT-RL paper's measures from our components, before the experiment engine exists.

Runs every condition of Figs. 3 and 9 as cells of ONE vmapped program per task (50
seeds each by default; keys from ``keys.run_keys`` with the cell's settings hash, as the
engine derives them) and prints, per condition, the episodes until the evaluated policy
first reaches 80 % (kitchen) / 100 % (sorting) of the maximum reward: median, IQR, runs
that never reach it, and a two-sided Mann-Whitney U test against no input.

    PYTHONPATH=. python scripts/mint_measures.py [--seeds 50] [--kitchen-episodes 400]

The lead's experiment files will supersede this; it exists so that the components'
numbers can be checked against the paper now.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats

from hrljax.advisors.oracle import Oracle
from hrljax.core import keys
from hrljax.envs.kitchen import Kitchen
from hrljax.envs.sorting import Sorting
from hrljax.learners.mint import Mint
from hrljax.trials.mint import MintTrial

NO_SC = {"beta_increase": 0.0}
KITCHEN = {  # Sec. 4.1.1: no self-confidence in the kitchen
    "no input": (NO_SC, {}),
    "subgoals (eta 10)": (NO_SC, {"subgoals": True}),
    "rejection only": (NO_SC, {"p_reject": 1.0}),
    "suggestions p=1.0": (NO_SC, {"p_suggest": 1.0}),
    "suggestions p=0.2": (NO_SC, {"p_suggest": 0.2}),
    "feedback p=1.0": (NO_SC, {"p_feedback": 1.0}),
    "feedback p=0.5": (NO_SC, {"p_feedback": 0.5}),
    "feedback p=0.2": (NO_SC, {"p_feedback": 0.2}),
}
SORTING = {  # Sec. 4.2.1: self-confidence delta 0.2, I_min 7 unless stated
    "no input": ({}, {}),
    "useful structural feedback": ({}, {"p_feedback": 1.0}),
    "random box feedback, no self-confidence": (NO_SC, {"p_feedback": 1.0, "unsure_input": "random"}),
    "random box feedback, self-confidence": ({}, {"p_feedback": 1.0, "unsure_input": "random"}),
    "random box advice, no self-confidence": (NO_SC, {"p_suggest": 1.0, "unsure_input": "random"}),
    "random box advice, self-confidence": ({}, {"p_suggest": 1.0, "unsure_input": "random"}),
    "colour box advice, self-confidence": ({}, {"p_suggest": 1.0, "unsure_input": "hypothesis"}),
}


def leaves(component, over):
    return {s.name: jnp.asarray(s.to_leaf(over.get(s.name, s.default))) for s in component.schema if not s.static}


def run_task(env, conditions, episodes, seeds, seed=0):
    learner, advisor = Mint(), Oracle()
    trial = MintTrial({"episodes": episodes}).make(env, learner, advisor)
    names = list(conditions)
    rows = [{"env": leaves(env, {}), "learner": leaves(learner, lo), "advisor": leaves(advisor, ao), "trial": {}}
            for lo, ao in conditions.values()]
    cell_ids = [keys.cell_hash({"env": env.name, **{f"learner.{k}": v for k, v in lo.items()},
                                **{f"advisor.{k}": v for k, v in ao.items()}}) for lo, ao in conditions.values()]
    which = np.repeat(np.arange(len(names)), seeds)
    run_keys = keys.run_keys(seed, np.asarray(cell_ids)[which], np.tile(np.arange(seeds), len(names)))
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *[rows[c] for c in which])
    t0 = time.time()
    out = jax.block_until_ready(jax.jit(jax.vmap(trial))(run_keys, stacked))
    took = time.time() - t0
    return names, {k: np.asarray(v).reshape(len(names), seeds, episodes) for k, v in out.items()}, took


def episodes_to(curves, level):
    hit = curves >= level - 1e-4
    return np.where(hit.any(-1), hit.argmax(-1) + 1.0, np.inf)


def table(title, names, out, level, paper_no_input):
    print(f"\n### {title}: episodes until eval_reward >= {level:g}")
    print("| condition | median | IQR | never | mean final eval | Mann-Whitney U vs no input |")
    print("| --- | --- | --- | --- | --- | --- |")
    base = episodes_to(out["eval_reward"][0], level)
    result = {}
    for i, name in enumerate(names):
        e = episodes_to(out["eval_reward"][i], level)
        finite_cap = np.where(np.isinf(e), out["eval_reward"].shape[-1] + 1, e)  # censored: ranked last
        q1, med, q3 = np.percentile(finite_cap, [25, 50, 75])
        if i == 0:
            test = f"paper no-input median {paper_no_input}"
        else:
            u = stats.mannwhitneyu(finite_cap, np.where(np.isinf(base), len(out["eval_reward"][0, 0]) + 1, base),
                                   alternative="two-sided")
            test = f"U = {u.statistic:.0f}, p = {u.pvalue:.2g}"
        final = out["eval_reward"][i, :, -10:].mean()
        never = int(np.isinf(e).sum())
        shown = lambda x: ">" + str(out["eval_reward"].shape[-1]) if x > out["eval_reward"].shape[-1] else f"{x:g}"
        print(f"| {name} | {shown(med)} | {shown(q1)}-{shown(q3)} | {never} | {final:.1f} | {test} |")
        result[name] = {"median": float(med), "q1": float(q1), "q3": float(q3), "never": never,
                        "final_eval": float(final)}
    return result


def curves(title, names, out, at):
    print(f"\n{title}: mean (sd) eval_reward over seeds after episode ...")
    print("| condition | " + " | ".join(str(e) for e in at) + " |")
    print("| --- |" + " --- |" * len(at))
    for i, name in enumerate(names):
        ev = out["eval_reward"][i]
        cells = [f"{ev[:, e - 1].mean():.1f} ({ev[:, e - 1].std():.1f})" for e in at]
        print(f"| {name} | " + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--kitchen-episodes", type=int, default=400)
    ap.add_argument("--sorting-episodes", type=int, default=60)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    res = {}
    names, out, took = run_task(Kitchen(), KITCHEN, args.kitchen_episodes, args.seeds)
    print(f"kitchen: {len(names) * args.seeds} runs x {args.kitchen_episodes} episodes in {took:.0f} s (incl. compile)")
    res["kitchen"] = table("Kitchen (Fig. 3)", names, out, 80.0, 111)
    curves("Kitchen", names, out, [5, 10, 25, 50, 100, 150, 200])
    names, out, took = run_task(Sorting(), SORTING, args.sorting_episodes, args.seeds)
    print(f"\nsorting: {len(names) * args.seeds} runs x {args.sorting_episodes} episodes "
          f"in {took:.0f} s (incl. compile)")
    res["sorting"] = table("Sorting (Fig. 9)", names, out, 10.0, 16.5)
    curves("Sorting", names, out, [3, 5, 10, 15, 20, 30, 60])
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
