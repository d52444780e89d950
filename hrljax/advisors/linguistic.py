"""Simulated human advisors for CQ(lambda)'s linguistic interface (CQ paper Sec. 4.3, 5).

The interface (Fig. 6a) has two controls, *Centre Control* and *Swing Control*, for each
axis X, Y, Z, and five options per control: significantly decrease, slightly decrease,
keep current, slightly increase, significantly increase. One piece of advice is
therefore a 2 x 3 grid of option indices (rows: Centre, Swing; columns: X, Y, Z; values
0..4 in the order just listed, ``KEEP = 2``). What the options do to the Q table is the
learner's business (:mod:`hrljax.learners.cq_lambda`); an advisor only chooses options.
There an option scales the values it names (``Q + c max(|Q|, advice_floor)``, the paper's
relative rule at ``advice_floor = 0``), so advice changes nothing while those values are
still 0: in short runs whose first rewards come late, every advisor gives the same runs
(``learner.advice_floor > 0`` lets advice act on unvalued moves).

One parametrised family. ``kind`` (a dynamic choice, so a vmappable grid axis) picks the
base strategy, and three dynamic knobs that apply to every kind turn it into the other
advisors the issue names:

* ``expert``: the strategy of Sec. 5, chosen at every request ("keep choosing"):
  X: Centre *slightly increase*, Swing *keep current* (item 2, "a few shakings over the
  forward-backward axis"); Y: Centre *slightly decrease*, Swing *significantly increase*
  (item 1, "move mostly over the left-right axis"); Z: Centre *significantly increase*,
  Swing *significantly decrease* (item 3, "escape" the vertical states). These are the
  paper's options exactly; the paper's summary sentence ("the highest possible value for
  the number of swings over the Y axis, an intermediate value ... over the X axis, and
  reduced the likelihood of swings over the [Z] axis") says the same of the Swing row.
* ``adversarial``: prefers Z. The expert's grid with the Y and Z columns swapped, so Z
  gets the treatment the expert gives Y and Y the one the expert gives Z; X unchanged.
  Reason: the most harmful advisor that is still a coherent strategy in the paper's own
  vocabulary (pure vertical shaking never opens a statically closed knot, knot paper
  Sec. V).
* ``random``: every one of the six commands uniform over the five options, drawn afresh
  at each request.
* ``keep``: every command *keep current* (the no-op advisor; with the knobs at their
  defaults CQ(lambda) then reproduces Q(lambda) run for run).

Knobs (defaults leave the base strategy untouched):

* ``noise`` p: each of the six commands is, independently with probability p, replaced
  by an option drawn uniformly from all five (it may by chance be the same option). The
  *noisy expert* is ``kind = "expert"`` with p > 0.
* ``answer_prob`` q: a request is answered with probability q; otherwise the advisor
  answers *keep current* everywhere (it was asked and did nothing). The *lazy advisor*
  is q < 1.
* ``explore_requests`` n: the first n requests are answered with ``random`` grids, then
  the base strategy. Sec. 5 reports that the human's first three advised episodes
  (11-13) were "explorative strategies the HA tried ... when first asked to intervene",
  after which he "quickly recovered providing a good policy": ``kind = "expert"``,
  ``explore_requests = 3`` is that pattern. Exploration is modelled as random options
  because the paper does not say which options were tried.

Order of application at a request: explorative or base grid, then noise, then the lazy
draw (an unanswered request is all *keep*, whatever the rest). Keys: the learner passes
a key from the ``ADVISOR`` stream of the episode; ``advise`` splits it into one key per
draw, so the knobs never shift each other's draws.

The advisor keeps one piece of state, the number of requests it has received, which is
what the explorative pattern needs. The context (:class:`AdviceContext`) carries what the
paper's interface shows the human (Fig. 6b: performance of recent episodes); the
advisors here do not use it, but it is part of the contract so that an advisor that
reacts to performance can be added without touching the learner.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Choice, Int, Prob, Schema
from hrljax.core.types import LINGUISTIC_ANSWERS, Advisor

# The vocabulary of the interface (Fig. 6a).
LEVEL_NAMES = (
    "significantly decrease",
    "slightly decrease",
    "keep current",
    "slightly increase",
    "significantly increase",
)
SIG_DEC, SLIGHT_DEC, KEEP, SLIGHT_INC, SIG_INC = range(5)
NUM_LEVELS = len(LEVEL_NAMES)
CONTROLS = ("centre", "swing")
CENTRE, SWING = 0, 1
AXES = ("X", "Y", "Z")
ADVICE_SHAPE = (len(CONTROLS), len(AXES))

KINDS = ("expert", "adversarial", "random", "keep")
EXPERT, ADVERSARIAL, RANDOM, KEEP_KIND = range(len(KINDS))

#                 X           Y           Z
EXPERT_GRID = np.array([
    [SLIGHT_INC, SLIGHT_DEC, SIG_INC],  # Centre Control (Sec. 5 items 2, 1, 3)
    [KEEP, SIG_INC, SIG_DEC],  # Swing Control
], np.int32)
ADVERSARIAL_GRID = EXPERT_GRID[:, [0, 2, 1]]  # Y and Z swapped: prefers Z
KEEP_GRID = np.full(ADVICE_SHAPE, KEEP, np.int32)
# Base grids by kind; the random kind's row is a placeholder replaced by a draw.
BASE_GRIDS = np.stack([EXPERT_GRID, ADVERSARIAL_GRID, KEEP_GRID, KEEP_GRID])


class AdviceContext(NamedTuple):
    """What the interface shows the advisor when the robot asks (Fig. 6b)."""

    episode: jax.Array  # int32, 0-based index of the episode about to run
    l_ave: jax.Array  # f32, the moving-average success that triggered the request (Eq. 4)
    threshold: jax.Array  # f32, the Lambda it fell below (Eq. 6)
    last_reward: jax.Array  # f32, reward of the previous episode (Eq. 7)


@struct.dataclass
class LinguisticState:
    requests: jax.Array  # int32, requests received so far


def linguistic_schema() -> Schema:
    return Schema((
        Choice("kind", "expert", KINDS, source="CQ paper Sec. 5 (expert); see module doc",
               doc="base strategy: the paper's expert, adversarial (prefers Z), random, or keep (no-op)"),
        Prob("noise", 0.0, source="assumption (issue 3)",
             doc="probability that each command is replaced by a uniformly random option (noisy advisor)"),
        Prob("answer_prob", 1.0, source="assumption (issue 3)",
             doc="probability that a request is answered; otherwise keep current everywhere (lazy advisor)"),
        Int("explore_requests", 0, lo=0, hi=1_000_000, source="CQ paper Sec. 5 (3 in the paper's run)",
            doc="first requests answered with random options (the paper's explorative episodes 11-13)"),
    ))


@register
class LinguisticAdvisor(Advisor):
    """A simulated human using CQ(lambda)'s linguistic controls (see module docstring)."""

    name = "linguistic"
    answers = LINGUISTIC_ANSWERS
    schema = linguistic_schema()
    summary = ("Centre/Swing Control per axis (CQ paper Sec. 4.3): expert, noisy, lazy, random, adversarial, keep; "
               "its options scale Q relatively, so they move no value still 0 (learner.advice_floor)")

    def init(self, key, aparams) -> LinguisticState:
        del key, aparams
        return LinguisticState(requests=jnp.int32(0))

    def advise(self, key, astate: LinguisticState, context: AdviceContext, aparams):
        """``(advice int32[2, 3], astate)`` for one request."""
        del context
        k_explore, k_mask, k_level, k_answer = jax.random.split(key, 4)
        kind = jnp.asarray(aparams["kind"], jnp.int32)
        base = jnp.asarray(BASE_GRIDS)[kind]
        drawn = jax.random.randint(k_explore, ADVICE_SHAPE, 0, NUM_LEVELS, jnp.int32)
        exploring = astate.requests < aparams["explore_requests"]
        advice = jnp.where((kind == RANDOM) | exploring, drawn, base)
        replaced = jax.random.uniform(k_mask, ADVICE_SHAPE) < aparams["noise"]
        noise_levels = jax.random.randint(k_level, ADVICE_SHAPE, 0, NUM_LEVELS, jnp.int32)
        advice = jnp.where(replaced, noise_levels, advice)
        answered = jax.random.uniform(k_answer) < aparams["answer_prob"]
        advice = jnp.where(answered, advice, KEEP)
        return advice.astype(jnp.int32), LinguisticState(requests=astate.requests + 1)
