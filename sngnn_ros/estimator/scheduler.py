"""When maps are made: on their own thread, driven by input changes, at most rate_hz.

`MapScheduler` owns one thread. Input callbacks call `notify()` (cheap: a
flag under a condition variable); the thread wakes, waits until one period
has passed since the previous map started, and runs ``cycle(should_stop)``,
which makes and publishes one map from the newest inputs. No polling: an idle
node's thread sleeps. Inputs that change at 100 Hz coalesce: each map uses
the latest inputs when it starts, the ones in between are never looked at.

Obsolete maps (issue #14): a map whose inputs have changed since it started
and which is still running one period after its start is abandoned
(``should_stop()`` turns True; the scorer stops between two slices of poses),
and the next map starts at once from the newest inputs. A map is never
abandoned right after an abandoned one, so some map always completes: a newer
input waits behind an older one for at most about one period, plus one map of
its own if the map before was abandoned.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

__all__ = ["MapScheduler"]


class MapScheduler:
    """Runs ``cycle`` on a thread of its own whenever `notify` was called (see module doc).

    Args:
        cycle: makes one map; gets ``should_stop`` and returns False when it
            abandoned the map (True when it finished or failed for good).
        version: the inputs' change counter (``SceneInputs.version``).
        period_s: the shortest time between the starts of two maps [s].
    """

    def __init__(self, cycle: Callable[[Callable[[], bool]], bool], version: Callable[[], int],
                 period_s: float, clock: Callable[[], float] = time.monotonic,
                 name: str = "sngnn-maps") -> None:
        self._cycle = cycle
        self._version = version
        self._period = float(period_s)
        self._clock = clock
        self._cond = threading.Condition()
        self._pending = False
        self._active = False
        self._stopped = False
        self._last_start = -float("inf")
        self.abandoned = 0  # maps abandoned so far
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # -------------------------------------------------------- control (any thread)
    def notify(self) -> None:
        """The inputs changed: make a map when the rate allows."""
        with self._cond:
            self._pending = True
            self._cond.notify()

    def set_period(self, period_s: float) -> None:
        with self._cond:
            self._period = float(period_s)
            self._cond.notify()

    def activate(self) -> None:
        """Start making maps (a pending change is served at once)."""
        with self._cond:
            self._active = True
            self._pending = True
            self._cond.notify()

    def deactivate(self) -> None:
        """Make no more maps until `activate` (a map being made still finishes)."""
        with self._cond:
            self._active = False
            self._cond.notify()

    def stop(self, timeout_s: float = 10.0) -> None:
        """End the thread; the map in progress is abandoned (``should_stop()`` turns True).

        Idempotent; waits at most `timeout_s` [s] for the thread.
        """
        with self._cond:
            self._stopped = True
            self._cond.notify()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    # ---------------------------------------------------------------- the thread
    def _wait_for_work(self) -> bool:
        """Block until a map is due; False when stopped."""
        with self._cond:
            while True:
                if self._stopped:
                    return False
                if self._active and self._pending:
                    delay = self._last_start + self._period - self._clock()
                    if delay <= 0:
                        self._pending = False
                        self._last_start = self._clock()
                        return True
                    self._cond.wait(delay)
                else:
                    self._cond.wait()

    def _run(self) -> None:
        cancel_allowed = True
        while self._wait_for_work():
            start, v0 = self._last_start, self._version()
            allowed, period = cancel_allowed, self._period

            def should_stop(start: float = start, v0: int = v0, allowed: bool = allowed,
                            period: float = period) -> bool:
                if self._stopped:  # stop(): abandon the map in progress
                    return True
                return (allowed and self._clock() - start > period and self._version() != v0)

            try:
                finished = self._cycle(should_stop)
            except Exception:  # noqa: BLE001 - the cycle reports its own errors; never die
                finished = True
            if finished:
                cancel_allowed = True
            else:
                self.abandoned += 1
                cancel_allowed = False  # the next map always completes
                with self._cond:
                    self._pending = True
                    self._last_start = -float("inf")  # start the newer map at once
