"""One Ctrl-C latch for long runs (``CTRL_C``), kept free of JAX so that the CLI can hold it
before JAX is imported: a KeyboardInterrupt raised inside a callback whose exceptions Python
ignores (JAX's garbage-collection callback, while importing or compiling) was lost, and the run
went on to its end."""

from __future__ import annotations

import signal
import sys
import threading


class _CtrlC:
    """Ctrl-C that is not lost: Python raises KeyboardInterrupt wherever the main thread is, and
    where that is a callback whose exceptions are ignored (JAX's garbage-collection callback,
    while compiling) the run went on. This handler also remembers it, and :meth:`check`, at the
    points between programs and chunks, raises it again."""

    def __init__(self):
        self.seen = threading.Event()
        self.depth = 0  # the CLI holds it from its start, run_experiment within it
        self.previous = None

    def handler(self, signum, frame):
        self.seen.set()
        raise KeyboardInterrupt

    def check(self) -> None:
        if self.seen.is_set():
            raise KeyboardInterrupt

    def __enter__(self):
        self.depth += 1
        if self.depth == 1:
            self.seen.clear()
            self.previous = None
            if threading.current_thread() is threading.main_thread() and \
                    signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not a notebook's own
                self.previous = signal.signal(signal.SIGINT, self.handler)
                self.hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        return self

    def _unraisable(self, unraisable) -> None:
        """Python's report of an exception a callback could not raise, less the Ctrl-C that
        :meth:`check` raises again (its 'Exception ignored in ...' traceback read as a crash)."""
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            self.hook(unraisable)

    def __exit__(self, *exc):
        self.depth -= 1
        if self.depth == 0 and self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            sys.unraisablehook, self.previous = self.hook, None
        return False


CTRL_C = _CtrlC()
