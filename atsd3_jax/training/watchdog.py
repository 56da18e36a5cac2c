"""A watchdog for long CPU runs: a run that stops making progress is reported and ended.

XLA:CPU can in principle block forever inside a compiled call (see the project's notes on
jaxlib 0.10.2's LAPACK deadlock, which the leg model avoids by having no LAPACK calls); nothing
a Python ``try`` can catch. The watchdog is a daemon thread: the run calls ``beat()`` whenever it
makes progress; if no beat arrives within ``timeout_s``, it prints what the run was doing, dumps
every thread's Python stack, runs an optional callback and exits the process with ``exit_code``.
Time the process spends stopped (``kill -STOP`` ... ``kill -CONT``) is not a stall.
"""

from __future__ import annotations

import faulthandler
import os
import sys
import threading
import time
from collections.abc import Callable

WATCHDOG_EXIT_CODE = 124  # what coreutils `timeout` uses, so scripts treat both alike


class Watchdog:
    """Ends the process when no ``beat()`` arrives within ``timeout_s`` seconds.

    Use as a context manager (``with Watchdog(600) as wd: ... wd.beat("chunk 3")``) or with
    ``start()``/``stop()``. ``timeout_s=None`` or ``<= 0`` disables it.
    """

    def __init__(
        self,
        timeout_s: float | None,
        *,
        on_timeout: Callable[[str], None] | None = None,
        exit_code: int = WATCHDOG_EXIT_CODE,
        stream=None,
    ):
        self.timeout_s = timeout_s if timeout_s and timeout_s > 0 else None
        self.on_timeout = on_timeout
        self.exit_code = exit_code
        self.stream = stream if stream is not None else sys.stderr
        self._last = time.monotonic()
        self._what = "starting"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def beat(self, what: str | None = None) -> None:
        """Record progress; ``what`` says what the run does next (shown if it then stalls)."""
        with self._lock:
            self._last = time.monotonic()
            if what is not None:
                self._what = what

    def start(self) -> Watchdog:
        if self.timeout_s is None or self._thread is not None:
            return self
        self.beat()
        self._thread = threading.Thread(target=self._run, name="atsd3-watchdog", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> Watchdog:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        interval = min(1.0, self.timeout_s / 10)
        # a poll that comes this much late means the process was not running (SIGSTOP, a suspended
        # machine); a stalled run's watchdog thread still wakes on time, so that time is left out
        stopped_after = max(2.0, 5 * interval)
        polled = time.monotonic()
        while not self._stop.wait(interval):
            now = time.monotonic()
            late, polled = now - polled - interval, now
            with self._lock:
                if late > stopped_after:
                    self._last += late
                idle = now - self._last
                what = self._what
            if idle > self.timeout_s:
                self._fire(what, idle)
                return

    def _fire(self, what: str, idle: float) -> None:
        message = (
            f"watchdog: no progress for {idle:.0f} s (limit {self.timeout_s:.0f} s) while: {what}. "
            f"Ending the process with exit code {self.exit_code}."
        )
        print(message, file=self.stream, flush=True)
        try:
            faulthandler.dump_traceback(file=self.stream, all_threads=True)
        except (ValueError, OSError, AttributeError):  # stream without a file descriptor
            pass
        if self.on_timeout is not None:
            try:
                self.on_timeout(message)
            except Exception as e:  # the process ends regardless
                print(f"watchdog: on_timeout failed: {e!r}", file=self.stream, flush=True)
        self.stream.flush()
        os._exit(self.exit_code)
