"""MINT-RL: multi-channel interactive RL with self-confidence (Koert et al., Alg. 1).

The robot keeps two tables over (s, a): the RL module's Q (tabular Q-learning,
:mod:`hrljax.learners.q_learning`, Alg. 2, used here as is) and the human advice module
A (Alg. 3), plus a self-confidence beta. Per step (the ``mint`` trial runs the loop):

* **Shared control** (Sec. 3.4, Eq. 7, Alg. 4) proposes a_pi. With probability
  ``1 - beta``, and only if A is not indifferent among the available actions, the robot
  follows A: among ``argmax_a A(s, a)`` it explores uniformly with probability
  ``epsilon(s) = 1/sqrt(nu(s))`` and otherwise takes a Q-best one (lines 4-14; a single
  A-best action is taken outright). Otherwise epsilon-greedy on Q over all available
  actions (lines 16-21). An indifferent A (all zero at first) leaves plain Q-learning:
  the Q branch reads the same uniforms as :class:`~hrljax.learners.q_learning.QLearning`
  (one draw, :func:`~hrljax.learners.q_learning.act_uniforms`), so that a MINT learner
  with no human input *is* Q-learning, draw for draw.
* **Arbitration** (Alg. 1 lines 9-23, Eq. 1): no advice executes a_pi; a rejection
  (a_h = -1) executes nothing this step (the robot "in the next step might propose
  another action according to its updated policy", Sec. 3.1.1); a suggestion a_h is
  executed unless it is not optimal under Q (a_h not among the Q-best available
  actions), in which case with probability beta the robot questions it (line 15,
  ``robot_rejections``) and, if the human accepts, executes a_pi instead. A suggestion
  equal to the robot's own proposal (the human endorsing an explored or advised a_pi) is
  not questioned: the robot would be questioning its own action, which Sec. 3.5's "question
  an action suggested by the human if it contradicts the robot's learned Q-function" does
  not mean. Either way a_pi is executed, so this changes only the questioning counts.
* **Learning**: Q from ``(s, a, r, s')`` with ``r = r_mdp + eta r_sg`` (Eq. 6, Alg. 1
  line 25); A by Alg. 3: ``A(s, a_pi) -= 1`` on a rejection, ``A(s, a_h) += 1`` on a
  suggestion (whether or not it was executed), ``A(s, a) += f_h`` for feedback on the
  executed action.
* **Self-confidence** (Sec. 3.6.4, Alg. 5) after every episode i (0-based as Alg. 1
  line 3 counts): if ``i > I_min``, ``beta <- min(beta + delta, 1)``. With the paper's
  delta = 0.2 and I_min = 7 the first questioning can happen in the 10th episode
  (the paper: "usually, these suggestions started around episode 10"). The kitchen runs
  of the paper do not use it (Sec. 4.1): set ``beta_increase = 0``.

Readings of the paper, with reasons:

* Alg. 1 as printed has ``a = a_pi`` on line 21, the branch where a sub-optimal
  suggestion is *not* questioned. Read literally, a robot with beta = 0 would ignore every
  suggestion that is not already Q-optimal, contradicting Sec. 3.5 ("with beta = 0 ... it
  will follow all suggestions given by the human"). We read line 21 as ``a = a_h``.
* A rejected proposal is not a new visit: the robot has not left s, no sample is
  learned, so nu(s) (and with it alpha and epsilon) is unchanged; the step does count
  against the episode's horizon (Eq. 1: nothing is executed "in the next step").
* When the human accepts the robot's questioning, Alg. 1 line 17 executes a_pi, the
  robot's own proposal, while Sec. 3.5 has the human "follow an alternative suggestion
  based on the robot's Q-function" and Sec. 4.2's dialogue says "I think it is better to do
  <ACTIONS-ACCORDING-TO-Q-FUNCTION>". The two differ when a_pi came from A (probability
  1 - beta) or from exploration (epsilon = 1/sqrt(nu)): then the robot questions a
  suggestion for not being Q-optimal and does something that is not Q-optimal either (in
  sorting with random box advice, 14 % of the accepted questionings of 40 runs of 60
  episodes).
  ``questioned_action = "proposal"`` (the default) is line 17; ``"q_greedy"`` executes a
  Q-best available action instead (uniform among ties).
* Alg. 4 line 4 reads ``p1 <= 1 - beta``; we use ``<`` so that beta = 1 never follows A
  (the two differ only on a draw of exactly 1 - beta).
* A and its arg-max run over the available actions only (an unavailable action is never
  proposed).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Choice, Float, Int, Prob, Schema, merge_schemas
from hrljax.core.teacher import REJECT
from hrljax.core.types import EnvSpec, Learner, MetricSpec, Transition
from hrljax.learners import draws
from hrljax.learners.q_learning import QLearning, QLearningState, act_uniforms, q_learning_schema, visit_epsilon
from hrljax.learners.tabular import best_actions


@struct.dataclass
class MintState:
    rl: QLearningState  # Q and nu (Alg. 1 lines 1-2)
    advice: jax.Array  # f32[S, A]: the human advice module A(s, a) (Alg. 3)
    beta: jax.Array  # f32: self-confidence (Sec. 3.5)


class Resolution(NamedTuple):
    """What the robot does with the human's advice (Alg. 1 lines 9-23)."""

    action: jax.Array  # a, the action to execute (meaningless when not executed)
    executed: jax.Array  # False after a human rejection (Eq. 1: a = empty)
    questioned: jax.Array  # the robot suggested that the human drop a_h (line 15)


