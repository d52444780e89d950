"""CQ(lambda): Q(lambda) that asks a human advisor when its success rate is low (CQ paper).

CQ paper Secs. 3-4 and Figs. 1, 3 and 10. Underneath is Watkins' Q(lambda) exactly as
:class:`hrljax.learners.q_lambda.QLambda` implements it (this class calls its ``init``,
``begin_episode``, ``act`` and ``update``; nothing of the update is repeated here). On
top, once per episode:

Mode decision (Eqs. 4-6), before the episode starts. With ``S_i = 1`` iff ``R_i > R-bar``
(Eq. 5, ``success_reward``) and the moving average over the ``N = window`` most recent
episodes

    L_ave = (S_{n-N} + ... + S_{n-1}) / N                                        (Eq. 4)

the episode is *semi-autonomous* iff ``L_ave < Lambda`` (Eq. 6, ``performance_threshold``),
strictly, as Eq. 6 and Fig. 3 write it ("If L_ave < Lambda"). Sec. 3's wording ("L_ave
greater than Lambda indicates that the robot's learning performance is high, otherwise,
human intervention is allowed") and Fig. 10's step 4 ("L_ave <= Lambda") would also ask
at ``L_ave = Lambda``, which with N = 5 and Lambda = 0.6 is three successes out of five
(exact in float32); we follow the equation, so three successes keep the robot
autonomous (with fixed Lambda; the adaptive mode follows Fig. 10's own tests). Episodes
``1..K`` (``forced_autonomous``, footnote 4) are always autonomous.
Fig. 3 initialises ``L_ave = 0``: episodes before the first count as failures (this
matters only when ``K < N``). In a semi-autonomous episode the advisor is asked once, at
the start, and its linguistic commands change the Q table; otherwise the advisor is not
consulted at all (``lax.cond``; its state does not move).

Reading: advice at the start of the episode. Fig. 3 puts "utilize HA's linguistic
suggestions to change the Q(s,a) values" inside the step loop, but the bag is shaken in
seconds and the human cannot follow it (Sec. 1: "it is not possible to stop the robot arm
in a particular state and let the human intervene"; Sec. 6: the interface gives "'hints'
at the beginning of the learning episode rather than guiding the robot during the whole
episode"). So the commands are applied to Q once, when the episode begins, and the
episode then runs Q(lambda) on the changed table.

Reading: exploration in a semi-autonomous episode. Sec. 4.4 uses epsilon = 0.1 "for the
first 45 learning episodes" and 0 for the last five, with no exception for advised
episodes, so a semi-autonomous episode uses the same schedule as an autonomous one (and
with the *keep current* advisor CQ(lambda) is then Q(lambda) run for run, bit for bit).
Fig. 3's layout ("If ... Semi-Autonomous: utilize HA's suggestions ..., Else, choose
a_{t+1} ... greedy (or epsilon-greedy)") can also be read as "no exploration while
advised"; ``greedy_when_advised = true`` is that reading.

Linguistic commands (Sec. 4.3). One piece of advice is a 2 x 3 grid of options (Centre /
Swing x X, Y, Z; see :mod:`hrljax.advisors.linguistic`), each one of significantly
decrease / slightly decrease / keep / slightly increase / significantly increase, i.e. a
fraction ``c`` in ``(-significant, -slight, 0, +slight, +significant)`` = (-50 %, -10 %,
0, +10 %, +50 %). A command with ``c != 0`` changes every pair it names:

    Q(s, a) <- Q(s, a) + c * max(|Q(s, a)|, advice_floor)

* Swing Control for axis k: the six pairs ``(s, mirror(s))`` of the six states s on axis
  k, moves to the mirror position. Sec. 4.3's sentence says the option "increases all six
  Q state-action value pairs of moving back to the center ... while keeping current the
  state-action values of moving back to the center", which contradicts itself; the first
  "moving back to the center" is read as a slip for "moving to the mirror position"
  because (1) Swing Control is introduced as changing "the likelihood of a move to a
  state's mirror position or a move to the center position", to make the robot "perform a
  longer sequence of actions over a specific axis by decreasing the likelihood of moving
  to the center", i.e. it trades mirror moves against returns; (2) each axis state has
  exactly one mirror move, so "all six" pairs per axis are the mirror moves; (3) Sec. 5
  uses it that way: *Significantly Increase Swings* on Y "will make the robot move mostly
  over the left-right axis", *Keep Current* on X lets it "'prefer' moving back to the
  center position" (with Centre +10 %), and *Significantly Decrease Swings* on Z "will
  contribute for moving back to the center", i.e. to "escape" the vertical states. The
  second half ("keeping current ... moving back to the center") is then literal: Swing
  Control leaves the returns to the centre alone.
* Centre Control for axis k, ``centre_control = "outward"`` (default): the six pairs
  ``(centre, s)`` for the states s on axis k, exactly Sec. 4.3's "Q values of state-action
  pairs from the center position to any of the possible six states located over the
  chosen axis", which the issue asks for. ``centre_control = "return"``: the six pairs
  ``(s, centre)``, moves from axis k's states back to the centre. This second reading is
  offered because Sec. 5 justifies its Centre options only in terms of returns: X
  *Slightly Increase* "causes it to 'prefer' moving back to the center position", Z
  *Significantly Increase* because "moving back to the center rather than moving to one
  of the mirror vertical states will allow the robot to 'escape'"; under the outward
  reading the same expert options raise the value of going *into* Z from the centre by
  50 % and lower that of going into Y by 10 %, against the strategy's stated aim. The
  paper cannot be made consistent on this point; the grid axis lets both be run.

  Both readings make the Centre and Swing pairs disjoint, so the order in which the six
  commands are applied does not matter.

Reading: zero and negative entries. Q starts at 0 (Fig. 3) and Eq. 7's rewards are
non-negative, so until the robot has been rewarded after a pair most entries are 0, and
a literal ``Q <- (1 + c) Q`` leaves them at 0: advice about a move the robot has no value
for yet does nothing. Q(lambda) can also drive entries slightly negative (a traced pair
shares a negative TD error). The change is therefore written ``Q + c |Q|``: identical to
``(1 + c) Q`` for ``Q >= 0`` (the paper's rule), and for ``Q < 0`` it still moves the
value in the direction the option names ("increase" makes the move more likely), whereas
``(1 + c) Q`` would invert the human's intent. ``advice_floor`` (reward units, default
0 = the paper's relative rule) optionally gives zero and small entries a minimum step
``c * advice_floor``, so that advice also acts on moves not yet valued; it is a grid axis
for sensitivity studies, not part of the paper.

Adaptive Lambda (Fig. 10, ``adaptive = true``). Phases:

1. *init*: the K forced-autonomous episodes; at their end, with the L_ave they give,
2. set ``Lambda = (1 + L_ave) / 2`` and enter *semi-autonomous*. The extracted text reads
   "(1 L_ave)/2", the operator lost; "+" is the reading that does what the step says
   ("so the system immediately converts to Semi-Autonomous": the midpoint between L_ave
   and 1 exceeds L_ave whenever L_ave < 1, while (1 - L_ave)/2 would not for L_ave > 1/3).
3. *semi-autonomous* (advised every episode): when ``L_ave >= Lambda`` go to 4; else if
   L_ave has *converged* go to 5.
4. *autonomous*: when ``L_ave <= Lambda`` or L_ave has converged (the "local minimum"),
   go to 2.
5. *stop*: the adaptation ends and the robot asks no more (advice that no longer moves
   L_ave is not worth the human's time); ``lambda_threshold`` keeps the last value.

"Converged" is Fig. 10's note, "the variability of L_ave falls below some epsilon": the
range (max - min) of L_ave over the last N episodes of the current phase is below
``adapt_epsilon``, tested only once the phase has lasted N episodes (else a phase would
inherit the flat L_ave of the phase before it and end at once). L_ave moves in steps of
1/N, so the default epsilon 0.1 (< 1/5) means "unchanged for N episodes". Transitions
are taken at the end of an episode, after its success is counted; the next episode's
decision uses the new phase and Lambda.

Back-up procedure (Conclusions, ``backup = true``). "In the case of ineffective
(unhelpful) learning episodes the robot will reject the human suggestions and revert to
an autonomous mode ... perform a 'back up procedure', erase the inadequate human
suggestion, and continue from there." Reading: after a semi-autonomous episode whose
reward is below the mean reward of the N episodes that preceded it (the performance that
made the robot ask; a reward comparison because L_ave moves by at most 1/N per episode),
the change the advice made to Q at the start of the episode is subtracted again; what Q
learned during the episode is kept ("continue from there"). The next ``backup_cooldown``
episodes are then autonomous ("revert to an autonomous mode"), after which Eq. 6 decides
again. The paper's further step ("compare its performance to that of the human and ...
choose the best policy") is not modelled.

Per-episode metrics: ``advised`` (the episode was semi-autonomous), ``answered`` (the
advice changed at least one command from *keep*), ``l_ave`` and ``lambda_threshold`` (the
values the decision compared), ``backup`` (the advice was reverted after the episode) and
``adapt_phase`` (Fig. 10 phase of the decision: 0 init, 1 semi-autonomous, 2 autonomous,
3 stop; 0 throughout when Lambda is fixed).

The linguistic commands name the bag-shaking grid (centre, mirror, axes), so this learner
runs on a 19-state environment laid out as :mod:`hrljax.envs.bag_shake.grid`.
"""

