"""Where the time of one MJX physics step goes on the device: kernels running, or the gaps between them.

``mjx_kernels.py`` counts the kernels XLA compiles for one physics step of the bag (115 on
a GPU); ``bench_mjx.py`` times the step (0.28-0.39 ms at 1 to 2,000 bags). This script
says which of the two the time is: it runs ``bench_mjx.py``'s program (N bags, random legal
actions of ``mjx_substeps`` physics steps each) once to compile and warm it, then again under
``jax.profiler`` with a Perfetto trace, and reads the device's activity from that trace:

* kernels per physics step, and their busy time (the union of their intervals on the
  device's tracks) against the wall time of the traced run;
* the median kernel and the median gap between one kernel's end and the next one's start;
* the kernels that take the most time, by name.

If busy time is near the wall time, the device is executing tiny kernels back to back and
only fewer (larger) kernels shorten a step; if it is far below, the device waits between
kernels for their launches, which CUDA graphs (XLA's command buffers) are meant to remove.

    python benchmarks/mjx_profile.py --bags 1,2000 --actions 2 --out mjx_profile.json

The traces stay in ``--trace-dir`` (one folder per size) for https://ui.perfetto.dev.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_mjx import _jaxlib_version, mjx_program  # noqa: E402

from hrljax.envs.bag_shake.kinematic import KinematicBagShake  # noqa: E402

DEVICE_MARKERS = ("/device:GPU", "/device:TPU")  # process names of device tracks in JAX's trace
# A device's derived lines (one event per module or XLA op, spanning its kernels), not kernels:
DERIVED_LINES = ("XLA Modules", "XLA Ops", "TensorFlow Ops", "Framework", "Steps", "Source", "Launch Stats")


def read_trace(path: Path) -> tuple[dict[int, str], dict[tuple[int, int], str], list[dict]]:
    """A Perfetto (Chrome JSON) trace: process names by pid, thread names by (pid, tid), and its
    complete ('X') events."""
    with gzip.open(path, "rt") as f:
        data = json.load(f)
    events = data["traceEvents"] if isinstance(data, dict) else data
    meta = [e for e in events if e.get("ph") == "M"]
    procs = {e["pid"]: e.get("args", {}).get("name", "") for e in meta if e.get("name") == "process_name"}
    threads = {(e["pid"], e.get("tid")): e.get("args", {}).get("name", "") for e in meta
               if e.get("name") == "thread_name"}
    return procs, threads, [e for e in events if e.get("ph") == "X" and "dur" in e]


def merged(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """[start, end) intervals merged where they overlap or touch, in time order."""
    out: list[list[float]] = []
    for start, end in sorted(intervals):
        if out and start <= out[-1][1]:
            out[-1][1] = max(out[-1][1], end)
        else:
            out.append([start, end])
    return [(a, b) for a, b in out]


def device_activity(procs: dict[int, str], threads: dict[tuple[int, int], str], events: list[dict],
                    physics_steps: int) -> dict:
    """Kernels per physics step, busy against spanned time, kernel and gap medians, top kernels."""
    def line(e):
        return f"{procs.get(e['pid'], e['pid'])} / {threads.get((e['pid'], e.get('tid')), e.get('tid'))}"

    on_device = [e for e in events if any(m in procs.get(e["pid"], "") for m in DEVICE_MARKERS)]
    lines = collections.Counter(line(e) for e in events)
    dev = [e for e in on_device if not any(d in threads.get((e["pid"], e.get("tid")), "") for d in DERIVED_LINES)]
    if not dev:
        return {"device_events": 0, "lines": dict(lines)}
    busy_iv = merged([(float(e["ts"]), float(e["ts"]) + float(e["dur"])) for e in dev])
    span = busy_iv[-1][1] - busy_iv[0][0]
    busy = sum(b - a for a, b in busy_iv)
    gaps = [b[0] - a[1] for a, b in zip(busy_iv, busy_iv[1:])]  # device idle between kernels
    by_name = collections.defaultdict(lambda: [0, 0.0])
    for e in dev:
        by_name[e["name"]][0] += 1
        by_name[e["name"]][1] += float(e["dur"])
    top = sorted(by_name.items(), key=lambda kv: -kv[1][1])[:20]
    return {
        "device_events": len(dev), "lines": dict(lines),
        "kernels_per_physics_step": len(dev) / physics_steps,
        "span_us_per_physics_step": span / physics_steps, "busy_us_per_physics_step": busy / physics_steps,
        "busy_share": busy / span if span > 0 else float("nan"),
        "median_kernel_us": float(np.median([e["dur"] for e in dev])),
        "median_gap_us": float(np.median(gaps)) if gaps else 0.0,
        "top_kernels": [{"name": n[:120], "count": c, "us": us} for n, (c, us) in top],
    }


def profile(env, n: int, actions: int, trace_dir: Path) -> dict:
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(jnp.arange(n))
    t0 = time.perf_counter()
    compiled = mjx_program(env, n, actions).lower(keys).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(keys))  # warm: the traced run is a steady-state one
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(keys))
    untraced_s = time.perf_counter() - t0
    trace_dir.mkdir(parents=True, exist_ok=True)
    with jax.profiler.trace(str(trace_dir), create_perfetto_trace=True):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(keys))
        traced_s = time.perf_counter() - t0
    steps = actions * int(env.static["mjx_substeps"])
    found = sorted(trace_dir.rglob("perfetto_trace.json.gz"), key=os.path.getmtime)
    row = {"bags": n, "physics_steps": steps, "compile_s": compile_s,
           "untraced_us_per_physics_step": untraced_s / steps * 1e6,
           "traced_us_per_physics_step": traced_s / steps * 1e6}
    if found:
        row.update(device_activity(*read_trace(found[-1]), steps))
        row["trace"] = str(found[-1])
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bags", default="1,2000", help="comma-separated numbers of parallel bags")
    ap.add_argument("--actions", type=int, default=2, help="random actions per bag in the traced run")
    ap.add_argument("--trace-dir", default="/tmp/mjx_profile")
    ap.add_argument("--out", default="mjx_profile.json")
    args = ap.parse_args()
    env = KinematicBagShake.build({"backend": "mjx"})
    dev = jax.devices()[0]
    meta = {"device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "jax": jax.__version__,
            "jaxlib": _jaxlib_version(), "xla_flags": os.environ.get("XLA_FLAGS", ""), "actions": args.actions,
            "numerics": {k: v for k, v in env.static.items() if k.startswith("mjx_")}}
    rows = []
    for n in (int(x) for x in args.bags.split(",")):
        row = profile(env, n, args.actions, Path(args.trace_dir) / f"bags{n}")
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "top_kernels"}), flush=True)
        for k in row.get("top_kernels", [])[:10]:
            print(f"    {k['count']:6d} {k['us']:10.1f} us  {k['name']}")
        with open(args.out, "w") as f:  # after every size: a call cut short keeps what it measured
            json.dump({"meta": meta, "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