QUESTIONED_ACTIONS = ("proposal", "q_greedy")
PROPOSAL, Q_GREEDY = range(len(QUESTIONED_ACTIONS))


def mint_schema() -> Schema:
    return merge_schemas(q_learning_schema(), Schema((
        Float("eta", 10.0, lo=0.0, source="MINT-RL Sec. 4.1.1",
              doc="scale of the human subgoal reward in r = r_mdp + eta r_sg (Eq. 6)"),
        Prob("beta_init", 0.0, source="MINT-RL Alg. 1 line 3", doc="self-confidence at the start"),
        Prob("beta_increase", 0.2, source="MINT-RL Sec. 4.2",
             doc="delta_beta of Alg. 5: added after every episode past the warm-up (0: no self-confidence)"),
        Int("beta_warmup", 7, lo=0, hi=1_000_000, source="MINT-RL Sec. 4.2",
            doc="I_min of Alg. 5: beta grows after episodes with 0-based index > I_min"),
        # keyed=False: the two readings run on the same draws (a paired comparison), and the
        # runs made before the setting existed keep their keys
        Choice("questioned_action", "proposal", QUESTIONED_ACTIONS, keyed=False,
               source="MINT-RL Alg. 1 line 17 (proposal), Secs. 3.5, 4.2 (q_greedy)",
               doc="what runs when the human accepts the robot's questioning: a_pi or a Q-best action"),
    )))


