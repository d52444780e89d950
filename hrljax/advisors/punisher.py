"""The human with the joystick of IT_bf: punishes what looks wrong, non-deterministically (IT_bf paper Sec. II).

"This observer will be able to punish the robot by simply pressing a button in a wireless
joystick ... this way of providing the reinforcement is highly not deterministic, i.e.,
the same user can give the robot negative reinforcements in certain situations but remain
impassive in other scenarios that are very similar" (Sec. II). The simulated human judges
the robot by the environment's reference path (:mod:`hrljax.envs.wall_follow`): the
robot is *wrong* in a control period when it is more than ``tolerance_m`` from the path,
heading more than ``max_heading_deg`` away from the path's direction (going the wrong
way, or turning on the spot), or bumping into a wall (``punish_bumps``). An *anticipating*
human (``anticipation_s`` > 0) also punishes a robot that is still on the lane but
drifting so that it will be off it that many seconds ahead: Sec. II, after Thomaz and
Breazeal (its ref. [5]), notes that "in general humans want to give anticipated
reinforcements"; 0, the default, judges only what is wrong now. In each period
the human presses with probability ``p_punish`` when the robot is wrong and
``p_false`` when it is right (a slip of attention, a change of mind). After a punishment
the trial lets the human put the robot back on the path (Sec. II).

What a fair observer calls wrong (:meth:`Punisher.error`, the trial's ``errors``) is the
default human's judgement, whatever this human's own settings: more than 0.4 m from the path,
heading more than 90 deg away from it, or a bump; nothing anticipated. A human who judges
otherwise (anticipating, strict, lenient) changes the punishments, not that yardstick, so
``errors`` compares robots taught by different humans.

Kinds of human, all dynamic settings (so a grid axis): the attentive expert (p_punish
0.9, the default: even an attentive observer misses a period now and then); a *lazy* one
(small p_punish, who often lets mistakes pass); a *noisy* one (p_false > 0); a
*strict* or *lenient* one (tolerance_m); an *adversarial* one (``adversarial``: presses
with p_punish when the robot is right and p_false when it is wrong).

Keys: one uniform per control period from the trial's ADVISOR stream.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from hrljax.core.registry import register
from hrljax.core.settings import Bool, Float, Prob, Schema
from hrljax.core.types import PUNISHMENTS, Advisor


class Conduct(NamedTuple):
    """What the human sees of one control period (from the environment's ``info``)."""

    deviation: jax.Array  # m from the reference path
    heading_error: jax.Array  # rad from the path's direction
    bump: jax.Array  # bool
    offset: jax.Array  # signed m from the path (+ left, away from the wall)
    drift: jax.Array  # m/s across the path (+ left)


def punisher_schema() -> Schema:
    src = "IT_bf paper Sec. II (model: assumption)"
    return Schema((
        Prob("p_punish", 0.9, source=src, doc="probability of pressing in a period in which the robot is wrong"),
        Prob("p_false", 0.0, source=src, doc="probability of pressing in a period in which the robot is right"),
        Float("tolerance_m", 0.4, lo=0.0, hi=5.0, unit="m", source="assumption",
              doc="distance from the reference path beyond which the human considers the robot wrong"),
        Float("max_heading_deg", 90.0, lo=0.0, hi=180.0, unit="deg", source="assumption",
              doc="heading error beyond which the robot is going the wrong way"),
        Float("anticipation_s", 0.0, lo=0.0, hi=30.0, unit="s", source="IT_bf paper Sec. II, after its ref. [5]",
              doc="the human also punishes a robot that will be off the path this many seconds ahead "
                  "at its present drift (0: only what is wrong now)"),
        Bool("punish_bumps", True, source="assumption", doc="a bump into a wall is wrong"),
        Bool("adversarial", False, source="hrljax (advisor variant)",
             doc="press with p_punish when the robot is right and p_false when it is wrong"),
    ))


JUDGEMENT = ("tolerance_m", "max_heading_deg", "anticipation_s", "punish_bumps")  # what decides "wrong"


def judged_wrong(conduct: Conduct, tolerance_m, max_heading_deg, anticipation_s, punish_bumps):
    """Whether a human with this judgement considers the period wrong (before any randomness)."""
    ahead = jnp.abs(conduct.offset + anticipation_s * conduct.drift)
    off_path = (conduct.deviation > tolerance_m) | (ahead > tolerance_m)
    backwards = conduct.heading_error > jnp.deg2rad(max_heading_deg)
    return off_path | backwards | (conduct.bump & punish_bumps)


@register
class Punisher(Advisor):
    """The simulated joystick user (module docstring); stateless."""

    name = "punisher"
    answers = PUNISHMENTS
    schema = punisher_schema()
    summary = "IT_bf's human observer: punishes wrong wall following with given probabilities"

    def wrong(self, conduct: Conduct, ap):
        """Whether this human considers the period wrong (before any randomness)."""
        return judged_wrong(conduct, *(ap[k] for k in JUDGEMENT))

    def error(self, conduct: Conduct):
        """Whether a fair observer calls the period wrong: the default human's judgement,
        whatever this human's (module docstring); the yardstick of the trial's ``errors``."""
        fair = self.schema.defaults()
        return judged_wrong(conduct, *(fair[k] for k in JUDGEMENT))

    def advise(self, key, astate, conduct: Conduct, ap):
        """``(punished, astate)`` for one control period."""
        wrong = self.wrong(conduct, ap)
        shown = jnp.where(ap["adversarial"], ~wrong, wrong)
        p = jnp.where(shown, ap["p_punish"], ap["p_false"])
        return jax.random.uniform(key, ()) < p, astate
