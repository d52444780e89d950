"""Tabular Q-learning with visit-count rates, the RL module of MINT-RL (Sec. 3.6.1, Alg. 2).

For a sample ``(s, a, r, s')`` (Eq. 8, Alg. 2):

    nu(s)   <- nu(s) + 1                                        (Alg. 1 line 5)
    alpha   =  1 / nu(s)                                          (Alg. 2 line 3)
    Q(s, a) <- Q(s, a) + alpha (r + gamma max_a' Q(s', a') - Q(s, a))    (Alg. 2 line 4)

and actions are epsilon-greedy with ``epsilon(s) = 1 / sqrt(nu(s))`` (Sec. 3.6.3),
exploring uniformly over *all* available actions (Alg. 4 lines 16-21), ties between best
actions broken uniformly. Q and nu start at zero (Alg. 1 lines 1-2).

Readings and choices:

* Visits. Alg. 1 counts a visit to s (line 5) just before choosing the action in s
  and updates with that count. Under the learner contract ``act`` must not change
  state, so ``act`` uses ``nu(s) + 1`` (the count the visit is about to make) and
  ``update`` makes the increment; in the ``mint`` trial, which acts in s, learns from the
  step and only then acts in s', this is exactly Alg. 1. (The ``episodic`` trial chooses
  the next action before learning from the step, SARSA-style; that differs from Alg. 1
  only after a step that leaves the state unchanged: there the next action sees the count
  and the Q row before this step's update, so epsilon is one visit late and Q one update
  behind.)
  An update with ``valid = False`` changes nothing, the count included.
* ``max_a' Q(s', a')`` runs over the actions available in s' (``next_mask``): an
  unavailable action keeps its initial 0 and would otherwise lift every state whose real
  actions are all bad.
* Terminal steps do not bootstrap (Q of an ended episode is 0). Alg. 2 writes the target
  without a terminal case, which is the same thing only if an ended episode's state is
  never acted from; in the kitchen a spill leaves a state that is also an ordinary one,
  so the case must be explicit. A time-limit ending (``truncated``) bootstraps: the
  limit is not a state of the task.
* gamma: the paper does not state it. 0.9 (a common textbook value) keeps the +100 of
  the kitchen visible across its 30-step horizon (0.9^29 = 0.05); with rewards only at
  the end of an episode any gamma < 1 gives the same greedy policy (shortest paths).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Float, Prob, Schema
from hrljax.core.types import EnvSpec, Learner, Transition
from hrljax.learners import draws
from hrljax.learners.tabular import best_actions, masked_max


@struct.dataclass
class QLearningState:
    q: jax.Array  # f32[S, A]
    visits: jax.Array  # i32[S]: nu(s), samples learned from in s


def q_learning_schema() -> Schema:
    return Schema((
        Prob("gamma", 0.9, source="assumption",
             doc="discount factor of Eq. 8 (the paper gives none; see module docstring)"),
        Float("q_init", 0.0, source="MINT-RL Alg. 1 line 1", doc="initial value of every Q(s, a)"),
    ))


def act_uniforms(num_actions: int) -> int:
    """Uniforms drawn for one action choice: ``1 + A`` for the epsilon-greedy choice
    (read first), then ``2 + A`` that this learner leaves to a learner built on it
    (MINT-RL's shared control, :mod:`hrljax.learners.mint`). One draw for both keeps
    compile time down (see :mod:`hrljax.learners.draws`) and makes a MINT learner with
    no human input draw exactly what Q-learning draws."""
    return 3 + 2 * num_actions


def visit_epsilon(visits_s):
    """epsilon(s) = 1 / sqrt(nu(s)) for the visit about to be made (Sec. 3.6.3)."""
    return jax.lax.rsqrt((visits_s + 1).astype(jnp.float32))


@register
class QLearning(Learner):
    """Tabular Q-learning of MINT-RL Alg. 2 (see module docstring)."""

    name = "q_learning"
    schema = q_learning_schema()
    summary = "tabular Q-learning, alpha = 1/visits(s), epsilon = 1/sqrt(visits(s)) (MINT-RL Alg. 2)"

    def init(self, key, spec: EnvSpec, hp) -> QLearningState:
        del key
        return QLearningState(
            q=jnp.full((spec.num_states, spec.num_actions), hp["q_init"], jnp.float32),
            visits=jnp.zeros(spec.num_states, jnp.int32),
        )

    def act(self, key, ls: QLearningState, obs, mask, hp):
        """epsilon-greedy over all available actions (Alg. 4 lines 16-21)."""
        u = jax.random.uniform(key, (act_uniforms(mask.shape[0]),))
        return draws.epsilon_greedy(u, ls.q[obs], mask, visit_epsilon(ls.visits[obs]))

    def greedy_act(self, key, ls: QLearningState, obs, mask, hp, use_advice: bool = True):
        """The greedy policy (evaluation): a best available action, ties uniformly
        (``use_advice`` is accepted for the MINT trial's sake: there is no advice here)."""
        u = jax.random.uniform(key, (act_uniforms(mask.shape[0]),))  # the same draw as ``act``
        best = best_actions(ls.q[obs], mask)
        return draws.pick(u[1:1 + mask.shape[0]], best), jnp.bool_(True)

    def update(self, ls: QLearningState, tr: Transition, hp) -> QLearningState:
        """Alg. 2 for one sample; a no-op when ``tr.valid`` is False."""
        visits_s = ls.visits[tr.obs] + 1  # Alg. 1 line 5
        alpha = 1.0 / visits_s.astype(jnp.float32)  # Alg. 2 line 3
        bootstrap = jnp.where(tr.terminal, 0.0, masked_max(ls.q[tr.next_obs], tr.next_mask))
        q_sa = ls.q[tr.obs, tr.action]
        new_q = q_sa + alpha * (tr.reward + hp["gamma"] * bootstrap - q_sa)  # Alg. 2 line 4 (Eq. 8)
        return QLearningState(
            q=ls.q.at[tr.obs, tr.action].set(jnp.where(tr.valid, new_q, q_sa)),
            visits=ls.visits.at[tr.obs].set(jnp.where(tr.valid, visits_s, visits_s - 1)),
        )
