"""Figure of one or more ``bench_mjx.py`` records: physics steps per second against the
number of parallel bags, MJX beside CPU MuJoCo on the same host, with the issue's 10x
target drawn over the CPU line, and the device and versions of each record in the legend.

    python benchmarks/plot_bench_mjx.py benchmarks/records/2026-12-16-h100/bench_mjx.json \
        --label "new numerics" benchmarks/records/2026-12-14-h100/bench_mjx.json --label "2026-12-14" \
        --out benchmarks/records/2026-12-16-h100/bench_mjx.png
"""

from __future__ import annotations

import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def describe(meta: dict) -> str:
    dev = meta.get("device", "?").split(":", 1)[-1]
    return f"{dev}, jax {meta.get('jax')}, mujoco {meta.get('mujoco')} / mjx {meta.get('mujoco_mjx')}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("records", nargs="+", help="bench_mjx.json files")
    ap.add_argument("--label", action="append", default=[], help="one per record, in order")
    ap.add_argument("--out", required=True, help="PNG to write")
    args = ap.parse_intermixed_args()  # "REC --label A REC --label B", as the docstring shows
    if args.label and len(args.label) != len(args.records):
        ap.error(f"--label given {len(args.label)} times for {len(args.records)} records: give one per record or none")
    fig, ax = plt.subplots(figsize=(7.5, 4.2 + 0.5 * len(args.records)))
    for i, path in enumerate(args.records):
        with open(path) as f:
            rec = json.load(f)
        rows = [r for r in rec["rows"] if r["cpu_mujoco"].get("threads")]
        label = args.label[i] if args.label else path
        bags = [r["bags"] for r in rows]
        mjx_rate = [r["mjx"]["physics_steps_per_s"] for r in rows]
        cpu_rate = [r["cpu_mujoco"]["physics_steps_per_s"] for r in rows]
        threads = rows[0]["cpu_mujoco"]["threads"] if rows else 0
        line, = ax.plot(bags, mjx_rate, "o-", label=f"{label} ({describe(rec['meta'])})")
        ax.plot(bags, cpu_rate, "s--", color=line.get_color(), alpha=0.6,
                label=f"CPU MuJoCo, {threads} threads, same host ({label})")
        ax.plot(bags, [10 * c for c in cpu_rate], ":", color=line.get_color(), alpha=0.6,
                label=f"10x CPU: the issue's target ({label})")
        for b, m, c in zip(bags, mjx_rate, cpu_rate):
            # each record's ratios one line lower than the last one's, so that close ones stay legible
            ax.annotate(f"{m / c:.2g}x", (b, m), textcoords="offset points", xytext=(5, -12 - 9 * i), fontsize=7,
                        color=line.get_color())
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("parallel bags")
    ax.set_ylabel("physics steps per second")
    ax.set_title("Bag shaking on MJX against CPU MuJoCo (env step with knot and scale vs physics only)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1, frameon=False)  # below: no data hidden
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
