"""Progress shown on long work: a bar over runs with ETA, and what is being compiled."""

from __future__ import annotations

from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.progress import Progress as RichProgress


class _Bar:
    def __init__(self, rich_progress: RichProgress | None, task):
        self.p, self.task = rich_progress, task

    def status(self, text: str) -> None:
        if self.p is not None:
            self.p.update(self.task, description=text)

    def advance(self, n: int) -> None:
        if self.p is not None:
            self.p.advance(self.task, n)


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
        with RichProgress(*columns, console=self.console, transient=False) as p:
            task = p.add_task("starting", total=total)
            yield _Bar(p, task)
