"""Reductions whose rounding cannot depend on the batch they run in.

XLA may vectorise a reduction over a small axis (``jnp.sum`` of five objects' rewards,
``jnp.dot`` of two 3-vectors) differently for different batch sizes, which changes the
order of the floating-point additions and so the last bit of the result: a run in a
batch of 4096 then differs from the same run in a batch of 256 (seen on the CPU).
The helpers here fix the order (a matrix-vector product for sums over an axis, explicit
chains of adds for 3-vectors), so batch invariance (DESIGN.md property 2) holds bit for
bit. Use them for any float reduction inside a trial; integer and max/min reductions are
exact anyway.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def fsum(x):
    """Sum over the last axis in an order that does not depend on the batch.

    Written as a matrix-vector product with a vector of ones (full float32 precision):
    each row is reduced over the same K elements in the same order however many rows
    there are, while ``jnp.sum``'s reduction emitter picks its vectorisation by shape
    (tests/test_engine.py::test_large_batches_are_bitwise_invariant catches the
    difference). An unrolled chain of adds is order-fixed too but made the whole
    bag-shaking program 9x slower on the CPU (XLA fused it badly); the product costs
    nothing. Multiplying by 1.0 is exact, so only the order of the adds matters.
    It holds across batch sizes of the run axis (tested), but not across every shape: the
    episodic trial's block means over 2 or 10 blocks of a run came out rounded differently,
    so they use :func:`pairwise_sum` over the last axis.
    """
    x = jnp.asarray(x)
    return jnp.dot(x, jnp.ones(x.shape[-1], x.dtype), precision=lax.Precision.HIGHEST)


def dot3(a, b):
    """``a . b`` for 3-vectors, in a fixed order."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm3(a):
    return jnp.sqrt(dot3(a, a))


def pairwise_sum(x, axis=None):
    """Sum of all elements of ``x`` (``axis=-1``: over its last axis) as a tree of
    elementwise adds (halves added to halves).

    For long vectors (a network's squared gradient): XLA's reduction emitters and even a
    product with a vector of ones block a long reduction by the batch size around it
    (tests/test_dqn.py::test_runs_are_batch_invariant_and_deterministic caught both). An
    elementwise add has no order to choose, so the tree's order is the same in any batch.

    Four levels of the tree are written as one expression over 16 slices of the input
    (``(s0 + s8) + ...``: the same adds in the same order as four single halvings), so XLA
    fuses them into one pass; one halving per pass was 18x slower on the CPU for the DQN's
    2.2M-element gradient, each level's output read by two slices of the next and so
    written out.

    Over the last axis it is the row sums that must not depend on how many rows there are:
    the episodic trial's blocks of episodes, which a run cut into checkpointed segments
    reduces a few blocks at a time (``fsum``, a product with ones, gave other roundings for 2
    rows than for 10 there).
    """
    x = jnp.asarray(x)
    if axis is None:
        x = x.reshape(-1)
    elif axis not in (-1, x.ndim - 1):
        raise ValueError("pairwise_sum: axis must be None or the last axis")
    k = x.shape[-1]
    size = 1 << max(0, (k - 1).bit_length())
    x = jnp.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, size - k)])
    while x.shape[-1] > 1:
        n = x.shape[-1] >> min(4, x.shape[-1].bit_length() - 1)  # the length after this pass
        parts = [x[..., i:i + n] for i in range(0, x.shape[-1], n)]
        while len(parts) > 1:  # one halving: element i meets element i + len / 2
            half = len(parts) // 2
            parts = [parts[i] + parts[i + half] for i in range(half)]
        x = parts[0]
    return x[..., 0]
