"""Shared by the MINT trial tests: many cells x seeds of one task through ONE vmapped program."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrljax.advisors.oracle import Oracle
from hrljax.core import keys
from hrljax.learners.mint import Mint
from hrljax.trials.mint import MintTrial


def leaves(component, **over):
    return component.schema.leaves(**over)


class Runs:
    """``seeds`` replicates of every cell ``(learner settings, advisor settings)``."""

    def __init__(self, env, cells, episodes, seeds, n_eval=0):
        self.env, self.learner, self.advisor = env, Mint(), Oracle()
        self.trial = MintTrial({"episodes": episodes, "n_eval": n_eval}).make(env, self.learner, self.advisor)
        self.rows = [{"env": leaves(env), "learner": leaves(self.learner, **lo),
                      "advisor": leaves(self.advisor, **ao), "trial": {}} for lo, ao in cells]
        cell_ids = np.repeat(np.arange(len(cells)), seeds)
        self.keys = keys.run_keys(0, cell_ids, np.tile(np.arange(seeds), len(cells)))
        stacked = jax.tree.map(lambda *x: jnp.stack(x), *[self.rows[c] for c in cell_ids])
        out = jax.jit(jax.vmap(self.trial))(self.keys, stacked)
        self.out = {k: np.asarray(v).reshape(len(cells), seeds, -1) for k, v in out.items()}
        self.seeds = seeds

    def __getitem__(self, cell):
        return {k: v[cell] for k, v in self.out.items()}


def first_episode(curve, level):
    """1-based episode at which ``curve`` first reaches ``level`` (inf if never)."""
    hits = np.flatnonzero(curve >= level - 1e-4)
    return hits[0] + 1 if len(hits) else np.inf