from __future__ import annotations

import copy
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax import lax

from hrljax.advisors import linguistic as ling
from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.numerics import fsum
from hrljax.core.registry import register, require_advisor
from hrljax.core.settings import Bool, Choice, Float, Int, Prob, Schema, merge_schemas
from hrljax.core.types import LINGUISTIC_ANSWERS, EnvSpec, MetricSpec
from hrljax.envs.bag_shake import grid
from hrljax.learners.q_lambda import QLambda, QLambdaState, q_lambda_schema

MAX_WINDOW = 64  # largest N; also the window buffer when window_capacity is not resolved
CENTRE_READINGS = ("outward", "return")
OUTWARD, RETURN = range(len(CENTRE_READINGS))
INIT_PHASE, SA_PHASE, AUTO_PHASE, STOP_PHASE = range(4)


def _command_masks() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs each command names, as bool[3 axes, S, A]: centre outward, centre return, swing."""
    outward = np.zeros((3, grid.NUM_STATES, grid.NUM_ACTIONS), bool)
    back = np.zeros_like(outward)
    swing = np.zeros_like(outward)
    for s in range(1, grid.NUM_STATES):
        k = grid.AXIS[s]
        outward[k, grid.CENTRE, s] = True
        back[k, s, grid.CENTRE] = True
        swing[k, s, grid.MIRROR[s]] = True
    assert (outward | back | swing)[:, ~grid.LEGAL].sum() == 0
    return outward, back, swing


CENTRE_OUTWARD_MASK, CENTRE_RETURN_MASK, SWING_MASK = _command_masks()


def cq_lambda_schema() -> Schema:
    paper = "CQ paper"
    own = Schema((
        Int("window", 5, lo=1, hi=MAX_WINDOW, source=f"{paper} Eq. 4, footnote 2",
            doc="N: episodes in the moving average L_ave of success"),
        Int("window_capacity", 0, lo=0, hi=MAX_WINDOW, static=True, source="numerics",
            doc="length of the episode-history buffer; 0 sizes it from the largest window in the grid"),
        Float("success_reward", 20.0, source=f"{paper} Eq. 5",
              doc="R-bar: an episode is a success iff its reward exceeds this"),
        Prob("performance_threshold", 0.6, source=f"{paper} Secs. 3, 4.4",
             doc="Lambda: ask for advice iff L_ave < Lambda (Eq. 6); unused if adaptive (Fig. 10 sets "
                 "Lambda = (1 + L_ave)/2 whenever a semi-autonomous phase starts; none is asked before the first)"),
        Int("forced_autonomous", 10, lo=0, hi=1_000_000, source=f"{paper} footnote 4",
            doc="K: the first K episodes are autonomous whatever L_ave"),
        Bool("adaptive", False, source=f"{paper} Fig. 10",
             doc="move Lambda with the adaptive method of Fig. 10"),
        Float("adapt_epsilon", 0.1, lo=0.0, lo_open=True, source="assumption (Fig. 10 gives none)",
              doc="convergence of Fig. 10: range of L_ave over the last N episodes of a phase below this"),
        Bool("backup", False, source=f"{paper} Sec. 7",
             doc="revert the advice's change to Q after an advised episode that did worse"),
        Int("backup_cooldown", 1, lo=0, hi=1_000_000, source=f"{paper} Sec. 7 ('revert to an autonomous mode')",
            doc="autonomous episodes forced after a back-up"),
        Float("significant", 0.5, lo=0.0, source=f"{paper} Sec. 4.3",
              doc="fraction of 'significantly increase/decrease' (50 %)"),
        Float("slight", 0.1, lo=0.0, source=f"{paper} Sec. 4.3",
              doc="fraction of 'slightly increase/decrease' (10 %)"),
        Float("advice_floor", 0.0, lo=0.0, source="assumption (0: the paper's relative rule)",
              doc="smallest |Q| a command scales, so it also acts on zero entries (reward units)"),
        Choice("centre_control", "outward", CENTRE_READINGS, source=f"{paper} Sec. 4.3 (outward), Sec. 5 (return)",
               doc="pairs of Centre Control: centre -> axis states (Sec. 4.3) or axis states -> centre"),
        Bool("greedy_when_advised", False, source="reading of Fig. 3 (off: Sec. 4.4's schedule)",
             doc="run semi-autonomous episodes greedily (epsilon 0)"),
    ))
    return merge_schemas(q_lambda_schema(), own)


@struct.dataclass
class CQLambdaState:
    ql: QLambdaState
    astate: Any  # the advisor's state
    rewards: jax.Array  # f32[W] rewards of the last W episodes, most recent first (0 before the first)
    lave_hist: jax.Array  # f32[W] L_ave after each of the last W episodes, most recent first
    threshold: jax.Array  # f32, Lambda now
    phase: jax.Array  # int32, Fig. 10 phase (INIT_PHASE while Lambda is fixed)
    phase_len: jax.Array  # int32, episodes completed in the current phase
    cooldown: jax.Array  # int32, autonomous episodes still forced by a back-up
    advised: jax.Array  # bool, this episode is semi-autonomous
    answered: jax.Array  # bool, this episode's advice changed a command
    advice_delta: jax.Array  # f32[S, A], what this episode's advice added to Q


def apply_commands(q, advice, hp):
    """Q after the linguistic commands ``advice`` (int32[2, 3]) and the change made.

    Returns ``(q_new, delta)`` with ``q_new = q + delta`` on the named pairs and ``q``
    bit for bit elsewhere (see the module docstring for the rule).
    """
    sig, slight = hp["significant"], hp["slight"]
    fractions = jnp.stack([-sig, -slight, jnp.zeros_like(sig), slight, sig]).astype(jnp.float32)
    c = fractions[advice]  # f32[2, 3]
    active = advice != ling.KEEP
    centre_mask = jnp.where(hp["centre_control"] == RETURN, CENTRE_RETURN_MASK, CENTRE_OUTWARD_MASK)
    masks = jnp.stack([centre_mask, jnp.asarray(SWING_MASK)])  # bool[2, 3, S, A]
    named = masks & active[:, :, None, None]
    frac = jnp.sum(jnp.where(named, c[:, :, None, None], 0.0), axis=(0, 1))
    touched = jnp.any(named, axis=(0, 1))
    delta = jnp.where(touched, frac * jnp.maximum(jnp.abs(q), hp["advice_floor"]), 0.0)
    return jnp.where(touched, q + delta, q), delta


def moving_success(rewards, hp, seen):
    """L_ave of Eq. 4 over the first ``window`` entries of ``rewards`` (most recent first), of
    which the ``seen`` episodes run so far are rewards: the rest, episodes before the first,
    count as failures (Fig. 3: "Initialize L_ave = 0"), whatever R-bar (a negative one made
    the buffer's zeros successes)."""
    slots = jnp.arange(rewards.shape[0])
    in_window = (slots < hp["window"]) & (slots < seen)
    wins = in_window & (rewards > hp["success_reward"])  # S_i of Eq. 5
    return jnp.sum(wins.astype(jnp.float32)) / jnp.asarray(hp["window"], jnp.float32)


def _flag(x):
    return jnp.asarray(x, jnp.bool_)


def _push(buffer, value):
    return jnp.roll(buffer, 1).at[0].set(value)


@register
class CQLambda(QLambda):
    """CQ(lambda) over Watkins' Q(lambda) (see module docstring)."""

    name = "cq_lambda"
    schema = cq_lambda_schema()
    summary = "Q(lambda) that asks a linguistic advisor when L_ave < Lambda (CQ paper Figs. 3, 10)"
    uses_advisor = True
    metrics = (
        MetricSpec("advised", "episode", "the episode was semi-autonomous (the advisor was asked)", "", 0, indicator=True),
        MetricSpec("answered", "episode", "the advice changed at least one command from keep", "", 0, indicator=True),
        MetricSpec("l_ave", "episode", "L_ave of Eq. 4 that the mode decision used", "", +1),
        MetricSpec("lambda_threshold", "episode", "Lambda that the mode decision used (Eq. 6, Fig. 10; adaptive: "
                   "performance_threshold until the first semi-autonomous phase sets it, which no decision reads)", "", 0),
        MetricSpec("backup", "episode", "the back-up procedure reverted this episode's advice", "", 0, indicator=True),
        MetricSpec("adapt_phase", "episode", "Fig. 10 phase: 0 init, 1 semi-autonomous, 2 autonomous, 3 stop", "", 0),
    )

    advisor = None

    @classmethod
    def cell_notes(cls, settings):
        notes = super().cell_notes(settings)
        episodes, forced = settings.get("trial.episodes"), settings["learner.forced_autonomous"]
        if episodes is not None and forced >= episodes > 0:  # wants_advice: episode index >= K
            notes.append(f"learner.forced_autonomous = {forced} covers all trial.episodes = {episodes}: the "
                         "advisor is never asked: every episode is autonomous, whatever the advisor")
        return notes

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        static = super().resolve_static(static, dynamic_values)
        largest = max(int(v) for v in dynamic_values.get("window", [5]))
        cap = int(static.get("window_capacity", 0))
        if cap == 0:
            return dict(static, window_capacity=largest)
        if cap < largest:
            raise SpecError(
                f"learner.window_capacity = {cap} is smaller than the largest learner.window "
                f"in the grid ({largest}); leave window_capacity at 0 to size it automatically"
            )
        return static

    def window_capacity(self) -> int:
        return int(self.static.get("window_capacity", 0)) or MAX_WINDOW

    def bind(self, advisor):
        require_advisor(advisor, LINGUISTIC_ANSWERS, "learner cq_lambda")
        bound = copy.copy(self)
        bound.advisor = advisor
        return bound

    # -- contract -----------------------------------------------------------------
    def init(self, key, spec: EnvSpec, hp) -> CQLambdaState:
        if self.advisor is None:
            raise SpecError("cq_lambda has no advisor: call learner.bind(advisor) first")
        if (spec.num_states, spec.num_actions) != (grid.NUM_STATES, grid.NUM_ACTIONS):
            raise SpecError(
                f"cq_lambda's linguistic commands name the 19-state bag-shaking grid; this "
                f"environment has {spec.num_states} states and {spec.num_actions} actions"
            )
        ql = super().init(key, spec, hp)
        w = self.window_capacity()
        adaptive_now = _flag(hp["adaptive"]) & (hp["forced_autonomous"] == 0)  # Fig. 10 with no init phase
        return CQLambdaState(
            ql=ql,
            astate=self.advisor.init(keys.stream(key, keys.ADVISOR), hp["advisor"]),
            rewards=jnp.zeros(w, jnp.float32),
            lave_hist=jnp.zeros(w, jnp.float32),
            threshold=jnp.where(adaptive_now, 0.5, hp["performance_threshold"]).astype(jnp.float32),
            phase=jnp.where(adaptive_now, SA_PHASE, INIT_PHASE).astype(jnp.int32),
            phase_len=jnp.int32(0),
            cooldown=jnp.int32(0),
            advised=jnp.bool_(False),
            answered=jnp.bool_(False),
            advice_delta=jnp.zeros_like(ql.q),
        )

    def wants_advice(self, cs: CQLambdaState, index, hp):
        """Eq. 6 with footnote 4's forced episodes, Fig. 10's phases and the back-up's cool-down."""
        below = moving_success(cs.rewards, hp, index) < cs.threshold
        phase_ok = ~_flag(hp["adaptive"]) | (cs.phase == SA_PHASE)
        return (index >= hp["forced_autonomous"]) & below & phase_ok & (cs.cooldown == 0)

    def begin_episode(self, key, cs: CQLambdaState, ctx, hp):
        semi = self.wants_advice(cs, ctx.index, hp)
        context = ling.AdviceContext(
            episode=jnp.asarray(ctx.index, jnp.int32),
            l_ave=moving_success(cs.rewards, hp, ctx.index),
            threshold=cs.threshold,
            last_reward=cs.rewards[0],
        )

        def consult(astate):
            advice, astate = self.advisor.advise(key, astate, context, hp["advisor"])
            return jnp.asarray(advice, jnp.int32).reshape(ling.ADVICE_SHAPE), astate

        def skip(astate):
            return jnp.full(ling.ADVICE_SHAPE, ling.KEEP, jnp.int32), astate

        advice, astate = lax.cond(semi, consult, skip, cs.astate)
        q, delta = apply_commands(cs.ql.q, advice, hp)
        ql = super().begin_episode(key, cs.ql.replace(q=q), ctx, hp)
        greedy = semi & _flag(hp["greedy_when_advised"])
        ql = ql.replace(epsilon=jnp.where(greedy, 0.0, ql.epsilon).astype(jnp.float32))
        return cs.replace(
            ql=ql,
            astate=astate,
            advised=semi,
            answered=jnp.any(advice != ling.KEEP),
            advice_delta=delta,
            cooldown=jnp.maximum(cs.cooldown - 1, 0),
        )

    def act(self, key, cs: CQLambdaState, obs, mask, hp):
        return super().act(key, cs.ql, obs, mask, hp)

    def greedy(self, cs: CQLambdaState, obs, mask):
        return super().greedy(cs.ql, obs, mask)

    def update(self, cs: CQLambdaState, tr, hp) -> CQLambdaState:
        return cs.replace(ql=super().update(cs.ql, tr, hp))

    def end_episode(self, key, cs: CQLambdaState, ctx, episode_metrics, hp):
        reward = jnp.asarray(episode_metrics["reward"], jnp.float32)
        l_used = moving_success(cs.rewards, hp, ctx.index)
        n = hp["window"]
        in_window = jnp.arange(cs.rewards.shape[0]) < n
        baseline = fsum(jnp.where(in_window, cs.rewards, 0.0)) / jnp.asarray(n, jnp.float32)

        # back-up procedure (Sec. 7): erase the advice of an advised episode that did worse
        changed = jnp.any(cs.advice_delta != 0.0)
        backup = _flag(hp["backup"]) & cs.advised & changed & (reward < baseline)
        q = jnp.where(backup, cs.ql.q - cs.advice_delta, cs.ql.q)
        cooldown = jnp.where(backup, hp["backup_cooldown"], cs.cooldown).astype(jnp.int32)

        # Eq. 4 for the next decision
        rewards = _push(cs.rewards, reward)
        l_next = moving_success(rewards, hp, ctx.index + 1)
        lave_hist = _push(cs.lave_hist, l_next)

        # Fig. 10: phase transitions at the end of the episode
        phase, lam = cs.phase, cs.threshold
        plen = cs.phase_len + 1
        spread = jnp.max(jnp.where(in_window, lave_hist, -jnp.inf)) - jnp.min(jnp.where(in_window, lave_hist, jnp.inf))
        converged = (plen >= n) & (spread < hp["adapt_epsilon"])
        init_done = (phase == INIT_PHASE) & (ctx.index + 1 >= hp["forced_autonomous"])
        to_auto = (phase == SA_PHASE) & (l_next >= lam)
        to_stop = (phase == SA_PHASE) & ~to_auto & converged
        back_to_sa = (phase == AUTO_PHASE) & ((l_next <= lam) | converged)
        reset = init_done | back_to_sa
        new_phase = jnp.where(reset, SA_PHASE, jnp.where(to_auto, AUTO_PHASE, jnp.where(to_stop, STOP_PHASE, phase)))
        new_lam = jnp.where(reset, 0.5 * (1.0 + l_next), lam)
        new_plen = jnp.where(new_phase != phase, 0, plen)
        adaptive = _flag(hp["adaptive"])

        out = cs.replace(
            ql=cs.ql.replace(q=q),
            rewards=rewards,
            lave_hist=lave_hist,
            threshold=jnp.where(adaptive, new_lam, lam).astype(jnp.float32),
            phase=jnp.where(adaptive, new_phase, phase).astype(jnp.int32),
            phase_len=jnp.where(adaptive, new_plen, plen).astype(jnp.int32),
            cooldown=cooldown,
        )
        metrics = {
            "advised": cs.advised.astype(jnp.float32),
            "answered": (cs.advised & cs.answered).astype(jnp.float32),
            "l_ave": l_used,
            "lambda_threshold": cs.threshold,
            "backup": backup.astype(jnp.float32),
            "adapt_phase": jnp.where(adaptive, cs.phase, 0).astype(jnp.float32),
        }
        return out, metrics


__all__ = ["CQLambda", "CQLambdaState", "apply_commands", "moving_success"]
