"""The robotic kitchen task of MINT-RL (Sec. 4.1, Fig. 2A): add the right ingredients to a bowl.

State (Sec. 4.1). The arm is AT-HOME, AT-SHELF or AT-BOWL; each of the N objects is
AT-SHELF, CLOSE-TO-BOWL or IN-ARM; the bowl holds a bit per object (``<1, 0, 0>``: object
1 was poured in). That is 3 x 3^N x 2^N states, 648 for the paper's N = 3 (lemon juice,
sugar, chocolate). The observation is the int32 index

    index = (arm * 3^N + sum_i pos_i 3^i) * 2^N + sum_i bowl_i 2^i

with arm 0 HOME, 1 SHELF, 2 BOWL and positions 0 AT-SHELF, 1 CLOSE-TO-BOWL, 2 IN-ARM.

Actions (4 + N, Sec. 4.1): 0 GO-TO-BOWL, 1 GO-TO-SHELF, 2 .. N+1 GRASP-OBJ-i, N+2 POUR,
N+3 PUT-DOWN. Availability, from the paper's examples ("the robot can only pour or put
something down if it grasped an object before, and it can only grasp objects at the
location where it currently is") and these readings:

* GO-TO-BOWL / GO-TO-SHELF are unavailable where the arm already is (a move to where one
  stands is no skill). There is no GO-TO-HOME: the paper lists none; HOME is only the
  start.
* GRASP-OBJ-i needs an empty arm and object i at the arm's location (AT-SHELF when the
  arm is at the shelf, CLOSE-TO-BOWL when it is at the bowl). An ingredient already
  poured can be grasped again: its container is still there.
* POUR needs an object in the arm and is available anywhere: pouring away from the bowl
  spills the ingredient on the floor, the disaster the paper names, and the simulated
  human's rejection channel exists to stop it.
* PUT-DOWN needs an object in the arm and the arm at the shelf (the object becomes
  AT-SHELF) or at the bowl (CLOSE-TO-BOWL); at HOME there is nowhere to put it (that
  state cannot be reached: the arm leaves HOME empty and never returns).

Effects. Moving carries whatever is in the arm. POUR at the bowl sets the bowl bit of
the object in the arm and leaves the (now empty) container in the arm, so a PUT-DOWN
follows; pouring an ingredient that is already in the bowl changes nothing. States with
more than one object IN-ARM cannot be reached (grasping needs an empty arm); there POUR
and PUT-DOWN act on every held object so that the model is defined on all 648 states.

Episode ends and reward (Sec. 4.1): success (+100) as soon as the bowl holds exactly the
recipe; failure (-100) when an ingredient is poured on the floor (POUR away from the
bowl) or a wrong one (not in the recipe) into the bowl; 0 otherwise, and 0 with
``truncated`` after ``max_steps`` = 30 actions (Sec. 4.1.2). After a spill the state is
left as it was (the floor is not part of the state); the step is terminal, so a learner
must not bootstrap from it.

Initial placements (Sec. 4.1): the arm at HOME, the bowl empty, and "all ingredients
can be either on the shelf or close to the bowl. At least one ingredient is at each of
those locations": ``placement = "mixed"`` draws uniformly among the 2^N - 2 such
placements each episode (the paper's supervisor changed them between episodes in a
fixed order it does not give; uniform is our reading for simulation). ``"any"`` lets
all objects share a location, ``"fixed"`` uses ``placement_mask`` (bit i: object i starts
close to the bowl).

Recipe: a bitmask over the objects, default 0b011 = lemon juice (object 0) and sugar
(object 1); chocolate (object 2) is the distractor (Sec. 4.1). It is a dynamic setting,
so several recipes can share one program.

Teaching (see :mod:`hrljax.core.teacher`). The kitchen's human knows the task
("they received ... instructions that precisely explained the task goal"), so the
teacher view is the truth: the advantage of every action in steps, from the shortest
number of actions to success, found once per recipe by backward induction over this
module's own transition function (the tables are built in NumPy when first needed, from
the same code the jitted step runs); disasters are the spill and the wrong ingredient.
The subgoals a human may name are "recipe ingredient i is in the bowl" (Sec. 4.1.1).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrljax.core.errors import SpecError
from hrljax.core.registry import register
from hrljax.core.settings import Choice, Float, Int, Schema
from hrljax.core.teacher import TeacherView
from hrljax.core.types import Env, EnvSpec, MetricSpec

ARM_HOME, ARM_SHELF, ARM_BOWL = 0, 1, 2
AT_SHELF, CLOSE_TO_BOWL, IN_ARM = 0, 1, 2
GO_TO_BOWL, GO_TO_SHELF, FIRST_GRASP = 0, 1, 2
OBJECT_NAMES = ("lemon juice", "sugar", "chocolate")
PLACEMENTS = ("mixed", "any", "fixed")
FAR = 1.0e4  # "never": steps to success from a state that can no longer succeed


def num_states(n: int) -> int:
    return 3 * 3**n * 2**n


def num_actions(n: int) -> int:
    return 4 + n


def action_names(n: int) -> list[str]:
    return ["GO-TO-BOWL", "GO-TO-SHELF"] + [f"GRASP-OBJ-{i}" for i in range(n)] + ["POUR", "PUT-DOWN"]


# -- the model, written once for NumPy (tables) and jax.numpy (the jitted step) ----------
def encode(xp, n, arm, pos, bowl):
    """State index of (arm, pos[..., N], bowl bits)."""
    objs = (pos * (3 ** xp.arange(n))).sum(-1)
    return (arm * 3**n + objs) * 2**n + bowl


def decode(xp, n, index):
    """(arm, pos[..., N], bowl) of a state index."""
    bowl = index % 2**n
    rest = index // 2**n
    objs = rest % 3**n
    arm = rest // 3**n
    pos = (objs[..., None] // (3 ** xp.arange(n))) % 3
    return arm, pos, bowl


def legal(xp, n, arm, pos):
    """bool[..., 4 + N]: the available actions (module docstring)."""
    held = pos == IN_ARM
    holding = held.any(-1)
    here = (((arm == ARM_SHELF)[..., None] & (pos == AT_SHELF))
            | ((arm == ARM_BOWL)[..., None] & (pos == CLOSE_TO_BOWL)))
    grasp = ~holding[..., None] & here
    return xp.concatenate([
        (arm != ARM_BOWL)[..., None],
        (arm != ARM_SHELF)[..., None],
        grasp,
        holding[..., None],
        (holding & (arm != ARM_HOME))[..., None],
    ], axis=-1)


def dynamics(xp, n, arm, pos, bowl, action):
    """Effect of ``action`` (broadcasting): ``(arm', pos', bowl', spilled)``."""
    obj = xp.arange(n)
    held = pos == IN_ARM
    holding = held.any(-1)
    held_bits = (held * (2**obj)).sum(-1)
    grasped = action - FIRST_GRASP
    is_grasp = (grasped >= 0) & (grasped < n)
    pour = action == n + 2
    put = action == n + 3
    new_arm = xp.where(action == GO_TO_BOWL, ARM_BOWL, xp.where(action == GO_TO_SHELF, ARM_SHELF, arm))
    grab = is_grasp[..., None] & (obj == grasped[..., None])
    place = xp.where(arm == ARM_SHELF, AT_SHELF, CLOSE_TO_BOWL)[..., None]
    new_pos = xp.where(grab, IN_ARM, xp.where(put[..., None] & held, place, pos))
    at_bowl = arm == ARM_BOWL
    new_bowl = xp.where(pour & at_bowl, bowl | held_bits, bowl)
    spilled = pour & ~at_bowl & holding
    return new_arm, new_pos, new_bowl, spilled


def outcome(bowl_after, spilled, recipe):
    """``(success, failure)`` of a step that left the bowl as ``bowl_after``."""
    wrong = (bowl_after & ~recipe) != 0
    failure = spilled | wrong
    success = ~failure & (bowl_after == recipe)
    return success, failure


def kitchen_schema() -> Schema:
    src = "MINT-RL Sec. 4.1"
    return Schema((
        Int("n_objects", 3, lo=1, hi=5, static=True, source=src,
            doc="N objects (the paper's lemon juice, sugar, chocolate); 3 x 3^N x 2^N states"),
        Int("max_steps", 30, lo=1, hi=10_000, static=True, source="MINT-RL Sec. 4.1.2",
            doc="actions per episode before it ends with reward 0 (the paper's 30)"),
        Int("recipe", 0b011, lo=1, hi=2**5 - 1, source=src,
            doc="bitmask of the ingredients the cocktail needs (default lemon juice + sugar)"),
        Choice("placement", "mixed", PLACEMENTS, source=src,
               doc="initial placement rule: 'mixed' = uniformly among placements with at least one "
                   "object on the shelf and one close to the bowl (the paper); 'any' = each object "
                   "independently; 'fixed' = placement_mask"),
        Int("placement_mask", 0b001, lo=0, hi=2**5 - 1, source="assumption",
            doc="with placement = 'fixed': bit i set puts object i close to the bowl, else on the shelf"),
        Float("reward_success", 100.0, source=src, doc="reward when the bowl holds exactly the recipe"),
        Float("reward_failure", -100.0, source=src,
              doc="reward when an ingredient is spilled or a wrong one poured into the bowl"),
    ))


@struct.dataclass
class KitchenState:
    arm: jax.Array  # int32
    pos: jax.Array  # int32[N]
    bowl: jax.Array  # int32 bitmask of the poured ingredients
    step: jax.Array  # int32 actions taken


@register
class Kitchen(Env):
    """The MINT-RL kitchen (see module docstring)."""

    name = "kitchen"
    length_settings = ("max_steps",)
    schema = kitchen_schema()
    summary = "add the recipe's ingredients to a bowl (MINT-RL Sec. 4.1): 648 states, 7 actions"
    metrics = (MetricSpec("success", "last", "the bowl holds exactly the recipe", "", +1, indicator=True),)
    eval_rollouts = 20  # Sec. 4.1.1: the policy after each episode averaged over 20 runs
    teacher_can_be_unsure = False  # its human knows the recipe: teacher_view's unsure is always False

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        n = int(static.get("n_objects", 3))
        full = 2**n
        for r in dynamic_values.get("recipe", []):
            if not 1 <= int(r) < full:
                raise SpecError(f"env.recipe = {r} is not allowed: with n_objects = {n} the recipe must be "
                                f"a non-empty bitmask in [1, {full - 1}]")
        for m in dynamic_values.get("placement_mask", []):
            if not 0 <= int(m) < full:
                raise SpecError(f"env.placement_mask = {m} is not allowed: with n_objects = {n} it must be "
                                f"in [0, {full - 1}]")
        if n < 2 and "mixed" in dynamic_values.get("placement", ["mixed"]):
            raise SpecError("env.placement = 'mixed' needs n_objects >= 2 (one object at each location)")
        return static

    @property
    def n(self) -> int:
        return int(self.static["n_objects"])

    @property
    def spec(self) -> EnvSpec:
        return EnvSpec(num_states(self.n), num_actions(self.n))

    @property
    def max_steps(self) -> int:
        return int(self.static["max_steps"])

    # -- contract -------------------------------------------------------------------
    def index(self, state: KitchenState):
        return encode(jnp, self.n, state.arm, state.pos, state.bowl).astype(jnp.int32)

    def reset(self, key, params):
        n, full = self.n, 2**self.n
        u = jax.random.uniform(key, (2,))  # one draw (see hrljax.learners.draws)
        mixed = 1 + jnp.minimum(jnp.floor(u[0] * max(full - 2, 1)), max(full - 3, 0)).astype(jnp.int32)  # 1..2^N-2
        anywhere = jnp.minimum(jnp.floor(u[1] * full), full - 1).astype(jnp.int32)  # 0..2^N-1
        close = jnp.select([params["placement"] == 0, params["placement"] == 1],
                           [mixed, anywhere], params["placement_mask"])
        pos = jnp.where((close >> jnp.arange(n)) & 1 == 1, CLOSE_TO_BOWL, AT_SHELF).astype(jnp.int32)
        state = KitchenState(arm=jnp.int32(ARM_HOME), pos=pos, bowl=jnp.int32(0), step=jnp.int32(0))
        return self.index(state), state

    def action_mask(self, state: KitchenState, params):
        return legal(jnp, self.n, state.arm, state.pos)

    def step(self, key, state: KitchenState, action, params):
        del key  # deterministic
        n = self.n
        action = jnp.asarray(action, jnp.int32)
        arm, pos, bowl, spilled = dynamics(jnp, n, state.arm, state.pos, state.bowl, action)
        success, failure = outcome(bowl, spilled, params["recipe"])
        reward = jnp.where(success, params["reward_success"], jnp.where(failure, params["reward_failure"], 0.0))
        done = success | failure
        step = state.step + 1
        truncated = (step >= self.max_steps) & ~done
        new = KitchenState(arm=arm.astype(jnp.int32), pos=pos.astype(jnp.int32),
                           bowl=bowl.astype(jnp.int32), step=step)
        info = {"truncated": truncated, "success": success.astype(jnp.float32)}
        return self.index(new), new, reward.astype(jnp.float32), done, info

    # -- teaching (hrljax.core.teacher) ---------------------------------------------
    def set_state(self, state: KitchenState, index, params):
        """Eq. 5: the human puts the world in state ``index`` (the action count is kept)."""
        arm, pos, bowl = decode(jnp, self.n, jnp.asarray(index, jnp.int32))
        return state.replace(arm=arm.astype(jnp.int32), pos=pos.astype(jnp.int32), bowl=bowl.astype(jnp.int32))

    def subgoal_flags(self, state: KitchenState, params):
        """Sec. 4.1.1: "recipe ingredient i is in the bowl", one flag per object."""
        bits = 2 ** jnp.arange(self.n)
        return (state.bowl & bits & params["recipe"]) != 0

    @functools.cached_property
    def tables(self) -> dict[str, np.ndarray]:
        """NumPy tables of the deterministic model: ``next[S, A]``, ``spilled[S, A]``,
        ``legal[S, A]`` and ``dist[2^N, S]``, the fewest actions to success for each
        recipe (``FAR`` where success is impossible; row 0, the empty recipe, unused)."""
        n = self.n
        s_count, a_count = num_states(n), num_actions(n)
        idx = np.arange(s_count)
        arm, pos, bowl = decode(np, n, idx)
        ok = legal(np, n, arm, pos)
        acts = np.arange(a_count)[None, :]
        arm2, pos2, bowl2, spilled = dynamics(np, n, arm[:, None], pos[:, None, :], bowl[:, None], acts)
        nxt = encode(np, n, arm2, pos2, bowl2)
        dist = np.full((2**n, s_count), FAR)
        for recipe in range(1, 2**n):
            success, failure = outcome(bowl2, spilled, recipe)
            d = np.full(s_count, FAR)
            for _ in range(s_count):  # Bellman-Ford on unit costs; ends after the longest path
                after = np.where(success, 0.0, np.where(failure, FAR, d[nxt]))
                new = np.where(ok, 1.0 + after, FAR).min(axis=1)
                new = np.minimum(new, FAR)
                if np.array_equal(new, d):
                    break
                d = new
            dist[recipe] = d
        return {"next": nxt.astype(np.int32), "spilled": spilled, "legal": ok, "dist": dist.astype(np.float32)}

    def teacher_view(self, state: KitchenState, params) -> TeacherView:
        """The truth: advantage in steps from the shortest path to success, disasters."""
        t = self.tables
        s = self.index(state)
        recipe = params["recipe"]
        nxt = jnp.asarray(t["next"])[s]
        spilled = jnp.asarray(t["spilled"])[s]
        success, failure = outcome(nxt % 2**self.n, spilled, recipe)
        dist = jnp.asarray(t["dist"])
        after = jnp.where(success, 0.0, jnp.where(failure, FAR, dist[recipe, nxt]))
        horizon = float(self.max_steps)
        advantage = jnp.clip(dist[recipe, s] - 1.0 - after, -horizon, 0.0)
        advantage = jnp.where(jnp.asarray(t["legal"])[s], advantage, -horizon)  # illegal: never
        none = jnp.zeros(num_actions(self.n), bool)
        return TeacherView(advantage=advantage.astype(jnp.float32), disaster=failure,
                           unsure=jnp.bool_(False), options=none, hypothesis=none)
