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
the dots it rewrites), and again by the MJX function that ``forward.py`` called for them
(``smooth.kinematics``, ``constraint.make_constraint``, ``solver.solve``, ...), read from the
stack frames XLA keeps with each instruction. ``--dump`` keeps the compiled text.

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
STACK_FRAME = re.compile(r"stack_frame_id=(\d+)")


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


def numbered(lines: list[str], title: str) -> dict[int, str]:
    """One of the numbered tables (``FileNames``, ``StackFrames``, ...) that head the compiled text."""
    out = {}
    if title in lines:
        for line in lines[lines.index(title) + 1:]:
            row = re.match(r"^(\d+) (.*)$", line)
            if not row:
                break
            out[int(row.group(1))] = row.group(2)
    return out


def frame_callers(text: str):
    """``frame id -> [(file, function), ...]``, innermost call first, from the compiled text's tables."""
    lines = text.splitlines()
    files = {k: v.strip('"').rsplit("/", 1)[-1] for k, v in numbered(lines, "FileNames").items()}
    funcs = {k: v.strip('"') for k, v in numbered(lines, "FunctionNames").items()}
    def field(row: str, name: str) -> int:
        return int(re.search(name + r"=(\d+)", row).group(1))

    locs = {k: (files[field(v, "file_name_id")], funcs[field(v, "function_name_id")])
            for k, v in numbered(lines, "FileLocations").items()}
    # a frame's parent_frame_id counts from 1 (0: no parent)
    frames = {k: (field(v, "file_location_id"), field(v, "parent_frame_id") - 1)
              for k, v in numbered(lines, "StackFrames").items()}

    def chain(fid: int) -> list[tuple[str, str]]:
        out = []
        while fid in frames and len(out) < 1000:
            loc, fid = frames[fid]
            out.append(locs[loc])
        return out
    return chain


def mjx_function(chain: list[tuple[str, str]]) -> str:
    """The MJX function that ``forward.py`` called (``smooth.kinematics``); ``forward.<name>`` for
    forward.py's own operations; ``env`` for ours around the step; ``(no source)`` for none."""
    for callee, caller in zip(chain, chain[1:]):
        if caller[0] == "forward.py" and callee[0] != "forward.py":
            return f"{callee[0].removesuffix('.py')}.{callee[1].split('.')[0]}"
    outer_forward = [f for f in chain if f[0] == "forward.py"]
    if outer_forward:
        return f"forward.{outer_forward[0][1]}"
    return "env" if chain else "(no source)"


def kernels(lines: list[str]):
    """``(opcode, line)`` of each instruction that is a kernel or library call."""
    for line in lines:
        instr = INSTR.match(line)
        if instr and instr.group(2) not in NOT_KERNELS:
            yield instr.group(2), line


def count_by_function(text: str, lines: list[str]) -> collections.Counter:
    chain = frame_callers(text)
    counts: collections.Counter = collections.Counter()
    for _, line in kernels(lines):
        frame = STACK_FRAME.search(line)
        counts[mjx_function(chain(int(frame.group(1)))) if frame else "(no source)"] += 1
    return counts


def count_body(lines: list[str]) -> dict[str, collections.Counter]:
    by_stage: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for opcode, line in kernels(lines):
        by_stage[stage_of(line)][opcode] += 1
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
    by_function = count_by_function(text, comps[body])
    dev = jax.devices()[0]
    record = {
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "jax": jax.__version__, "bags": args.bags,
        "loop_body": body, "kernels": sum(sum(c.values()) for c in by_stage.values()),
        "by_stage": {s: dict(c.most_common()) for s, c in sorted(by_stage.items())},
        "by_function": dict(by_function.most_common()),
    }
    Path(args.out).write_text(json.dumps(record, indent=1))
    print(f"{record['device']}, jax {jax.__version__}, {args.bags} bags: {record['kernels']} kernels and library "
          f"calls per physics step (loop body {body})")
    for stage, c in sorted(by_stage.items(), key=lambda kv: -sum(kv[1].values())):
        print(f"  {stage:18s} {sum(c.values()):4d}  " + ", ".join(f"{k} {v}" for k, v in c.most_common(6)))
    print("by the MJX function forward.py called: " + ", ".join(f"{k} {v}" for k, v in by_function.most_common()))


if __name__ == "__main__":
    main()
