"""The benchmark scripts' own parsing (benchmarks/ is not a package: loaded by path)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp

ROOT = Path(__file__).resolve().parents[1]


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scaled_sine(x):
    return jnp.sin(x) * 3.0


def caller(x):
    return scaled_sine(x) + jnp.cos(x) ** 2


def test_kernels_are_traced_back_to_the_functions_that_made_them():
    """mjx_kernels.py reads each instruction's call chain from XLA's stack-frame tables: the
    sine's chain is scaled_sine < caller, the cosine's starts at caller."""
    mk = load("mjx_kernels")
    text = jax.jit(caller).lower(jnp.ones(8)).compile().as_text()
    chain = mk.frame_callers(text)
    chains = []
    for line in text.splitlines():
        frame = mk.STACK_FRAME.search(line)
        if frame and (" sine(" in line or " cosine(" in line):
            chains.append((line.split("(")[0].split()[-1], [f for _, f in chain(int(frame.group(1)))]))
    ops = {op for op, _ in chains}
    assert {"sine", "cosine"} <= ops, chains
    for op, funcs in chains:
        here = [f for f in funcs if f in ("scaled_sine", "caller")]
        assert here == (["scaled_sine", "caller"] if op == "sine" else ["caller"]), (op, funcs)
    # the grouping the record uses: the function forward.py called, else ours (env) or none
    assert mk.mjx_function([("smooth.py", "kinematics.<locals>.fn"), ("smooth.py", "kinematics"),
                            ("forward.py", "fwd_position"), ("forward.py", "step")]) == "smooth.kinematics"
    assert mk.mjx_function([("forward.py", "_advance"), ("forward.py", "step")]) == "forward._advance"
    assert mk.mjx_function([("mjx.py", "substep")]) == "env"
    assert mk.mjx_function([]) == "(no source)"
