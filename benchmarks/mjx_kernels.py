"""What one MJX physics step of the bag costs in kernels, read from XLA's compiled program.

At a few thousand bags a physics step is bound by kernel launches, not arithmetic
(docs/benchmarks.md: 0.57 ms per step at 1 bag, 0.73-0.8 ms at 1000). This compiles
``bench_mjx.py``'s program (N bags, one random action of ``mjx_substeps`` physics steps)
on the current backend, finds the physics-step loop (the ``while`` whose body holds
``mjx.step``'s operations), and counts the instructions of its body that are kernels or
library calls on that backend (fusions, custom calls, copies, sorts, scatters, nested
loops; not tuples, parameters, constants or bitcasts), grouped by the MJX stage their
operations come from (``fwd_position``, ``solve``, ...; ``env`` for the knot, hazard,
scale and servo reference around it; ``(no op_name)`` where XLA kept no source, as for
the dots it rewrites). ``--dump`` keeps the compiled text.

    python benchmarks/mjx_kernels.py --bags 2000 --out mjx_kernels.json
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_mjx import mjx_program  # noqa: E402

from hrljax.envs.bag_shake.kinematic import KinematicBagShake  # noqa: E402

NOT_KERNELS = {"parameter", "get-tuple-element", "tuple", "constant", "bitcast", "after-all", "partition-id",
               "replica-id", "opt-barrier"}
STAGES = ("fwd_position", "fwd_velocity", "fwd_actuation", "fwd_acceleration", "solve", "euler",
          "integrate", "rungekutta4", "implicit")
HEADER = re.compile(r"^(?:ENTRY )?%?([\w.\-]+) .*\{\s*$")
INSTR = re.compile(r"^\s*(?:ROOT )?%?([\w.\-]+) = [^=]*? ([a-z][\w\-]*)\(")
WHILE_BODY = re.compile(r"body=%?([\w.\-]+)")
OP_NAME = re.compile(r'op_name="([^"]*)"')


def computations(text: str) -> dict[str, list[str]]:
    """The compiled module's computations: name -> instruction lines."""
    comps, name = {}, None
    for line in text.splitlines():
        head = HEADER.match(line)
        if head and " = " not in line.split("{")[0]:
            name = head.group(1)
            comps[name] = []
        elif line.strip() == "}":
            name = None
        elif name is not None and " = " in line:
            comps[name].append(line)
    return comps


def stage_of(line: str) -> str:
    found = OP_NAME.search(line)
    if not found:
        return "(no op_name)"  # XLA dropped the metadata (its dot rewrites do)
    scopes = found.group(1).split("/")
    for stage in STAGES:
        if stage in scopes:
            return stage
    return "step (other)" if "step" in scopes else "env"


def count_body(lines: list[str]) -> dict[str, collections.Counter]:
    by_stage: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for line in lines:
        instr = INSTR.match(line)
        if instr and instr.group(2) not in NOT_KERNELS:
            by_stage[stage_of(line)][instr.group(2)] += 1
    return by_stage


def physics_loop(comps: dict[str, list[str]]) -> str:
    """The while body with the most instructions scoped in ``mjx.step`` (the physics-step loop)."""
    bodies = {m.group(1) for lines in comps.values() for line in lines
              if " while(" in line and (m := WHILE_BODY.search(line))}
    if not bodies:
        raise SystemExit("no while loop in the compiled program (is mjx_unroll the whole loop?)")
    return max(bodies, key=lambda b: sum("/step/" in line for line in comps.get(b, ())))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bags", type=int, default=2000)
    ap.add_argument("--out", default="mjx_kernels.json")
    ap.add_argument("--dump", default=None, help="also write the compiled program's text here")
    args = ap.parse_args()
    env = KinematicBagShake.build({"backend": "mjx"})
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(jnp.arange(args.bags))
    text = mjx_program(env, args.bags, 1).lower(keys).compile().as_text()
    if args.dump:
        Path(args.dump).write_text(text)
    comps = computations(text)
    body = physics_loop(comps)
    by_stage = count_body(comps[body])
    dev = jax.devices()[0]
    record = {
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "jax": jax.__version__, "bags": args.bags,
        "loop_body": body, "kernels": sum(sum(c.values()) for c in by_stage.values()),
        "by_stage": {s: dict(c.most_common()) for s, c in sorted(by_stage.items())},
    }
    Path(args.out).write_text(json.dumps(record, indent=1))
    print(f"{record['device']}, jax {jax.__version__}, {args.bags} bags: {record['kernels']} kernels and library "
          f"calls per physics step (loop body {body})")
    for stage, c in sorted(by_stage.items(), key=lambda kv: -sum(kv[1].values())):
        print(f"  {stage:18s} {sum(c.values()):4d}  " + ", ".join(f"{k} {v}" for k, v in c.most_common(6)))


if __name__ == "__main__":
    main()
