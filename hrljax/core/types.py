"""The functional contracts shared by every environment, learner, advisor and trial.

Components are *stateless* Python objects built once per compiled program from their
static settings; everything that varies between runs (state, keys, dynamic settings)
is passed in and returned as pytrees, so a whole experiment is ``jit(vmap(trial))``.
The shapes follow gymnax (env params explicit) and optax (pairs of pure functions):

    obs, state = env.reset(key, params)
    obs, state, reward, done, info = env.step(key, state, action, params)
    env.action_mask(state, params) -> bool[num_actions]

    lstate = learner.init(key, env.spec, hp)
    lstate = learner.begin_episode(key, lstate, ctx, hp)
    action, greedy = learner.act(key, lstate, obs, mask, hp)
    lstate = learner.update(lstate, transition, hp)   # no-op when transition.valid is False
    lstate, metrics = learner.end_episode(key, lstate, ctx, episode_metrics, hp)

    astate = advisor.init(key, aparams)
    advice, astate = advisor.advise(key, astate, context, aparams)

``params``/``hp``/``aparams`` are plain dicts of scalar arrays, one entry per dynamic
setting of the component (see :mod:`hrljax.core.settings`); static settings live on
the object as ``self.static``.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import jax
import numpy as np

from hrljax.core.settings import Schema

Params = Mapping[str, jax.Array]


@dataclass(frozen=True)
class EnvSpec:
    """What a learner needs to know of an environment to size its tables (or its
    network: ``obs_shape`` is the shape of an observation that is not a state index)."""

    num_states: int
    num_actions: int
    obs_shape: tuple[int, ...] = ()


@dataclass(frozen=True)
class MetricSpec:
    """One per-episode metric: how it is made from per-step values and what it means.

    ``agg`` is ``"sum"`` (summed over the steps taken), ``"last"`` (its value at the
    episode's last step) or ``"episode"`` (produced once per episode by a learner).
    ``better`` is +1 where higher is better, -1 where lower is, 0 where neither.
    ``indicator`` marks a metric whose every value is 0 or 1 by construction (did it succeed,
    was the policy optimal at the test): read over one row, its mean over runs is a share of
    runs, and the tables give it the exact binomial interval.
    """

    name: str
    agg: str
    doc: str
    unit: str = ""
    better: int = 0
    indicator: bool = False


class Transition(NamedTuple):
    """One step seen by a learner's ``update``.

    ``next_action`` and ``next_greedy`` are the action already chosen in ``next_obs``
    and whether it was greedy (Watkins' trace cut needs them; one-step learners ignore
    them). ``terminal`` means the episode ended in a true terminal state (no
    bootstrap); a time-limit ending is ``truncated`` and bootstraps. Episodes are
    fixed-length scans: after an episode ends the trial keeps calling ``update`` with
    ``valid = False``, which must leave the learner state unchanged (cheaply: a learner
    should gate its writes, not copy its whole state).
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminal: jax.Array
    truncated: jax.Array
    next_action: jax.Array
    next_greedy: jax.Array
    next_mask: jax.Array
    valid: jax.Array


class EpisodeContext(NamedTuple):
    """Where in the run an episode sits (0-based ``index`` of ``total``)."""

    index: jax.Array
    total: int


class Component:
    """Base of every registered component.

    Subclasses set ``kind``, ``name`` and ``schema`` and receive their resolved static
    settings as ``self.static``. ``resolve_static`` may fill in static settings that
    are derived from the grid (for instance a buffer length from the largest decay rate
    swept) before the object is built.
    """

    kind: ClassVar[str] = ""
    name: ClassVar[str] = ""
    schema: ClassVar[Schema] = Schema()
    summary: ClassVar[str] = ""

    def __init__(self, static: Mapping[str, Any] | None = None):
        merged = {s.name: s.default for s in self.schema if s.static}
        merged.update(static or {})
        self.static = merged

    @classmethod
    def build(cls, static: Mapping[str, Any]) -> "Component":
        """The object for these static settings (a backend switch may pick a subclass)."""
        return cls(static)

    @classmethod
    def resolve_static(cls, static: dict[str, Any], dynamic_values: Mapping[str, list]) -> dict[str, Any]:
        """Derived static settings. ``dynamic_values`` maps each dynamic setting to every
        value it takes in this program's cells. Default: nothing derived."""
        return static

    @classmethod
    def cell_notes(cls, settings: Mapping[str, Any]) -> list[str]:
        """What the user should hear (``hrljax show`` and ``run`` print it) about a cell whose
        settings of other kinds change what this component's mean; ``settings`` holds every
        setting of the cell, dotted (``"trial.episodes"``). Default: nothing."""
        return []

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.static})"


