"""Simulated humans for MINT-RL: one parametrised family over every input channel (Sec. 3.1, 4.1.1, 4.2.1).

The human sees what the task's :class:`~hrljax.core.teacher.TeacherView` says a person
would know (the kitchen's human knows the recipe; the sorting task's human knows how
sorting goes but not the hidden weight) and acts through these channels, each switched
and shaped by dynamic settings, so any of them can be a grid axis of one program:

* **Suggestion** (Sec. 3.1.1; Fig. 3B: p = 1.0 and 0.2). With probability ``p_suggest``
  the human suggests an action. Where they know the answer: if the robot's proposal is
  among the actions they consider best they endorse it (a_h = a_pi: a person does not
  overrule a proposal they agree with), otherwise they suggest one of their best actions
  uniformly. Where they are unsure (sorting: which box) ``unsure_input`` decides:
  ``"skip"`` says nothing, ``"random"`` picks uniformly among the options ("we simulate
  this by random input on which box to choose", Sec. 4.2.1), ``"hypothesis"`` follows
  the human's own model (sorting: the colour).
* **Rejection of disastrous actions** (Sec. 3.1.1, Fig. 3B "rejection"). When no
  suggestion is given and the proposal is one the human recognises as a disaster
  (kitchen: pouring away from the bowl or pouring a wrong ingredient; sorting: dropping
  away from the boxes) it is rejected with probability ``p_reject``.
* **Feedback** (Sec. 3.1.2, Eq. 2; Fig. 3C, Fig. 9A). With probability ``p_feedback``,
  after an action: +1 if the human considers it best, -1 otherwise. Where unsure, on
  one of the options, ``unsure_input`` again: 0 ("I don't know"), a fair coin of +-1, or
  +1 exactly when the action agrees with the hypothesis. "Useful structural feedback"
  of Fig. 9A is ``unsure_input = "skip"``; the "random box input" of Fig. 9B/C is
  ``"random"``.
* **Subgoals** (Sec. 3.1.3, Eqs. 3-4). With ``subgoals`` on, the human defines the
  task's nameable partial states as subgoals (kitchen: "a recipe ingredient is in the
  bowl", Sec. 4.1.1); r_sg is the number of them the step *enters* (a flag false before
  and true after). Eq. 3 literally rewards being in the subgoal state; the paper's
  simulated human rewards "whenever one of the ingredients ... is added to the bowl
  such that the state of the bowl changes", and a per-step reward for *being* there
  would pay the robot for idling with one ingredient poured, so we reward the change.
  The scale eta belongs to the learner (Eq. 6).
* **State modification** (Sec. 3.1.4, Eq. 5): with probability ``p_undo`` after an
  action the human considers worse than best (and which did not end the episode) they
  undo it, setting the next state back to the one before ("to undo the effects of an
  action, to let the robot experience the same situation again"). The paper defines
  the channel but does not simulate it; this is our simplest faithful model of it.
* **Acceptance of the robot's questioning** (Alg. 1 line 16): with probability
  ``p_accept``; 1 by default, as the paper's simulations assume ("we assume the human
  accepts all rejections of action advice", Sec. 4.2.1).

Teacher irrationalities of B-Pref (Lee et al., 2021), mapped to these channels:

* *Mistake* (a label flipped with a fixed probability): ``suggest_accuracy`` (with
  probability 1 - accuracy a suggestion is a uniformly random available action the human
  does not consider best) and ``feedback_accuracy`` (the sign is flipped).
* *Stochastic / noisy* (Boltzmann-rational choice): ``temperature`` > 0 makes the
  suggestion a softmax draw over the human's advantages (in steps) of the available
  actions, ``P(a) ~ exp(advantage(a) / temperature)``; 0 is the perfect teacher. It
  applies to suggestions, the one channel that is a choice among options; feedback's
  counterpart is the mistake rate.
* *Myopic* (recent steps weigh more): ``myopic`` judges feedback by the step's
  immediate visible outcome only, the sign of r_mdp + r_sg (0 when nothing visible
  happened), the limit of myopia for one-step feedback. Such a human is right about the
  sorting drop (its outcome is seen) and silent on every preparatory move.
* *Skip* (no answer where the teacher cannot judge): ``unsure_input = "skip"``.
* *Equal* (near-ties declared equal): ``equal_margin`` (steps): actions within this
  margin of the best count as best for suggestion, feedback and undo.

Keys: the trial passes one key per step and moment (``keys.ADVISOR`` stream); each
moment makes ONE draw of uniforms and every channel reads its own slots of it
(:mod:`hrljax.learners.draws`), so switching one channel on does not move the draws of
another.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hrljax.core.registry import register
from hrljax.core.settings import Bool, Choice, Float, Prob, Schema
from hrljax.core.teacher import NO_ADVICE, REJECT, Advice, AfterAction, BeforeAction, Response
from hrljax.core.types import MINT_ANSWERS, Advisor
from hrljax.learners import draws

UNSURE_INPUTS = ("skip", "random", "hypothesis")


def oracle_schema() -> Schema:
    src = "MINT-RL Sec. 4.1.1"
    bpref = "B-Pref (Lee et al. 2021)"
    return Schema((
        Prob("p_suggest", 0.0, source=src, doc="probability of a suggestion in a step (Fig. 3B: 1.0, 0.2)"),
        Prob("suggest_accuracy", 1.0, source=bpref + " mistake",
             doc="probability that a suggestion is the human's best guess, else a random worse action"),
        Prob("p_reject", 0.0, source=src, doc="probability of rejecting a proposal recognised as disastrous"),
        Prob("p_feedback", 0.0, source="MINT-RL Sec. 4.1.1, Fig. 3C",
             doc="probability of feedback after an action"),
        Prob("feedback_accuracy", 1.0, source=bpref + " mistake", doc="probability that feedback is not flipped"),
        Choice("unsure_input", "skip", UNSURE_INPUTS, source="MINT-RL Sec. 4.2.1",
               doc="what the human says where they cannot know the answer (sorting: the box): "
                   "nothing, a random option, or their own hypothesis (colour)"),
        Bool("subgoals", False, source="MINT-RL Sec. 4.1.1, Eqs. 3-4",
             doc="the human defines the task's subgoals (kitchen: recipe ingredients in the bowl)"),
        Prob("p_undo", 0.0, source="MINT-RL Sec. 3.1.4, Eq. 5 (model: assumption)",
             doc="probability of undoing an action the human considers worse than best"),
        Prob("p_accept", 1.0, source="MINT-RL Sec. 4.2.1",
             doc="probability of accepting the robot's questioning of a suggestion"),
        Float("temperature", 0.0, lo=0.0, source=bpref + " stochastic",
              doc="Boltzmann temperature of suggestions over advantages in steps (0: perfect)"),
        Float("equal_margin", 0.0, lo=0.0, source=bpref + " equal",
              doc="actions within this many steps of the best count as best"),
        Bool("myopic", False, source=bpref + " myopic",
             doc="feedback by the step's immediate outcome only (sign of r_mdp + r_sg)"),
    ))


def _by_unsure_input(ap, values):
    """``values[ap["unsure_input"]]`` for a dynamic choice (skip, random, hypothesis)."""
    u = ap["unsure_input"]
    return jnp.where(u == 0, values[0], jnp.where(u == 1, values[1], values[2]))


@register
class Oracle(Advisor):
    """The MINT-RL simulated human (see module docstring); stateless."""

    name = "oracle"
    answers = MINT_ANSWERS
    schema = oracle_schema()
    summary = "simulated human over MINT-RL's channels, with B-Pref irrationalities"

    @classmethod
    def cell_notes(cls, settings):
        """unsure_input changed for an environment whose human is never unsure: no effect."""
        from hrljax.core.registry import lookup

        env = settings.get("env.name")
        if env and not lookup("env", env).teacher_can_be_unsure and (
                settings.get("advisor.unsure_input", cls.schema["unsure_input"].default)
                != cls.schema["unsure_input"].default):
            return [f"advisor.unsure_input matters only where the human can be unsure, and env {env}'s never is "
                    "(it knows the task): the cells that change it run as if it were left as it is"]
        return []

    def advise(self, key, astate, context, ap):
        """The contract's entry: a :class:`BeforeAction` gets an :class:`Advice`, an
        :class:`AfterAction` a :class:`Response`."""
        if isinstance(context, BeforeAction):
            return self.before_action(key, context, ap), astate
        if isinstance(context, AfterAction):
            return self.after_action(key, context, ap), astate
        raise TypeError(f"the oracle answers BeforeAction or AfterAction, not {type(context).__name__}")

    def best(self, view, mask, ap):
        """The actions the human considers best (within ``equal_margin``)."""
        return mask & (view.advantage >= -ap["equal_margin"])

    def before_action(self, key, ctx: BeforeAction, ap) -> Advice:
        view, mask, a_pi = ctx.view, ctx.mask, ctx.proposal
        n = mask.shape[0]
        u = jax.random.uniform(key, (4 + 4 * n,))  # one draw for every choice of this moment
        u_gate, u_true, u_reject, u_accept = u[0], u[1], u[2], u[3]
        u_best, u_noise, u_wrong, u_unsure = (u[4 + i * n: 4 + (i + 1) * n] for i in range(4))
        best = self.best(view, mask, ap)
        # where the human knows: endorse a best proposal, else a best action (perfect) ...
        perfect = jnp.where(best[a_pi], a_pi, draws.pick(u_best, best, a_pi))
        # ... or a Boltzmann draw over the advantages (B-Pref stochastic)
        logits = jnp.where(mask, view.advantage / jnp.maximum(ap["temperature"], 1e-6), -jnp.inf)
        intended = jnp.where(ap["temperature"] > 0.0, draws.boltzmann(u_noise, logits), perfect)
        wrong = draws.pick(u_wrong, mask & ~best, intended)  # B-Pref mistake
        known = jnp.where(u_true < ap["suggest_accuracy"], intended, wrong)
        # where unsure (Sec. 4.2.1): nothing, a random option, or the hypothesis
        unsure = _by_unsure_input(ap, (
            jnp.int32(NO_ADVICE),
            draws.pick(u_unsure, view.options & mask, NO_ADVICE),
            draws.pick(u_unsure, view.hypothesis & mask, NO_ADVICE),
        ))
        suggestion = jnp.where(view.unsure, unsure, known)
        a_h = jnp.where(u_gate < ap["p_suggest"], suggestion, NO_ADVICE)
        rejects = (a_h == NO_ADVICE) & view.disaster[a_pi] & (u_reject < ap["p_reject"])
        a_h = jnp.where(rejects, REJECT, a_h)
        return Advice(action=a_h.astype(jnp.int32), accepts=u_accept < ap["p_accept"])

    def after_action(self, key, ctx: AfterAction, ap) -> Response:
        """The human's feedback on the action just taken (Eq. 2) and their undoing of it (Eq. 5)."""
        u_gate, u_flip, u_coin, u_undo = jax.random.uniform(key, (4,))
        view, a = ctx.view, ctx.action
        is_best = view.advantage[a] >= -ap["equal_margin"]
        informed = jnp.where(is_best, 1.0, -1.0)
        outcome = jnp.sign(ctx.reward + ctx.subgoal_reward)
        intended = jnp.where(ap["myopic"], outcome, informed)
        judged = jnp.where(u_flip < ap["feedback_accuracy"], intended, -intended)
        in_doubt = view.unsure & view.options[a]
        unsure = _by_unsure_input(ap, (
            jnp.float32(0.0),
            jnp.where(u_coin < 0.5, 1.0, -1.0),
            jnp.where(view.hypothesis[a], 1.0, -1.0),
        ))
        feedback = jnp.where(in_doubt & ~ap["myopic"], unsure, judged)
        feedback = jnp.where(u_gate < ap["p_feedback"], feedback, 0.0)
        undo = ~ctx.terminal & ~is_best & ~in_doubt & (u_undo < ap["p_undo"])  # Eq. 5's state modification
        new_state = jnp.where(undo, ctx.obs, -1)
        return Response(feedback=feedback.astype(jnp.float32), new_state=new_state.astype(jnp.int32))

    def subgoal_reward(self, flags_before, flags_after, ap):
        """r_sg of Eqs. 3-4: the number of defined subgoals this step entered."""
        entered = jnp.sum(flags_after & ~flags_before).astype(jnp.float32)
        return jnp.where(ap["subgoals"], entered, 0.0)
