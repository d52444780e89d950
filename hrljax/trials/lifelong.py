"""Lifelong learning from a human's punishments, lap by lap (IT_bf paper Sec. VI).

The IT_bf robot never stops learning and is never reset: it follows the wall of the hall
lap after lap, the human punishing what looks wrong and putting it back on its way, and
after its training laps it is released into parts of the building it has not seen (Figs.
2-5). ``trial(run_key, params)`` is one such robot: a ``lax.while_loop`` over control
periods that ends when ``laps`` laps of the training map and ``unseen_laps`` laps of the
unseen map are done, or after ``lap_budget`` times the control periods those laps take
at full speed along the path (a robot that cannot get round is stopped there; its
remaining laps have ``completed`` 0).

One control period, in this order:

1. the learner classifies the observation, votes and stores the step (``learner.act``);
2. the environment executes the command (``env.step``);
3. the human judges the period and may punish (``advisor.advise``, a
   :class:`~hrljax.advisors.punisher.Conduct` of the step's ``info``);
4. the learner learns from the reinforcement (``learner.reinforce``);
5. after a punishment the human puts the robot back on the path (``env.relocate``; the
   paper's user takes control with the joystick and places the robot "where user
   considers that the robot is safe"; here that takes no time and nothing is learnt
   from it, as in the paper);
6. a lap is complete when the robot's progress along the path reaches the next multiple
   of the path's length; after the last training lap the robot is put at a random point
   of the unseen map's path. The learner is not told: the items still in its experience
   set (fewer than M) are later chained to the unseen map's first states as if the robot
   had driven there (the paper's robot "was freed" and drove on). That bends at
   most M - 1 updates once per run (9 at the default M); we leave it.

Per-lap metrics (the "episodes" of the results are laps): ``punishments``, ``errors``
(periods a fair observer calls wrong, punished or not: the default human's judgement
whatever this human's, :meth:`~hrljax.advisors.punisher.Punisher.error`; the ground truth
a reader wants beside the noisy reinforcement, the same yardstick for robots taught by
different humans), ``judged_wrong`` (the periods this human considered wrong: ``errors``
for every human who judges as the default one does, more for an anticipating or strict
one), ``bumps``, ``steps``, ``duration_s``, ``completed``,
``unseen`` (1 on the unseen map), ``deviation`` (mean distance from the path, m),
``predicted_tbf_s`` (mean of the ensemble's own Tbf estimate, Eq. 3),
``punishments_training`` and ``punishments_first`` (the punishments of this lap if it is
a training lap / the first lap, for ratios), ``clean_from_here`` (1 on a training lap
from which on, itself included, the robot completed every training lap and was never
punished again in training; the first such lap is the paper's "after N laps ... without
errors"), ``punish_rate`` (per minute) and the learner's metrics (its Fuzzy ART states,
transfers). The laps a robot stopped by ``lap_budget`` never reached have ``completed``
0 and sums of 0 (no punishments because no driving): read them beside ``completed``.

Keys: period t uses ``keys.step_key(keys.stream(run_key, S), t)`` for S = ENV, LEARNER,
ADVISOR; the release onto the unseen map uses the EVAL stream. Nothing depends on a
position in a batch.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from hrljax.advisors.punisher import Conduct
from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.registry import register, require_advisor
from hrljax.core.settings import Float, Int, Schema
from hrljax.core.tree import tree_where
from hrljax.core.types import PUNISHMENTS, MetricSpec, Trace, Trial

SUMS = ("punishments", "errors", "judged_wrong", "bumps", "steps", "deviation", "predicted_tbf_s")
TRIAL_METRICS = (
    MetricSpec("punishments", "episode", "punishments the human gave in the lap", "", -1),
    MetricSpec("errors", "episode", "control periods a fair observer calls wrong (the default human's "
               "judgement, whatever this human's; punished or not)", "", -1),
    MetricSpec("judged_wrong", "episode", "control periods this human considered wrong (punished or not)", "", -1),
    MetricSpec("bumps", "episode", "commands stopped by a wall", "", -1),
    MetricSpec("steps", "episode", "control periods of the lap", "", 0),
    MetricSpec("duration_s", "episode", "time of the lap", "s", -1),
    MetricSpec("completed", "episode", "1 if the lap was completed within the step budget", "", +1, indicator=True),
    MetricSpec("unseen", "episode", "1 if the lap is on the unseen map", "", 0, indicator=True),
    MetricSpec("deviation", "episode", "mean distance from the reference path", "m", -1),
    MetricSpec("predicted_tbf_s", "episode", "mean of the ensemble's estimated time before failure (Eq. 3)", "s", 0),
    MetricSpec("punishments_training", "episode", "punishments if this is a training lap, else 0", "", -1),
    MetricSpec("punishments_first", "episode", "punishments if this is the first lap, else 0", "", -1),
    MetricSpec("clean_from_here", "episode",
               "1 on a training lap after which (itself included) every training lap was completed "
               "and none punished", "", +1, indicator=True),
    MetricSpec("punish_rate", "episode", "punishments per minute in the lap", "1/min", -1),
)
LEARNER_HOOKS = ("act", "reinforce", "lap_summary")
ENV_HOOKS = ("relocate", "start", "path_length", "observe")


class Carry(NamedTuple):
    t: jax.Array
    lap: jax.Array
    laps_on_map: jax.Array
    obs: jax.Array
    es: object
    ls: object
    sums: dict
    summary: dict
    completed: jax.Array


@register
class LifelongTrial(Trial):
    name = "lifelong"
    row = "lap"
    length_settings = ("laps", "unseen_laps", "lap_budget")
    uses_advisor = True
    traces = True
    schema = Schema((
        Int("laps", 8, lo=1, hi=10_000, static=True, source="IT_bf paper Fig. 3 (errors end after about 6 laps)",
            doc="laps of the training map"),
        Int("unseen_laps", 1, lo=0, hi=10_000, static=True, source="IT_bf paper Fig. 5",
            doc="laps of the unseen map after the training laps"),
        Float("lap_budget", 4.0, lo=1.0, hi=1000.0, source="assumption",
              doc="step budget, in multiples of the control periods the laps take at full speed"),
    ))
    summary = "lifelong learning, lap after lap, from a human's punishments (IT_bf Sec. VI)"

    @classmethod
    def row_spans(cls, settings):
        laps, unseen = settings.get("trial.laps"), settings.get("trial.unseen_laps", 0)
        return [(laps + 0.5, laps + unseen + 0.5, "unseen map")] if unseen else []

    @classmethod
    def rows_note(cls, settings, n):
        laps, unseen = settings.get("trial.laps"), settings.get("trial.unseen_laps", 0)
        return f" ({laps} training, {unseen} unseen)" if unseen and n == laps + unseen else ""

    def metric_specs(self, env, learner):
        return TRIAL_METRICS + tuple(learner.metrics)

    def make(self, env, learner, advisor=None, return_state=False, trace_steps=0):
        """``trial(run_key, params)``; with ``trace_steps`` > 0 instead a :class:`Trace`
        that runs that many periods (or until the laps are done) and returns per-period
        arrays ``x, y, punished, unseen, lap, live`` for pictures (the same body, so the same
        run), whole or in segments."""
        missing = [h for h in LEARNER_HOOKS if not callable(getattr(learner, h, None))]
        if missing:
            raise SpecError(f"trial 'lifelong' needs a learner with IT_bf's hooks ({', '.join(missing)} missing): "
                            f"learner {learner.name!r} has none; use learner.name = 'itbf'")
        missing = [h for h in ENV_HOOKS if not callable(getattr(env, h, None))]
        if missing:
            raise SpecError(f"trial 'lifelong' needs an environment with a path to follow: env {env.name!r} "
                            f"has no {', '.join(missing)}; use env.name = 'wall_follow'")
        require_advisor(advisor, PUNISHMENTS, "trial 'lifelong'")
        n_train, n_unseen = int(self.static["laps"]), int(self.static["unseen_laps"])
        n_laps = n_train + n_unseen
        num_actions = env.spec.num_actions

        def body(run_key, p, c: Carry):
            ep, lp, ap = p["env"], p["learner"], p["advisor"]
            dt = ep["control_period_s"]

            def k(stream):
                return keys.step_key(keys.stream(run_key, stream), c.t)

            ls, action, u = learner.act(k(keys.LEARNER), c.ls, c.obs, dt, lp, num_actions)
            # the observations step, relocate and start make are dropped (XLA removes them):
            # the ray casts run once, below, for wherever the robot ends the period
            _, es, _, _, info = env.step(k(keys.ENV), c.es, action, ep)
            conduct = Conduct(info["deviation"], info["heading_error"], info["bump"], info["offset"], info["drift"])
            punished, _ = advisor.advise(k(keys.ADVISOR), (), conduct, ap)
            # the fair observer's yardstick, and this human's own judgement (the same for
            # every human who judges as the default one does)
            error, wrong = advisor.error(conduct), advisor.wrong(conduct, ap)
            ls = learner.reinforce(jax.random.fold_in(k(keys.LEARNER), 1), ls, punished, dt, lp)
            where = es.pos  # where the period ended (and the punishment was given)
            es = tree_where(punished, env.relocate(jax.random.fold_in(k(keys.ENV), 1), es, ep)[1], es)
            here = jnp.arange(n_laps) == c.lap
            values = {"punishments": punished, "errors": error, "judged_wrong": wrong, "bumps": info["bump"],
                      "steps": True, "deviation": info["deviation"], "predicted_tbf_s": u}
            sums = {name: c.sums[name] + jnp.where(here, jnp.asarray(values[name], jnp.float32), 0.0) for name in SUMS}
            done = es.progress >= (c.laps_on_map + 1) * env.path_length(es.map, ep)
            summary = {name: jnp.where(here & done, v, c.summary[name]) for name, v in learner.lap_summary(ls).items()}
            lap = c.lap + done
            record = {"x": where[0], "y": where[1], "punished": punished, "unseen": es.map, "lap": c.lap,
                      "progress": es.progress}
            release = done & (lap == n_train) & (n_unseen > 0)
            start = env.start(keys.step_key(keys.stream(run_key, keys.EVAL), c.t), 1, ep)[1]
            es = tree_where(release, start, es)
            obs = env.observe(es, ep)
            carry = Carry(c.t + 1, lap, jnp.where(release, 0, c.laps_on_map + done), obs, es, ls, sums, summary,
                          c.completed | (here & done))
            return carry, record

        def first(run_key, p):
            ep, lp = p["env"], p["learner"]
            obs, es = env.reset(keys.stream(run_key, keys.ENV), ep)
            ls = learner.init(keys.stream(run_key, keys.INIT), env.spec, lp, env.obs_size)
            zeros = jnp.zeros(n_laps, jnp.float32)
            summary = {name: zeros for name in learner.lap_summary(ls)}
            return Carry(jnp.int32(0), jnp.int32(0), jnp.int32(0), obs, es, ls, {n: zeros for n in SUMS},
                         summary, jnp.zeros(n_laps, bool))

        def budget(p):
            ep = p["env"]
            per_lap = [env.path_length(m, ep) / (ep["speed_m_s"] * ep["control_period_s"]) for m in (0, 1)]
            return p["trial"]["lap_budget"] * (n_train * per_lap[0] + n_unseen * per_lap[1])

        if trace_steps:
            def segment(run_key, p, c, length):
                cap = budget(p)

                def scan_body(c, _):
                    live = (c.lap < n_laps) & (c.t < cap)
                    new, rec = body(run_key, p, c)
                    return tree_where(live, new, c), {**rec, "live": live}

                return lax.scan(scan_body, c, None, length=length)

            return Trace(first, segment, int(trace_steps))

        def trial(run_key, p):
            cap = budget(p)
            c = lax.while_loop(lambda c: (c.lap < n_laps) & (c.t < cap), lambda c: body(run_key, p, c)[0],
                               first(run_key, p))
            final = learner.lap_summary(c.ls)
            summary = {name: jnp.where(c.completed, v, final[name]) for name, v in c.summary.items()}
            metrics = self.lap_metrics(c.sums, c.completed, p["env"]["control_period_s"], n_train)
            metrics = {**metrics, **summary}
            metrics = {name: v.astype(jnp.float32) for name, v in metrics.items()}
            return (metrics, c.ls) if return_state else metrics

        return trial

    @staticmethod
    def lap_metrics(sums, completed, dt, n_train):
        """The per-lap metrics from the per-lap sums (module docstring)."""
        n_laps = completed.shape[0]
        steps = sums["steps"]
        duration = steps * dt
        lap = jnp.arange(n_laps)
        training = lap < n_train
        pun = sums["punishments"]

        def from_here(x):  # the sum over this and the later training laps
            return jnp.cumsum(jnp.where(training, x, 0.0)[::-1])[::-1]

        # A lap the step budget cut short, or never reached, has no punishments but is not clean.
        clean = training & (from_here(pun) == 0) & (from_here(1.0 - completed.astype(jnp.float32)) == 0)

        return {
            "punishments": pun, "errors": sums["errors"], "judged_wrong": sums["judged_wrong"], "bumps": sums["bumps"],
            "steps": steps,
            "duration_s": duration, "completed": completed.astype(jnp.float32),
            "unseen": (~training).astype(jnp.float32),
            "deviation": sums["deviation"] / jnp.maximum(steps, 1.0),
            "predicted_tbf_s": sums["predicted_tbf_s"] / jnp.maximum(steps, 1.0),
            "punishments_training": jnp.where(training, pun, 0.0),
            "punishments_first": jnp.where(lap == 0, pun, 0.0),
            "clean_from_here": clean.astype(jnp.float32),
            "punish_rate": pun / jnp.maximum(duration / 60.0, 1e-9),
        }