class Env(Component, abc.ABC):
    kind = "env"
    metrics: ClassVar[tuple[MetricSpec, ...]] = ()
    # None, or a method ``probes(key, params) -> (obs[P, ...], best_action[P])``: observations
    # on which a learned policy is tested (the episodic trial's ``precision`` and ``optimal``)
    probes: ClassVar = None
    # None, or the most runs one compiled program may carry (an env whose physics keeps one
    # pool for the whole batch, as MuJoCo Warp's contacts); the engine cuts its chunks to it
    max_runs_per_program: int | None = None
    # False where the simulated human's view (TeacherView.unsure) is never unsure (the kitchen's
    # human knows the recipe), so an advisor's setting for unsure moments changes nothing
    teacher_can_be_unsure: ClassVar[bool] = True
    # its settings that set how long an episode may be (a horizon: a paper's times and rewards
    # were measured against its own), as Trial.length_settings those of a run
    length_settings: ClassVar[tuple[str, ...]] = ()

    @property
    @abc.abstractmethod
    def spec(self) -> EnvSpec: ...

    @abc.abstractmethod
    def reset(self, key, params): ...

    @abc.abstractmethod
    def step(self, key, state, action, params): ...

    @abc.abstractmethod
    def action_mask(self, state, params): ...


class Learner(Component):
    """A learner. One that consults a simulated human sets ``uses_advisor`` and gets the
    advisor object through ``bind``; the trial then also passes the advisor's dynamic
    settings to every hook as ``hp["advisor"]``.

    The episodic trial picks the next action before ``update`` (``Transition.next_action``:
    SARSA-style and trace-cutting learners need it). A learner whose update ignores it and
    whose paper acts with the updated weights (the table-balancing DQN, Fig. 5) sets
    ``acts_after_update``: the trial then updates first and picks the next action after,
    with the same key, and ``next_action``/``next_greedy`` hold nothing meaningful.

    The contract every learner implements (pure functions of one run; the engine vmaps them):

    * ``init(key, spec: EnvSpec, hp) -> state``: the learner's state (a pytree of arrays)
      before the first episode; ``hp`` holds the learner's dynamic settings.
    * ``act(key, state, obs, mask, hp) -> (action, was_greedy)``: the action taken in ``obs``
      among the legal ones of ``mask`` (int32), and whether it was the greedy choice (bool;
      Watkins' trace cut reads it).
    * ``update(state, transition: Transition, hp) -> state``: one step of learning; it must
      leave ``state`` unchanged where ``transition.valid`` is False.
    * optional: ``begin_episode``/``end_episode`` (below; ``end_episode`` may return
      per-episode metrics declared in ``metrics``), ``greedy`` (the learned policy's action,
      for figures) and ``bind`` (the advisor)."""

    kind = "learner"
    metrics: ClassVar[tuple[MetricSpec, ...]] = ()
    uses_advisor: ClassVar[bool] = False
    acts_after_update: ClassVar[bool] = False

    def bind(self, advisor: "Advisor | None") -> "Learner":
        """This learner with ``advisor`` attached (learners without one ignore it)."""
        return self

    def greedy(self, lstate, obs, mask):
        """The action the learned policy takes in ``obs`` (for pictures of learned behaviour)."""
        from hrljax.core.errors import SpecError

        raise SpecError(f"learner {self.name} cannot report a greedy policy")

    def begin_episode(self, key, lstate, ctx: EpisodeContext, hp):
        return lstate

    def end_episode(self, key, lstate, ctx: EpisodeContext, episode_metrics, hp):
        return lstate, {}


