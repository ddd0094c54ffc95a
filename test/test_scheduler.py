"""MapScheduler: maps on change, at most one per period, coalescing, lifecycle, abandoning.

Every property checked here holds by construction of the scheduler (its own
clock decides), so the tests wait generously but never assert an upper bound
on how fast a machine is.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

import pytest

from sngnn_ros.estimator.scheduler import MapScheduler

WAIT = 20.0


def wait_for(cond: Callable[[], object], what: str, timeout: float = WAIT) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}")


class Recorder:
    """A cycle that records when it started, optionally blocking or running long."""

    def __init__(self, duration_s: float = 0.0) -> None:
        self.starts: list[float] = []
        self.stopped: list[bool] = []  # whether should_stop() turned True during each cycle
        self.duration = duration_s
        self.release = threading.Event()
        self.release.set()
        self.version = 0

    def __call__(self, should_stop: Callable[[], bool]) -> bool:
        self.starts.append(time.monotonic())
        self.release.wait()
        end = time.monotonic() + self.duration
        while time.monotonic() < end:
            if should_stop():
                self.stopped.append(True)
                return False
            time.sleep(0.002)
        self.stopped.append(False)
        return True


@pytest.fixture
def make():
    made: list[MapScheduler] = []

    def factory(rec: Recorder, period: float) -> MapScheduler:
        s = MapScheduler(rec, lambda: rec.version, period)
        made.append(s)
        return s

    yield factory
    for s in made:
        s.stop()


def test_a_change_makes_one_map_and_nothing_happens_without_one(make) -> None:
    rec = Recorder()
    s = make(rec, 0.01)
    s.activate()  # activation serves the inputs as they are
    wait_for(lambda: len(rec.starts) == 1, "the first map")
    time.sleep(0.2)
    assert len(rec.starts) == 1, "no input change, yet another map was made"
    s.notify()
    wait_for(lambda: len(rec.starts) == 2, "the map of the change")


def test_changes_during_a_map_coalesce_into_one_more_map(make) -> None:
    rec = Recorder()
    s = make(rec, 0.01)
    rec.release.clear()
    s.activate()
    wait_for(lambda: len(rec.starts) == 1, "the first map to start")
    for _ in range(1000):  # a burst of input changes while the map is being made
        rec.version += 1
        s.notify()
    rec.release.set()
    wait_for(lambda: len(rec.starts) == 2, "the map of the burst")
    time.sleep(0.2)
    assert len(rec.starts) == 2


def test_maps_start_at_least_one_period_apart(make) -> None:
    rec = Recorder()
    period = 0.05
    s = make(rec, period)
    s.activate()
    t_end = time.monotonic() + 0.6
    while time.monotonic() < t_end:  # inputs at 1 kHz
        rec.version += 1
        s.notify()
        time.sleep(0.001)
    n = len(rec.starts)
    gaps = [b - a for a, b in zip(rec.starts, rec.starts[1:], strict=False)]
    # The scheduler spaces the starts by its own clock; the cycle reads the time
    # a moment later, after a thread switch that can take up to one interpreter
    # switch interval while the 1 kHz loop holds the GIL. So one gap may look
    # short by that much, but the rate over the window may not exceed 1/period.
    jitter = 2 * sys.getswitchinterval()
    assert n >= 2 and min(gaps) >= period - jitter, gaps
    assert (rec.starts[-1] - rec.starts[0]) / (n - 1) >= period * 0.98, gaps
    assert n <= 0.6 / period + 2


def test_inactive_means_no_maps_and_activation_serves_what_is_pending(make) -> None:
    rec = Recorder()
    s = make(rec, 0.01)
    s.notify()
    time.sleep(0.2)
    assert rec.starts == [], "a map was made before activation"
    s.activate()
    wait_for(lambda: len(rec.starts) == 1, "the map after activation")
    s.deactivate()
    s.notify()
    time.sleep(0.2)
    assert len(rec.starts) == 1, "a map was made while inactive"
    s.activate()
    wait_for(lambda: len(rec.starts) == 2, "the map after re-activation")


def test_an_overtaken_map_is_abandoned_after_a_period_and_the_next_one_completes(make) -> None:
    rec = Recorder(duration_s=0.5)  # every map runs 10 periods
    s = make(rec, 0.05)
    s.activate()
    wait_for(lambda: len(rec.starts) == 1, "the first map")
    rec.version += 1  # newer inputs while it runs
    s.notify()
    wait_for(lambda: len(rec.stopped) == 1, "the first map to end")
    assert rec.stopped[0] is True, "the overtaken map was not abandoned"
    assert rec.starts[0] + 0.05 <= time.monotonic()
    # the next map starts at once and may not be abandoned, even though inputs change again
    wait_for(lambda: len(rec.starts) == 2, "the newer map")
    rec.version += 1
    s.notify()
    wait_for(lambda: len(rec.stopped) == 2, "the newer map to end")
    assert rec.stopped[1] is False, "two maps in a row were abandoned"
    assert s.abandoned == 1


def test_a_map_whose_inputs_did_not_change_is_never_abandoned(make) -> None:
    rec = Recorder(duration_s=0.3)
    s = make(rec, 0.02)
    s.activate()
    wait_for(lambda: len(rec.stopped) == 1, "the map")
    assert rec.stopped == [False]


def test_stop_ends_the_thread(make) -> None:
    rec = Recorder()
    s = make(rec, 0.01)
    s.activate()
    s.stop()
    s.notify()
    time.sleep(0.1)
    assert not s._thread.is_alive()