@register
class Mint(Learner):
    """MINT-RL (see module docstring); the ``mint`` trial drives its hooks."""

    name = "mint"
    schema = mint_schema()
    summary = "MINT-RL: Q-learning + human advice module + shared control + self-confidence (Alg. 1)"
    metrics = (MetricSpec("beta", "episode", "self-confidence during the episode (Alg. 5)", "", 0),)

    def __init__(self, static=None):
        super().__init__(static)
        self.rl = QLearning({})

    def init(self, key, spec: EnvSpec, hp) -> MintState:
        return MintState(
            rl=self.rl.init(key, spec, hp),
            advice=jnp.zeros((spec.num_states, spec.num_actions), jnp.float32),
            beta=jnp.asarray(hp["beta_init"], jnp.float32),
        )

    # -- Alg. 4: shared control -----------------------------------------------------
    def _follow_advice(self, u_share, ls: MintState, obs, mask):
        """Eq. 7's condition: a draw below 1 - beta, and A not indifferent; plus a_A."""
        a_best = best_actions(ls.advice[obs], mask)
        indifferent = jnp.all(a_best == mask)
        return (u_share < 1.0 - ls.beta) & ~indifferent, a_best

    def act(self, key, ls: MintState, obs, mask, hp):
        """a_pi by Alg. 4, and whether it is a Q-best action."""
        q_row = ls.rl.q[obs]
        n = q_row.shape[0]
        u = jax.random.uniform(key, (act_uniforms(n),))  # Q-learning's draw; MINT reads its tail
        u_share, u_explore, u_pick = u[1 + n], u[2 + n], u[3 + n:]  # p1, p2, the choice in a_A
        follow, a_best = self._follow_advice(u_share, ls, obs, mask)
        eps = visit_epsilon(ls.rl.visits[obs])  # line 2
        in_a = best_actions(q_row, a_best)  # a_{A,Q}, line 13
        a_adv = draws.pick(u_pick, jnp.where(u_explore < eps, a_best, in_a))  # lines 5-14
        a_rl, _ = draws.epsilon_greedy(u[:1 + n], q_row, mask, eps)  # lines 16-21, exactly as Q-learning
        action = jnp.where(follow, a_adv, a_rl)
        return action, best_actions(q_row, mask)[action]

    def greedy_act(self, key, ls: MintState, obs, mask, hp, use_advice: bool = True):
        """The robot's policy without exploration (evaluation): Alg. 4 with epsilon = 0, so the
        advice the robot has stored in A is followed with probability 1 - beta (the paper's
        "policy learned up to that point", Sec. 4.1.1, read as the whole Alg. 4 policy).
        ``use_advice=False`` is Q alone, the same draws without A (trial ``eval_policy="q"``)."""
        q_row = ls.rl.q[obs]
        n = q_row.shape[0]
        u = jax.random.uniform(key, (act_uniforms(n),))
        follow, a_best = self._follow_advice(u[1 + n], ls, obs, mask)
        a_adv = draws.pick(u[3 + n:], best_actions(q_row, a_best))
        a_rl = draws.pick(u[1:1 + n], best_actions(q_row, mask))  # as Q-learning's greedy_act
        action = jnp.where(follow & use_advice, a_adv, a_rl)
        return action, best_actions(q_row, mask)[action]

    # -- Alg. 1 lines 9-23: what to execute -----------------------------------------
    def resolve(self, key, ls: MintState, obs, mask, a_pi, a_h, accepts, hp) -> Resolution:
        suggested = a_h >= 0
        a_h_safe = jnp.maximum(a_h, 0)
        q_best = best_actions(ls.rl.q[obs], mask)
        q_optimal = q_best[a_h_safe]  # line 12
        endorsed = a_h == a_pi  # the human agrees with the robot's own proposal: nothing to question
        # one draw (draws.py): the questioning, then the Q-best pick (its first element is the
        # scalar draw the questioning used before the pick existed, so the runs keep their numbers)
        u = jax.random.uniform(key, (1 + q_best.shape[0],))
        questioned = suggested & ~endorsed & ~q_optimal & (u[0] < ls.beta)  # lines 13-15
        overridden = questioned & accepts  # lines 16-17
        # line 17 runs a_pi; Secs. 3.5, 4.2 read as a Q-best action (module docstring)
        a_q = draws.pick(u[1:], q_best)
        alternative = jnp.where(hp["questioned_action"] == Q_GREEDY, a_q, a_pi)
        # Eq. 1, the arbitration (Alg. 1 lines 10, 17, 19, 21, 23)
        action = jnp.where(overridden, alternative, jnp.where(suggested, a_h_safe, a_pi))
        return Resolution(action=action.astype(jnp.int32), executed=a_h != REJECT, questioned=questioned)

    # -- learning ---------------------------------------------------------------------
    def shaped_reward(self, r_mdp, r_sg, hp):
        """Eq. 6: r = r_mdp + eta r_sg."""
        return r_mdp + hp["eta"] * r_sg

    def update(self, ls: MintState, tr: Transition, hp) -> MintState:
        """The RL module's update (Alg. 1 line 27, Alg. 2)."""
        return ls.replace(rl=self.rl.update(ls.rl, tr, hp))

    def advise_update(self, ls: MintState, obs, a_pi, a_h, action, feedback, valid) -> MintState:
        """The human advice module's update (Alg. 1 line 28, Alg. 3)."""
        one = jnp.float32(1.0)
        rejected = valid & (a_h == REJECT)
        suggested = valid & (a_h >= 0)
        adv = ls.advice.at[obs, a_pi].add(jnp.where(rejected, -one, 0.0))  # line 4
        adv = adv.at[obs, jnp.maximum(a_h, 0)].add(jnp.where(suggested, one, 0.0))  # line 6
        adv = adv.at[obs, action].add(jnp.where(valid, feedback, 0.0).astype(jnp.float32))  # line 7
        return ls.replace(advice=adv)

    def end_episode(self, key, ls: MintState, ctx, episode_metrics, hp):
        """Alg. 5 (Alg. 1 line 33) after episode ``ctx.index``."""
        grown = jnp.minimum(ls.beta + hp["beta_increase"], 1.0)
        beta = jnp.where(ctx.index > hp["beta_warmup"], grown, ls.beta)
        return ls.replace(beta=beta.astype(jnp.float32)), {"beta": ls.beta}
