"""The robotic sorting task of MINT-RL (Sec. 4.2, Fig. 2B): sort an object by a weight the human cannot see.

State (Sec. 4.2): the weight in the arm, EMPTY, LOW or HIGH, times the arm's position,
AT-HOME, AT-OBJECT, AT-BOX1 or AT-BOX2: 12 states, observed as the int32 index
``weight * 4 + position`` (weight 0 EMPTY, 1 LOW, 2 HIGH; position 0 HOME, 1 OBJECT,
2 BOX1, 3 BOX2). One episode sorts one object, whose weight (LOW or HIGH, hidden) and
colour (orange or blue, seen by the human, independent of the weight) are drawn at
reset; the robot learns the weight when it lifts the object ("the weights can be
calculated by the robot when it lifts an object"), so the weight enters the state only
once the object is in the arm.

Actions. The paper lists GO-TO-OBJECT, GO-TO-BOX1, GO-TO-BOX2, PICK-UP and DROP and
says this "results in six actions": the sixth is not named. We read it as GO-TO-HOME,
the move to the only listed position no other action reaches. Indices: 0 GO-TO-OBJECT,
1 GO-TO-BOX1, 2 GO-TO-BOX2, 3 PICK-UP, 4 DROP, 5 GO-TO-HOME. Availability: a move is
unavailable where the arm already is (as in the kitchen); PICK-UP needs an empty arm
at the object ("the robot can only pick-up the object when it is close to the object");
DROP needs an object in the arm ("can only drop the object if he has grasped it").

Episode ends and reward (Sec. 4.2): +10 when the object is dropped into the right box
(LOW into box 1, HIGH into box 2), -10 when it is dropped into the wrong box or away from
any box, 0 otherwise and 0 with ``truncated`` after ``max_steps`` actions. The paper
gives no horizon for this task; we use the kitchen's 30 (the same framework and
interface, Sec. 4.1.2), far more than the 4 actions a sort needs.

Proportions: the paper does not give how often an object is heavy or blue; equal
chances (``p_high = p_blue = 0.5``) are the reading under which colour tells nothing.

Teaching (see :mod:`hrljax.core.teacher`). The human "has a broader picture of how
sorting works" (Sec. 4.2.1) but cannot know the box: the teacher view's advantage is the
structural one, counting the steps to *a* drop into *some* box (go to the object, pick
it up, go to a box, drop), blind to the weight. While the object is in the arm the human
is ``unsure``: the options are the two boxes (away from the boxes) or dropping here
versus the other box (at a box), and the human's own hypothesis sorts by colour (orange
to box 1, blue to box 2; which colour goes where does not matter, colour being
independent of weight). Recognisable disaster: dropping the object away from the boxes.
Subgoal a human may name: "the object is in the arm".
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Float, Int, Prob, Schema
from hrljax.core.teacher import TeacherView
from hrljax.core.types import Env, EnvSpec, MetricSpec

EMPTY, LOW, HIGH = 0, 1, 2
HOME, OBJECT, BOX1, BOX2 = 0, 1, 2, 3
GO_TO_OBJECT, GO_TO_BOX1, GO_TO_BOX2, PICK_UP, DROP, GO_TO_HOME = range(6)
ORANGE, BLUE = 0, 1
NUM_STATES, NUM_ACTIONS = 12, 6
ACTION_NAMES = ("GO-TO-OBJECT", "GO-TO-BOX1", "GO-TO-BOX2", "PICK-UP", "DROP", "GO-TO-HOME")
_MOVE_TARGET = np.array([OBJECT, BOX1, BOX2, -1, -1, HOME], np.int32)  # -1: not a move


def sorting_schema() -> Schema:
    src = "MINT-RL Sec. 4.2"
    return Schema((
        Int("max_steps", 30, lo=1, hi=10_000, static=True, source="assumption",
            doc="actions per episode before it ends with reward 0 (the paper gives none; the kitchen's 30)"),
        Prob("p_high", 0.5, source="assumption", doc="probability that the object is heavy (belongs in box 2)"),
        Prob("p_blue", 0.5, source="assumption", doc="probability that the object is blue; independent of weight"),
        Float("reward_success", 10.0, source=src, doc="reward for dropping the object into the right box"),
        Float("reward_failure", -10.0, source=src,
              doc="reward for dropping it into the wrong box or away from the boxes"),
    ))


@struct.dataclass
class SortingState:
    held: jax.Array  # int32 weight in the arm: EMPTY, LOW, HIGH
    pos: jax.Array  # int32 arm position
    weight: jax.Array  # int32 hidden weight of this episode's object: LOW or HIGH
    colour: jax.Array  # int32 ORANGE or BLUE, what the human sees
    step: jax.Array  # int32 actions taken


def mask_of(held, pos):
    """bool[6]: the available actions in (held, pos)."""
    moves = jnp.asarray(_MOVE_TARGET) != pos
    pick = (held == EMPTY) & (pos == OBJECT)
    drop = held != EMPTY
    return jnp.array([moves[0], moves[1], moves[2], pick, drop, moves[5]])


@register
class Sorting(Env):
    """The MINT-RL sorting task (see module docstring)."""

    name = "sorting"
    length_settings = ("max_steps",)
    schema = sorting_schema()
    summary = "sort an object into a box by its hidden weight (MINT-RL Sec. 4.2): 12 states, 6 actions"
    metrics = (MetricSpec("success", "last", "the object was dropped into the right box", "", +1, indicator=True),)
    eval_rollouts = 50  # Sec. 4.2.2: averaged over 50 simulated evaluation runs

    @property
    def spec(self) -> EnvSpec:
        return EnvSpec(NUM_STATES, NUM_ACTIONS)

    @property
    def max_steps(self) -> int:
        return int(self.static["max_steps"])

    def index(self, state: SortingState):
        return (state.held * 4 + state.pos).astype(jnp.int32)

    def reset(self, key, params):
        u_weight, u_colour = jax.random.uniform(key, (2,))  # independent draws: colour tells nothing
        weight = jnp.where(u_weight < params["p_high"], HIGH, LOW).astype(jnp.int32)
        colour = jnp.where(u_colour < params["p_blue"], BLUE, ORANGE).astype(jnp.int32)
        state = SortingState(held=jnp.int32(EMPTY), pos=jnp.int32(HOME), weight=weight, colour=colour,
                             step=jnp.int32(0))
        return self.index(state), state

    def action_mask(self, state: SortingState, params):
        return mask_of(state.held, state.pos)

    def step(self, key, state: SortingState, action, params):
        del key  # deterministic given the object drawn at reset
        action = jnp.asarray(action, jnp.int32)
        target = jnp.asarray(_MOVE_TARGET)[action]
        pos = jnp.where(target >= 0, target, state.pos)
        held = jnp.where(action == PICK_UP, state.weight, state.held)
        drop = action == DROP
        right_box = jnp.where(state.held == LOW, BOX1, BOX2)
        success = drop & (state.pos == right_box)
        failure = drop & ~success
        held = jnp.where(drop, EMPTY, held)  # the object has left the arm (the episode ends)
        reward = jnp.where(success, params["reward_success"], jnp.where(failure, params["reward_failure"], 0.0))
        done = drop
        step = state.step + 1
        truncated = (step >= self.max_steps) & ~done
        new = state.replace(held=held.astype(jnp.int32), pos=pos.astype(jnp.int32), step=step)
        info = {"truncated": truncated, "success": success.astype(jnp.float32)}
        return self.index(new), new, reward.astype(jnp.float32), done, info

    # -- teaching (hrljax.core.teacher) ---------------------------------------------
    def set_state(self, state: SortingState, index, params):
        """Eq. 5: the human puts the world in state ``index``. Putting an object of weight
        w into the arm makes w this episode's object weight; emptying the arm keeps it."""
        index = jnp.asarray(index, jnp.int32)
        held, pos = index // 4, index % 4
        weight = jnp.where(held != EMPTY, held, state.weight)
        return state.replace(held=held, pos=pos, weight=weight.astype(jnp.int32))

    def subgoal_flags(self, state: SortingState, params):
        return jnp.array([state.held != EMPTY])

    def teacher_view(self, state: SortingState, params) -> TeacherView:
        """What the human believes: the structure of sorting, not the box (module doc)."""
        horizon = float(self.max_steps)
        holding = state.held != EMPTY
        at_box = (state.pos == BOX1) | (state.pos == BOX2)

        def to_go(holding_, pos_):  # the human's steps to a drop into some box
            box = (pos_ == BOX1) | (pos_ == BOX2)
            return jnp.where(holding_, jnp.where(box, 1.0, 2.0), jnp.where(pos_ == OBJECT, 3.0, 4.0))

        actions = jnp.arange(NUM_ACTIONS)
        target = jnp.asarray(_MOVE_TARGET)
        pos_after = jnp.where(target >= 0, target, state.pos)
        holding_after = holding | ((actions == PICK_UP) & (state.pos == OBJECT))
        is_drop = actions == DROP
        after = jnp.where(is_drop, jnp.where(at_box, 0.0, 1.0e4), to_go(holding_after, pos_after))
        advantage = jnp.clip(to_go(holding, state.pos) - 1.0 - after, -horizon, 0.0)
        advantage = jnp.where(mask_of(state.held, state.pos), advantage, -horizon)
        disaster = is_drop & holding & ~at_box
        other_box = jnp.where(state.pos == BOX1, GO_TO_BOX2, GO_TO_BOX1)
        options = holding & jnp.where(at_box, is_drop | (actions == other_box),
                                      (actions == GO_TO_BOX1) | (actions == GO_TO_BOX2))
        colour_box = jnp.where(state.colour == ORANGE, BOX1, BOX2)
        go_colour = jnp.where(state.colour == ORANGE, GO_TO_BOX1, GO_TO_BOX2)
        hypothesis = holding & jnp.where(state.pos == colour_box, is_drop, actions == go_colour)
        return TeacherView(advantage=advantage.astype(jnp.float32), disaster=disaster, unsure=holding,
                           options=options, hypothesis=hypothesis)
