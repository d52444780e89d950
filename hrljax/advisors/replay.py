"""A recorded human, replayed: the answers a real advisor gave CQ(lambda)'s linguistic
interface (CQ paper Sec. 4.3, Fig. 6a), in the order they were given.

The simulated advisors of :mod:`hrljax.advisors.linguistic` are strategies; this one is a
person. A lab session's log of the human's answers (one row per request the robot made)
is replayed against thousands of simulated runs: answer ``i`` goes to the robot's ``i``-th
request, whenever in the run that request comes (a simulated robot asks at other episodes
than the recorded one did, so the answers are matched by their order, which is what the
human's strategy follows: Sec. 5's human tried explorative answers at his first three
requests, then kept to one policy). After the last recorded answer the advisor says
*keep current* everywhere (``after = "keep"``, the human has left) or repeats its last
answer (``after = "last"``, the human keeps to the policy he ended with).

The linguistic channel is the one that can be replayed this way: an answer reshapes Q as a
whole, whatever state the robot is in. MINT-RL's and IT_bf's humans answer the action or
the state of the moment (suggest, reject, punish), so their recordings hold only along the
trajectory they were made on.

The trace is a CSV file (``trace``): one row per answer, in order (or with a ``request``
column 1, 2, ... giving the order), and six columns, ``centre_x, centre_y, centre_z,
swing_x, swing_y, swing_z``, each an option of the interface by name ("significantly
decrease", "slightly decrease", "keep current", "slightly increase", "significantly
increase") or by its index 0-4 in that order. Other columns (an ``episode``, a note) are
kept out of it. ``experiments/traces/sec5_strategy.csv`` is the paper's Sec. 5 policy as
one answer: with ``after = "last"`` it is the simulated expert, run for run
(tests/test_linguistic.py).

The trace is read when the program is built, so it is a static setting: a grid over
traces is one program per trace, and the results folder records each file's sha256 (a
folder made with other contents of the same file is not resumed into).
"""

from __future__ import annotations

import csv
import warnings

import jax.numpy as jnp
import numpy as np
import pandas as pd

from hrljax.advisors.linguistic import (ADVICE_SHAPE, AXES, CONTROLS, KEEP_GRID, LEVEL_NAMES, LinguisticAdvisor,
                                       LinguisticState)
from hrljax.core.errors import SpecError
from hrljax.core.registry import register
from hrljax.core.settings import Choice, FilePath, Schema, find_file
from hrljax.core.types import LINGUISTIC_ANSWERS, Advisor

COLUMNS = tuple(f"{c}_{a.lower()}" for c in CONTROLS for a in AXES)  # row-major over ADVICE_SHAPE
AFTER = ("keep", "last")


def read_trace(path: str, where: str = "advisor.trace") -> np.ndarray:
    """int32[answers, 2, 3]: the recorded answers, checked, in request order (``where``: the
    setting's name in the experiment, for the errors)."""
    found = find_file(path)
    if found is None:
        raise SpecError(f"{where} = {path!r}: there is no such file")
    try:
        with warnings.catch_warnings():  # pandas reads a row with a field too many one column over, or drops it
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(found, dtype=str, skipinitialspace=True, index_col=False).fillna("")
    except pd.errors.ParserWarning:
        with open(found, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        line = next((i + 1 for i, r in enumerate(rows) if len(r) > len(rows[0])), None)
        at = f", line {line}" if line is not None else ""  # csv and pandas may count a quoted field otherwise
        raise SpecError(f"{where} = {path!r}{at}: a row has more fields than the header's {len(rows[0])} "
                        "(a comma at the end of the line?)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise SpecError(f"{where} = {path!r} is not a readable CSV file ({e})") from None
    df.columns = [c.strip().lower() for c in df.columns]
    twice = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
    if twice:
        raise SpecError(f"{where} = {path!r} has the column(s) {', '.join(twice)} more than once "
                        "(column names are read without regard to capitals)")
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise SpecError(f"{where} = {path!r} lacks the column(s) {', '.join(missing)}; "
                        f"a trace has {', '.join(COLUMNS)} (and optionally request)")
    if df.empty:
        raise SpecError(f"{where} = {path!r} holds no answers")
    if "request" in df.columns:
        order = pd.to_numeric(df["request"], errors="coerce")
        if order.isna().any() or sorted(order) != list(range(1, len(df) + 1)):
            raise SpecError(f"{where} = {path!r}: its request column must number the answers 1, 2, ..., "
                            f"{len(df)}")
        df = df.iloc[np.argsort(order.to_numpy(), kind="stable")]
    names = {n: i for i, n in enumerate(LEVEL_NAMES)} | {str(i): i for i in range(len(LEVEL_NAMES))}
    trace = np.empty((len(df), len(COLUMNS)), np.int32)
    for r, (_, row) in enumerate(df.iterrows()):
        for c, col in enumerate(COLUMNS):
            value = row[col].strip().lower()
            if value not in names:
                raise SpecError(f"{where} = {path!r}, answer {r + 1}, {col} = {row[col]!r}: an option is one of "
                                + ", ".join(repr(n) for n in LEVEL_NAMES) + " or its index 0-4")
            trace[r, c] = names[value]
    return trace.reshape((len(df),) + ADVICE_SHAPE)


@register
class ReplayAdvisor(Advisor):
    """A recorded human's linguistic answers, replayed in order (module docstring)."""

    name = "replay"
    answers = LINGUISTIC_ANSWERS
    schema = Schema((
        FilePath("trace", "", source="a lab session's log", read=read_trace,
                 doc="CSV of the human's answers, one row per request: centre_x ... swing_z (see advisors/replay.py)"),
        Choice("after", "keep", AFTER, source="assumption",
               doc="after the last recorded answer: keep current everywhere, or repeat the last answer"),
    ))
    summary = "a recorded human's linguistic answers (CQ paper Fig. 6a), replayed request by request"

    def __init__(self, static=None):
        super().__init__(static)
        if not self.static.get("trace"):
            raise SpecError("the replay advisor needs its trace setting (advisor.trace, or advisor.replay.trace "
                            "in a grid over advisors): the CSV file of the recorded answers")
        self.trace = read_trace(self.static["trace"])

    init = LinguisticAdvisor.init  # the same state: the requests received so far

    def advise(self, key, astate: LinguisticState, context, aparams):
        """``(advice int32[2, 3], astate)``: the next recorded answer, or what ``after`` says."""
        del key, context
        trace = jnp.asarray(self.trace)
        n = trace.shape[0]
        recorded = trace[jnp.minimum(astate.requests, n - 1)]
        past_end = (astate.requests >= n) & (aparams["after"] == AFTER.index("keep"))
        advice = jnp.where(past_end, jnp.asarray(KEEP_GRID), recorded)
        return advice.astype(jnp.int32), LinguisticState(requests=astate.requests + 1)
