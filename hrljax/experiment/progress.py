"""Progress shown on long work: a bar over runs with ETA, and what is being compiled."""

from __future__ import annotations

from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.progress import Progress as RichProgress


SPEED_WINDOW_S = 7 * 24 * 3600.0  # the eta's speed: the runs done over the time since the first chunk ended


class _Bar:
    def __init__(self, rich_progress: RichProgress | None, task):
        self.p, self.task = rich_progress, task
        self.done = 0.0  # runs, in fractions where a chunk saves its runs in progress

    def status(self, text: str) -> None:
        if self.p is not None:
            self.p.update(self.task, description=text)

    def advance(self, n: float) -> None:
        """``n`` more runs done; a sum of fractions (segments of runs) within rounding of a
        whole number is shown as it (ten tenths of 4 runs summed to 3.9999999999999996, shown '3/4')."""
        self.done += n
        if self.p is not None:
            whole = round(self.done)
            self.p.update(self.task, completed=whole if abs(self.done - whole) < 1e-6 else self.done)


class Progress:
    def __init__(self, enabled: bool = True, console: Console | None = None):
        self.enabled = enabled
        self.console = console or Console(stderr=True)

    def log(self, message: str) -> None:
        if self.enabled:
            self.console.print(message, highlight=False)

    @contextmanager
    def bar(self, total: int):
        if not self.enabled or total == 0:
            yield _Bar(None, None)
            return
        columns = (
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
            TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
        )
        # rich estimates the speed from the bar's moves of the last 30 s alone, and a chunk of
        # runs can take minutes (IT_bf's two): its eta never showed. From every move, instead.
        with RichProgress(*columns, console=self.console, transient=False, speed_estimate_period=SPEED_WINDOW_S) as p:
            task = p.add_task("starting", total=total)
            yield _Bar(p, task)