# What an advisor's ``advise`` answers (``Advisor.answers``), one protocol per paper's human:
LINGUISTIC_ANSWERS = "CQ(lambda)'s linguistic commands (Centre/Swing Control per axis)"
MINT_ANSWERS = "MINT-RL's channels (suggestions, rejections, feedback, subgoals, state changes)"
PUNISHMENTS = "IT_bf's punishments of wrong wall following"


class Advisor(Component):
    kind = "advisor"
    # what ``advise`` answers, which the learner or trial that consults the advisor must read
    # (``hrljax.core.registry.require_advisor`` checks it before anything is traced)
    answers: ClassVar[str] = ""

    def init(self, key, aparams):
        """The advisor's state; a stateless advisor (the default) keeps none."""
        del key, aparams
        return ()


class Trace:
    """A run's course, period by period: ``trace(run_key, params)`` all ``steps`` periods in
    one program, or :meth:`segments`, ``every`` periods a program until the run is done, which
    a caller between them may stop (Ctrl-C) and which ends where the run ends. ``first(run_key,
    p)`` is the run's starting carry, ``segment(run_key, p, carry, length)`` runs ``length``
    periods and returns ``(carry, records)``, per-period arrays with a boolean ``live`` (false
    once the run is over)."""

    def __init__(self, first, segment, steps: int):
        self.first, self.segment, self.steps = first, segment, steps

    def __call__(self, run_key, p):
        return self.segment(run_key, p, self.first(run_key, p), self.steps)[1]

    def segments(self, run_key, p, every: int = 1000):
        """The records of up to ``steps`` periods, ``every`` periods at a time, concatenated;
        the same records as the whole program's first periods."""
        every = max(1, min(every, self.steps))
        start = jax.jit(self.first)
        step = jax.jit(self.segment, static_argnums=3)
        c, parts, done = start(run_key, p), [], 0
        while done < self.steps:
            c, recs = step(run_key, p, c, min(every, self.steps - done))
            parts.append(jax.tree.map(np.asarray, recs))
            done += len(parts[-1]["live"])
            if not parts[-1]["live"][-1]:  # the run is over: the rest would be dead periods
                break
        return {k: np.concatenate([r[k] for r in parts]) for k in parts[0]}


class Trial(Component, abc.ABC):
    kind = "trial"
    traces: ClassVar[bool] = False  # make(..., trace_steps=N) returns a Trace of a run's course (trajectory figures)
    # None, or a method ``segments(env, learner, advisor, every) -> (init, segment, length)``
    # that cuts a run into pieces of ``length`` <= ``every`` episodes with the same numbers, so
    # the runner can save runs in progress (``experiment.checkpoint_every``; EpisodicTrial)
    segments: ClassVar = None
    row: ClassVar[str] = "episode"  # what one row of its metrics is, for figures' axes ("lap": LifelongTrial)
    # its settings that set how long a run is (against which a paper's number was measured)
    length_settings: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def row_spans(cls, settings: Mapping[str, Any]) -> list[tuple[float, float, str]]:
        """Stretches of rows that figures shade and name, ``(from, to, label)`` on the rows'
        axis (LifelongTrial: the unseen map's laps). Default: none."""
        return []

    @classmethod
    def rows_note(cls, settings: Mapping[str, Any], n: int) -> str:
        """What ``n`` rows of this trial's metrics hold where their count alone would mislead
        (appended to "n laps" in the tables; LifelongTrial: training and unseen laps)."""
        return ""

    @property
    def episodes_per_row(self) -> int:
        """Episodes that one row of the trial's metrics stands for (its ``steps`` are a mean
        over them); 1 unless the trial stores blocks of episodes."""
        return 1

    @abc.abstractmethod
    def metric_specs(self, env: Env, learner: Learner) -> tuple[MetricSpec, ...]: ...

    @abc.abstractmethod
    def make(self, env: Env, learner: Learner, advisor: Advisor | None, return_state: bool = False):
        """Return ``trial(key, params) -> dict[str, f32[episodes]]`` (pure, jittable),
        ``params`` being ``{"env": ..., "learner": ..., "advisor": ..., "trial": ...}``;
        with ``return_state`` it returns ``(metrics, final learner state)``."""
