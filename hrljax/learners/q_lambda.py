"""Watkins' Q(lambda) with accumulating traces (CQ paper Sec. 2 and Fig. 3).

The update of Fig. 3, for a step ``(s, a, r, s')`` whose next action ``a'`` has already
been chosen epsilon-greedily in ``s'``:

    a*    <- argmax_b Q(s', b)          (a* = a' when a' ties for the maximum)
    delta <- r + gamma Q(s', a*) - Q(s, a)                          (Eq. 3's target)
    e(s, a) <- e(s, a) + 1                                      (accumulating trace)
    Q     <- Q + alpha delta e                              (for all state-action pairs)
    e     <- gamma lambda e   if a' = a*,   else 0             (Watkins' cut on exploring)

with ``Q(s', .) = 0`` when ``s'`` is terminal (the bag emptied). An episode that hits the
action horizon bootstraps like any other step (the horizon is a time limit, not a state
of the task). Traces start at zero every episode: Fig. 3 initialises e = 0 once, before
its episode loop, but a trace carried over would credit the last episode's pairs with the
next one's rewards across the terminal state that ended it, so we read it per episode (as
does the NumPy reference). Exploration is the paper's footnote 5 epsilon-greedy (a
non-best action with probability epsilon), with epsilon = 0.1 for all but the last
``greedy_last`` = 5 episodes, which are greedy (Sec. 4.4).

Representation. ``e`` is held as a fixed-capacity set of (state-action, weight) slots
rather than a dense |S|x|A| table: a visited pair adds 1 to its slot or takes the
lightest slot, all weights decay by ``gamma lambda`` and the cut zeroes them. Each step
then touches ``K`` entries of Q instead of all of them, which is what lets 10^6 runs fit
through one GPU (see ``docs/benchmarks.md``). It is exact while no live slot is evicted;
``trace_capacity = 0`` (auto) sizes ``K`` from the largest ``gamma * lambda`` in the
grid so that any weight evicted is below 1e-7 of a fresh visit, i.e. below float32
resolution, and never above the number of state-action pairs. The NumPy reference in
:mod:`hrljax.reference.q_lambda_numpy` keeps the dense table and the tests compare the
two step by step.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Float, Int, Prob, Schema
from hrljax.core.types import EnvSpec, Learner, Transition
from hrljax.learners.tabular import best_actions, epsilon_greedy, masked_max

TRACE_TOL = 1e-7  # weight below which an evicted trace entry is negligible (float32)
MAX_AUTO_CAPACITY = 256


@struct.dataclass
class QLambdaState:
    q: jax.Array  # f32[S, A]
    trace_sa: jax.Array  # i32[K] flat index s * A + a of each trace slot
    trace_w: jax.Array  # f32[K] eligibility of each slot (0: empty)
    epsilon: jax.Array  # f32, this episode's exploration rate


def q_lambda_schema() -> Schema:
    src = "CQ paper Sec. 4.4"
    return Schema((
        Float("alpha", 0.05, lo=0.0, hi=1.0, lo_open=True, source=src, doc="learning rate"),
        Prob("gamma", 0.9, source=src, doc="discount rate"),
        Prob("lambda", 0.5, source=src, doc="eligibility trace decay"),
        Prob("epsilon", 0.1, source=src, doc="exploration rate of epsilon-greedy (footnote 5)"),
        Int("greedy_last", 5, lo=0, source=src,
            doc="number of final episodes run greedily (epsilon = 0): the paper's 46-50"),
        Float("q_init", 0.0, source="CQ paper Fig. 3", doc="initial value of every Q(s, a)"),
        Int("trace_capacity", 0, lo=0, hi=100_000, static=True, source="numerics",
            doc="slots of the sparse eligibility trace; 0 sizes it from gamma*lambda (exact to float32)"),
    ))


def auto_trace_capacity(max_decay: float) -> int:
    """Slots needed so that an evicted weight is below ``TRACE_TOL``."""
    if max_decay <= 0.0:
        return 4
    if max_decay >= 1.0:
        return MAX_AUTO_CAPACITY
    return max(4, min(MAX_AUTO_CAPACITY, math.ceil(math.log(TRACE_TOL) / math.log(max_decay)) + 1))


@register
class QLambda(Learner):
    """Watkins' Q(lambda) (see module docstring)."""

    name = "q_lambda"
    schema = q_lambda_schema()
    summary = "Watkins Q(lambda), accumulating traces, epsilon-greedy (CQ paper Fig. 3)"

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        if static.get("trace_capacity", 0) == 0:
            decay = max(dynamic_values["gamma"]) * max(dynamic_values["lambda"])
            static = dict(static, trace_capacity=auto_trace_capacity(decay))
        return static

    @classmethod
    def cell_notes(cls, settings):
        episodes, greedy = settings.get("trial.episodes"), settings["learner.greedy_last"]
        if episodes is not None and greedy >= episodes > 0 and settings["learner.epsilon"] > 0:
            return [f"learner.greedy_last = {greedy} covers all trial.episodes = {episodes}: every episode is "
                    "greedy (epsilon 0), nothing explores"]
        return []

    def capacity(self, spec: EnvSpec) -> int:
        k = int(self.static["trace_capacity"]) or MAX_AUTO_CAPACITY
        return min(k, spec.num_states * spec.num_actions)

    def init(self, key, spec: EnvSpec, hp) -> QLambdaState:
        del key
        k = self.capacity(spec)
        return QLambdaState(
            q=jnp.full((spec.num_states, spec.num_actions), hp["q_init"], jnp.float32),
            trace_sa=jnp.zeros(k, jnp.int32),
            trace_w=jnp.zeros(k, jnp.float32),
            epsilon=jnp.asarray(hp["epsilon"], jnp.float32),
        )

    def begin_episode(self, key, ls: QLambdaState, ctx, hp):
        greedy = ctx.index >= ctx.total - hp["greedy_last"]
        return ls.replace(
            trace_w=jnp.zeros_like(ls.trace_w),
            epsilon=jnp.where(greedy, 0.0, hp["epsilon"]).astype(jnp.float32),
        )

    def act(self, key, ls: QLambdaState, obs, mask, hp):
        return epsilon_greedy(key, ls.q[obs], mask, ls.epsilon, explore_among="non_best")

    def greedy(self, ls: QLambdaState, obs, mask):
        """The first of the best legal actions (a deterministic reading of the policy)."""
        return jnp.argmax(best_actions(ls.q[obs], mask)).astype(jnp.int32)

    def update(self, ls: QLambdaState, tr: Transition, hp) -> QLambdaState:
        """One step of Fig. 3; a no-op when ``tr.valid`` is False."""
        num_actions = ls.q.shape[1]
        bootstrap = jnp.where(tr.terminal, 0.0, masked_max(ls.q[tr.next_obs], tr.next_mask))
        delta = tr.reward + hp["gamma"] * bootstrap - ls.q[tr.obs, tr.action]  # CQ Eq. 3's error (knot Eq. 1)
        # e(s, a) <- e(s, a) + 1: the pair's live slot, or the lightest (empty) one
        sa = tr.obs * num_actions + tr.action
        live = (ls.trace_sa == sa) & (ls.trace_w > 0.0)
        found = jnp.any(live)
        slot = jnp.where(found, jnp.argmax(live), jnp.argmin(ls.trace_w))
        w = ls.trace_w.at[slot].set(jnp.where(found, ls.trace_w[slot], 0.0) + 1.0)
        idx = ls.trace_sa.at[slot].set(sa)
        # Q <- Q + alpha delta e over every pair with a non-zero trace
        step = jnp.where(tr.valid, hp["alpha"] * delta, 0.0)
        q = ls.q.reshape(-1).at[idx].add(step * w).reshape(ls.q.shape)
        # e <- gamma lambda e if a' is greedy, else 0 (Watkins' cut)
        w = jnp.where(tr.next_greedy, hp["gamma"] * hp["lambda"] * w, 0.0)
        return ls.replace(
            q=q,
            trace_sa=jnp.where(tr.valid, idx, ls.trace_sa),
            trace_w=jnp.where(tr.valid, w, ls.trace_w),
        )
