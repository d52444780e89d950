"""One Ctrl-C latch for long runs (``CTRL_C``), kept free of JAX so that the CLI can hold it
before JAX is imported: a KeyboardInterrupt raised inside a callback whose exceptions Python
ignores (JAX's garbage-collection callback, while importing or compiling) was lost, and the run
went on to its end. During a compile (XLA's, in C++, minutes on a GPU) no Python handler runs
until it returns; a watcher thread, woken by the signal itself (``signal.set_wakeup_fd``),
says so, and a second Ctrl-C there stops the process at once, as SIGKILL would: what is
saved stays saved, and a rerun continues from it."""

from __future__ import annotations

import os
import signal
import sys
import threading

PATIENCE_S = 1.0  # how long the main thread may take to act on a Ctrl-C before the watcher speaks


class _CtrlC:
    """Ctrl-C that is not lost: Python raises KeyboardInterrupt wherever the main thread is, and
    where that is a callback whose exceptions are ignored (JAX's garbage-collection callback,
    while compiling) the run went on. This handler also remembers it, and :meth:`check`, at the
    points between programs and chunks, raises it again."""

    def __init__(self):
        self.seen = threading.Event()
        self.depth = 0  # the CLI holds it from its start, run_experiment within it
        self.previous = None
        self.pipe = None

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
                self._watch_start()
        return self

    def _watch_start(self) -> None:
        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            self.old_wakeup = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except ValueError:  # not the main thread of the main interpreter
            os.close(r), os.close(w)
            return
        self.pipe = (r, w)
        threading.Thread(target=self._watch, args=(r,), daemon=True, name="hrljax-ctrl-c").start()

    def _watch(self, r: int) -> None:
        """Woken by every signal: a Ctrl-C the main thread has not acted on within
        ``PATIENCE_S`` (it is inside a compile) is said to wait for it; another then stops
        the process now."""
        waiting = False
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data:  # __exit__ closed the writing end
                os.close(r)
                return
            if signal.SIGINT not in data:
                continue
            if waiting and not self.seen.is_set():
                sys.stderr.write("\ninterrupted again: stopped now; the runs saved so far stay saved "
                                 "(rerun the same command to compute the rest)\n")
                sys.stderr.flush()
                os._exit(130)
            if not self.seen.wait(PATIENCE_S):
                waiting = True
                sys.stderr.write("\nCtrl-C: stopping when the compile or chunk of runs under way returns "
                                 "(Ctrl-C again to stop now)\n")
                sys.stderr.flush()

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
            if self.pipe is not None:
                signal.set_wakeup_fd(self.old_wakeup)
                os.close(self.pipe[1])  # the watcher reads the end of its pipe, closes it and returns
                self.pipe = None
        return False


CTRL_C = _CtrlC()
