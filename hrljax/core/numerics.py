"""Reductions whose rounding cannot depend on the batch they run in.

XLA may vectorise a reduction over a small axis (``jnp.sum`` of five objects' rewards,
``jnp.dot`` of two 3-vectors) differently for different batch sizes, which changes the
order of the floating-point additions and so the last bit of the result: a run in a
batch of 4096 then differs from the same run in a batch of 256 (seen on the CPU).
Written as explicit left-to-right chains of elementwise adds, the order is fixed by the
program and batch invariance (DESIGN.md property 2) holds bit for bit. Use these for any
float reduction inside a trial; integer and max/min reductions are exact anyway.
"""

from __future__ import annotations

import jax.numpy as jnp


def fsum(x):
    """Sum over the last axis, left to right (the axis must have a static, small size)."""
    x = jnp.asarray(x)
    total = x[..., 0]
    for i in range(1, x.shape[-1]):
        total = total + x[..., i]
    return total


def dot3(a, b):
    """``a . b`` for 3-vectors, in a fixed order."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm3(a):
    return jnp.sqrt(dot3(a, a))
