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
    matched however short it is."""
    candidates = list(candidates)
    by_lower = {c.lower(): c for c in candidates}
    close = difflib.get_close_matches(word.lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean '{by_lower[close[0]]}'?)" if close else ""
