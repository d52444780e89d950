"""Random keys: the one place where runs get their randomness (DESIGN.md property 2).

A run's key depends only on (experiment seed, cell identity, replicate), never on where
the run sits in a batch, a chunk or a device, so run *i* gives the same numbers alone
or among 10^6 others. Inside a run, every consumer draws from its own named stream,
folded in from the episode key, so that adding a draw in one component never shifts
another's numbers, and two learners given the same run key (a paired comparison, see
``pair_over`` in the experiment spec) see the same environment noise episode by
episode.

Known overlaps (kept: removing them changes every result). ``stream(key, S)`` and
``episode_key(key, e)`` are both ``fold_in``, so ``stream(run_key, INIT)`` is the key of
episode 4; and under JAX's partitionable Threefry ``split(k, n)[i]`` is ``fold_in(k, i)``,
so a component that splits its key into n parts gets the keys ``step_key`` gives steps
0..n-1. Draws of other kinds or shapes from one key are other numbers, though not
independent ones; the one place a review (2026-12-18) found where the same draw was made
twice, the table-balancing camera (a move's image and the reset image), is gone since
2026-12-19: the trials give ``env.step`` :func:`env_step_key`, off a :func:`tagged` branch;
a new draw should use :func:`tagged` too where it could meet another.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

import jax
import numpy as np

# Stream ids inside an episode. Fixed numbers: changing one changes every result.
ENV = 0
LEARNER = 1
ADVISOR = 2
EVAL = 3
INIT = 4
EPISODE_END = 5  # a learner's end_episode, so that it never redraws what the advisor drew


def _hash31(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little") & 0x7FFFFFFF


def cell_hash(settings: Mapping[str, Any]) -> int:
    """A stable 31-bit identity of a cell from its settings (order-independent)."""
    return _hash31(json.dumps({k: settings[k] for k in sorted(settings)}, sort_keys=True, default=repr))


def run_key(seed, key_id, replicate) -> jax.Array:
    """The key of one run: ``fold_in(fold_in(key(seed), key_id), replicate)`` (traceable)."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.key(seed), key_id), replicate)


def run_keys(seed: int, key_ids: np.ndarray, replicates: np.ndarray) -> jax.Array:
    """Keys of many runs at once (for notebooks and tests; the runner calls ``run_key``)."""
    n = len(replicates)
    seeds = np.full(n, seed, np.uint32)
    return jax.jit(jax.vmap(run_key))(seeds, np.asarray(key_ids, np.uint32), np.asarray(replicates, np.uint32))


def episode_key(run_key: jax.Array, episode: jax.Array) -> jax.Array:
    return jax.random.fold_in(run_key, episode)


def stream(key: jax.Array, stream_id: int) -> jax.Array:
    """The named sub-stream ``stream_id`` (ENV, LEARNER, ...) of ``key``."""
    return jax.random.fold_in(key, stream_id)


def step_key(key: jax.Array, step: jax.Array) -> jax.Array:
    return jax.random.fold_in(key, step)


def env_step_key(env_key: jax.Array, step: jax.Array) -> jax.Array:
    """The key of an episode's ``env.step`` number ``step``: a step of a :func:`tagged`
    branch of the episode's ENV key, not of that key itself, which ``env.reset`` gets and
    may split (``split(env_key, n)[t]`` is ``step_key(env_key, t)``: the table's camera drew
    move 3's image with the reset image's draws until 2026-12-19). Only envs whose steps draw
    (the table) see the difference; the others ``del`` their step key."""
    return step_key(tagged(env_key, "env.step"), step)


def tagged(key: jax.Array, tag: str) -> jax.Array:
    """A sub-key of ``key`` named by ``tag``: ``fold_in`` with a large number hashed from it
    (at least 2^30), which no ``split(key, n)`` or small-integer fold (a stream, an episode,
    a step) of the same keys gives (module docstring: those overlap)."""
    return jax.random.fold_in(key, _hash31(tag) | 0x40000000)
