"""The errors hrljax raises on purpose.

Every error a user can cause with an experiment file, a ``--set`` override or a
command-line flag is a :class:`SpecError`. The CLI prints its message (one or a few
plain lines naming the setting and what is allowed) and exits with status 2; no
traceback. Anything else that escapes is a bug in hrljax.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class HrljaxError(Exception):
    """Base class of the errors hrljax raises deliberately."""


class SpecError(HrljaxError, ValueError):
    """Bad user input: an experiment file, a ``--set`` override or a CLI flag."""


class ResultsError(HrljaxError):
    """A results folder that cannot be used (missing, or made by another experiment)."""


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or an empty string. Case does not
    count as a difference ('RGB' is close to 'rgb'), so a word typed in other capitals is
    matched however short it is. A word of four letters or more is also matched against
    the start of each candidate, so that 'q_lamda' finds 'q_lambda_bag_shake', whose whole
    name is too far from it."""
    by_lower = {c.lower(): c for c in candidates}
    w = word.lower()

    def score(c: str) -> tuple[float, float]:
        whole = difflib.SequenceMatcher(None, w, c).ratio()
        start = difflib.SequenceMatcher(None, w, c[: len(w)]).ratio() if len(w) >= 4 else 0.0
        return max(whole, start), whole

    best = max(by_lower, key=score, default=None)
    return f" (did you mean '{by_lower[best]}'?)" if best is not None and score(best)[0] >= 0.6 else ""
