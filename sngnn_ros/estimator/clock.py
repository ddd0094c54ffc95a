"""Jumps of the node's clock (a looping or skipped bag under ``use_sim_time``), ROS-free.

The node registers a jump callback on its ROS clock (`JUMP_BACK_S`,
`JUMP_AHEAD_S`) and hands every jump to `ClockJumps.jumped`, which says what
the node must do and keeps what ``/diagnostics`` reports:

- **back** (``ros2 bag play --loop`` starting over, a simulator reset): every
  input of the time before the jump describes a future the clock has not
  reached again; the node forgets them all (trackers, inputs, the cached
  scene, the transform history) and makes the next maps from the replayed
  inputs;
- **ahead** (a bag skipped forward, the first ``/clock`` message): the stored
  inputs are suddenly old; for ``max_input_age_s`` after the jump they are not
  replaced by a map with no social cost (`ClockJumps.settling`), so that the
  new time's inputs can arrive first, and tracks that timed out only by the
  jump do not empty the scene meanwhile.

Times [ns] on the node's clock; durations [s].
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from .health import OK, WARN, Status
from .pipeline import describe_age

__all__ = ["JUMP_AHEAD_S", "JUMP_BACK_S", "ClockJumps", "Jump"]

#: a step back of the clock of at least this much is a jump [s]: any real one is (the
#: stamps of before it are then ahead of the clock, and trackers wait for them)
JUMP_BACK_S = 0.001
#: a step ahead of at least this much is a jump [s]: a bag's /clock steps 25 ms (40 Hz)
#: at normal speed, 0.25 s at 10x; a second ahead can make inputs stale or tracks time out
JUMP_AHEAD_S = 1.0
#: how long the clock status warns after a jump [s] (wall time: it is a report to a person)
REPORT_S = 5.0


@dataclass(frozen=True)
class Jump:
    """One jump: its size (negative: back) and the node's clock just after it [ns]."""

    delta_ns: int
    at_ns: int

    @property
    def back(self) -> bool:
        return self.delta_ns < 0

    def describe(self) -> str:
        way = "back" if self.back else "ahead"
        return f"jumped {way} by {describe_age(self.delta_ns * 1e-9)}"


class ClockJumps:
    """The jumps seen so far and the settling time after one ahead (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.back = 0
        self.ahead = 0
        self.last: Jump | None = None
        self._last_wall = -float("inf")
        self._settle_until_ns = 0

    def jumped(self, delta_ns: int, now_ns: int, max_input_age_s: float,
               wall_s: float) -> Jump:
        """Record a jump of `delta_ns` that left the clock at `now_ns`; the `Jump`.

        After a jump ahead, `settling` is True until ``max_input_age_s`` later on
        the clock (the time the new time's inputs are given to arrive).
        """
        jump = Jump(int(delta_ns), int(now_ns))
        with self._lock:
            if jump.back:
                self.back += 1
                self._settle_until_ns = 0
            else:
                self.ahead += 1
                self._settle_until_ns = jump.at_ns + int(max_input_age_s * 1e9)
            self.last, self._last_wall = jump, wall_s
        return jump

    def settling(self, now_ns: int) -> bool:
        """True while the inputs of the time before a jump ahead must not empty the map."""
        with self._lock:
            return now_ns < self._settle_until_ns

    def status(self, wall_s: float, sim_time: bool) -> Status:
        """``sngnn_estimator: clock``: WARN for `REPORT_S` after a jump, else OK."""
        with self._lock:
            last, since = self.last, wall_s - self._last_wall
            values = {"clock": "simulated (/clock, use_sim_time)" if sim_time else "system",
                      "jumps back": str(self.back), "jumps ahead": str(self.ahead)}
        if last is None:
            return Status("clock", OK, "no jumps", values)
        values["last jump"] = f"{last.describe()}, to {last.at_ns * 1e-9:.3f} s"
        if since > REPORT_S:
            return Status("clock", OK, f"steady since it {last.describe()}", values)
        if last.back:
            return Status("clock", WARN, f"the clock {last.describe()} (a looping bag?): "
                          "tracks and inputs of before the jump were cleared", values)
        return Status("clock", WARN, f"the clock {last.describe()}: the inputs of the new time "
                      "are given max_input_age_s to arrive", values)
