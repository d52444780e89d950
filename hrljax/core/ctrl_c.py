"""One Ctrl-C latch for long runs (``CTRL_C``), kept free of JAX so that the CLI can hold it
before JAX is imported: a KeyboardInterrupt raised inside a callback whose exceptions Python
ignores (JAX's garbage-collection callback, while importing or compiling) was lost, and the run
went on to its end. During a compile (XLA's, in C++, minutes on a GPU) no Python handler runs
until it returns; a watcher thread, woken by the signal itself (``signal.set_wakeup_fd``),
says so, and a second Ctrl-C there stops the process at once, as SIGKILL would: what is
saved stays saved, and a rerun continues from it. While a chunk of runs is computed and
written (:meth:`_CtrlC.saving`) a Ctrl-C is not raised where Python happens to be, which
threw away a chunk that had finished but was not yet written (minutes of IT_bf runs): it is
answered, and raised once the chunk is saved."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

PATIENCE_S = 1.0  # how long the main thread may take to act on a Ctrl-C before the watcher speaks
AGAIN_S = 0.5  # a Ctrl-C read this soon after WAITING was said is the same one (`timeout -s INT` sends two)
WAITING = "\nCtrl-C: stopping when the compile or chunk of runs under way returns (Ctrl-C again to stop now)\n"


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
        self.deferring = 0  # inside saving(): a Ctrl-C waits for the chunk under way to be saved
        self.told, self.told_at = False, 0.0  # WAITING was said (and when): the next Ctrl-C stops the process now

    def handler(self, signum, frame):
        first = not self.seen.is_set()
        self.seen.set()
        if self.deferring and (first or self.pipe is not None):  # a second one: the watcher stops the process
            if first:
                self._tell()
            return
        raise KeyboardInterrupt

    def check(self) -> None:
        if self.seen.is_set():
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def saving(self):
        """A chunk of runs computed and written: a Ctrl-C inside is answered (:data:`WAITING`)
        and raised when it is saved, at the end, or at a :meth:`check` inside where the runs in
        progress are saved; a second Ctrl-C stops the process at once."""
        self.deferring += 1
        try:
            yield
        finally:
            self.deferring -= 1
        self.check()

    def _tell(self) -> None:
        if not self.told:
            self.told, self.told_at = True, time.monotonic()
            sys.stderr.write(WAITING)
            sys.stderr.flush()

    def __enter__(self):
        self.depth += 1
        if self.depth == 1:
            self.seen.clear()
            self.told = False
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
        ``PATIENCE_S`` (it is inside a compile) is said to wait for it; another, once that is
        said (here, or by the handler inside :meth:`saving`) and ``AGAIN_S`` has passed, stops
        the process now."""
        first = True  # each Ctrl-C writes a byte to the wakeup pipe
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
            if first:
                first = False
                if not self.seen.wait(PATIENCE_S):
                    self._tell()
            elif self.told and time.monotonic() - self.told_at >= AGAIN_S:  # WAITING said, here or by the handler
                sys.stderr.write("\ninterrupted again: stopped now; the runs saved so far stay saved "
                                 "(rerun the same command to compute the rest)\n")
                sys.stderr.flush()
                os._exit(130)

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
