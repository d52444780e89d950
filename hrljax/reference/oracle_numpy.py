"""The MINT-RL simulated human as exact probability tables, for tests.

Shares no code with :mod:`hrljax.advisors.oracle`: given what the human sees (the
advantage of each action, the disasters, where they are unsure, their options and their
hypothesis) and the channel settings, these functions enumerate the outcomes of one
step with their probabilities, written as the oracle's docstring states the behaviour.
"""

from __future__ import annotations

import math

NO_ADVICE, REJECT = -2, -1
SKIP, RANDOM, HYPOTHESIS = 0, 1, 2


def _uniform(actions):
    return {a: 1.0 / len(actions) for a in actions}


def _add(out, dist, weight):
    for k, v in dist.items():
        out[k] = out.get(k, 0.0) + weight * v


def suggestion_probs(adv, disaster, unsure, options, hypothesis, mask, a_pi, s):
    """``{a_h: probability}`` of the human's answer to proposal ``a_pi``; ``s`` holds the
    settings (``p_suggest``, ``suggest_accuracy``, ``p_reject``, ``unsure_input``,
    ``temperature``, ``equal_margin``)."""
    legal = [a for a in range(len(mask)) if mask[a]]
    best = [a for a in legal if adv[a] >= -s["equal_margin"]]
    worse = [a for a in legal if a not in best]
    if unsure:
        mode = s["unsure_input"]
        pool = [] if mode == SKIP else [a for a in legal if (options if mode == RANDOM else hypothesis)[a]]
        given = _uniform(pool) if pool else {NO_ADVICE: 1.0}
    else:
        if s["temperature"] > 0:
            w = {a: math.exp(adv[a] / s["temperature"]) for a in legal}
            z = sum(w.values())
            intended = {a: v / z for a, v in w.items()}
        elif a_pi in best:
            intended = {a_pi: 1.0}
        else:
            intended = _uniform(best) if best else {a_pi: 1.0}
        wrong = _uniform(worse) if worse else intended
        given = {}
        _add(given, intended, s["suggest_accuracy"])
        _add(given, wrong, 1.0 - s["suggest_accuracy"])
    out = {a: s["p_suggest"] * p for a, p in given.items() if a != NO_ADVICE}
    silent = 1.0 - s["p_suggest"] + s["p_suggest"] * given.get(NO_ADVICE, 0.0)
    if disaster[a_pi]:
        out[REJECT] = silent * s["p_reject"]
        silent *= 1.0 - s["p_reject"]
    out[NO_ADVICE] = silent
    return {k: v for k, v in out.items() if v > 1e-15}


def feedback_probs(adv, unsure, options, hypothesis, a, outcome, s):
    """``{f_h: probability}`` after action ``a`` whose immediate outcome (r_mdp + r_sg) is
    ``outcome``; ``s`` holds ``p_feedback``, ``feedback_accuracy``, ``unsure_input``,
    ``equal_margin``, ``myopic``."""
    if s["myopic"]:
        sign = (outcome > 0) - (outcome < 0)
        judged = {sign: s["feedback_accuracy"]}
        judged[-sign] = judged.get(-sign, 0.0) + 1.0 - s["feedback_accuracy"]
    elif unsure and options[a]:
        mode = s["unsure_input"]
        judged = {0: 1.0} if mode == SKIP else {1: 0.5, -1: 0.5} if mode == RANDOM else {
            1 if hypothesis[a] else -1: 1.0}
    else:
        sign = 1 if adv[a] >= -s["equal_margin"] else -1
        judged = {sign: s["feedback_accuracy"], -sign: 1.0 - s["feedback_accuracy"]}
    out = {0: 1.0 - s["p_feedback"]}
    _add(out, judged, s["p_feedback"])
    return {k: v for k, v in out.items() if v > 1e-15}


def undo_prob(adv, unsure, options, a, terminal, s):
    """Probability that the human sets the state back after ``a`` (Eq. 5)."""
    if terminal or adv[a] >= -s["equal_margin"] or (unsure and options[a]):
        return 0.0
    return s["p_undo"]


def subgoal_reward(flags_before, flags_after, defined):
    """Eqs. 3-4, counted on entering: subgoals true after the step and not before."""
    if not defined:
        return 0.0
    return float(sum(1 for b, f in zip(flags_before, flags_after) if f and not b))
