"""What a simulated human sees of a task, and the messages of one interactive step.

MINT-RL (Fig. 1, Alg. 1) lets a human act on a learner through several channels: advice
on the robot's proposed action (suggest another one, or reject it), feedback after an
action, subgoal rewards, and changes to the state of the world. A simulated human needs
to know what a person watching the task would know, no more: which actions look right,
which look disastrous, where the person cannot tell, and what their own (possibly wrong)
idea of the task says. An environment that can be taught this way ("teachable") offers

    env.teacher_view(state, params) -> TeacherView      # what the human believes, now
    env.subgoal_flags(state, params) -> bool[K]         # partial states a human may name (Eq. 3)
    env.set_state(state, index, params) -> state        # the human puts the world in ``index`` (Eq. 5)

and an advisor answers the two moments of a step (``advisor.advise`` with a
:class:`BeforeAction` or an :class:`AfterAction` context). Keeping the view in the
environment and the behaviour in the advisor lets one parametrised simulated human
serve every task, and lets a task say honestly what its human cannot know (the hidden
weight of the sorting task).

Advice codes follow Eq. 1: an action index ``>= 0`` is a suggestion, ``REJECT`` (-1) is
"do not do this", ``NO_ADVICE`` (-2) stands for the paper's empty advice.
"""

from __future__ import annotations

from typing import NamedTuple

import jax

NO_ADVICE = -2  # a_h = empty set (Eq. 1, third row)
REJECT = -1  # a_h = -1 (Eq. 1, first row)


class TeacherView(NamedTuple):
    """The human's belief about the current state (all arrays over the actions).

    ``advantage`` is the human's idea of each action's advantage in steps: 0 for the
    best actions, -k for an action that costs k extra steps, ``-horizon`` for an action
    after which the task can no longer succeed. Where ``unsure`` the human cannot rank
    the ``options`` (the sorting task's box choice) and ``hypothesis`` is what their own
    model of the task picks among them (the colour of the object).
    """

    advantage: jax.Array  # f32[A]
    disaster: jax.Array  # bool[A]: recognisably ends the episode in failure
    unsure: jax.Array  # bool
    options: jax.Array  # bool[A]
    hypothesis: jax.Array  # bool[A]


class BeforeAction(NamedTuple):
    """The robot presents ``proposal`` (a_pi, Alg. 1 line 7) in state ``obs``."""

    obs: jax.Array
    proposal: jax.Array
    mask: jax.Array
    view: TeacherView


class AfterAction(NamedTuple):
    """``action`` was executed in ``obs`` with these consequences (Alg. 1 lines 24-26)."""

    obs: jax.Array
    action: jax.Array
    mask: jax.Array
    view: TeacherView  # the view of ``obs``, before the action
    reward: jax.Array  # r_mdp of the step
    subgoal_reward: jax.Array  # r_sg of the step (before the learner's eta)
    terminal: jax.Array


class Advice(NamedTuple):
    """The human's answer to a proposal: ``action`` (an Eq. 1 code) and whether they
    would accept the robot's questioning of a suggestion (Alg. 1 line 16), decided up
    front so that one call serves the whole exchange."""

    action: jax.Array
    accepts: jax.Array


class Response(NamedTuple):
    """After the action: feedback f_h (Eq. 2: +1, -1, 0) and the state index the human
    sets (Eq. 5), or -1 for none."""

    feedback: jax.Array
    new_state: jax.Array


TEACHABLE = ("teacher_view", "subgoal_flags", "set_state")


def is_teachable(env) -> bool:
    return all(callable(getattr(env, name, None)) for name in TEACHABLE)
