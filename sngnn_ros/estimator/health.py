"""The estimator's health, ROS-free: map rate and timing, input ages, rejections, the model.

`MapStats` keeps a rolling record of finished maps and of input changes;
`assess` turns it, with the node's state, into named statuses with a level
(the levels of diagnostic_msgs/DiagnosticStatus) that `sngnn_ros.ros.node`
publishes on ``/diagnostics`` about once a second:

- ``costmap``: ERROR when no map can be made (inputs missing, stale or
  unusable, or the inference process is gone), WARN when the map rate is
  below 90 % of what the inputs allow (their changes, at most one per
  ``1 / rate_hz``; a map made from changes that came together counts once),
  else OK; inactive (lifecycle) is OK, and says so;
- ``inputs``: WARN when a used input is older than ``max_input_age_s``;
- ``model``: ERROR when the inference process died.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .node_config import EstimatorConfig

__all__ = ["ERROR", "OK", "STALE", "WARN", "MapStats", "Status", "assess"]

OK, WARN, ERROR, STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels
RATE_WINDOW_S = 5.0  # map and input rates are measured over this window [s]
RATE_TOLERANCE = 0.9  # WARN below this share of the achievable map rate


@dataclass(frozen=True)
class Status:
    """One concern: a name (``sngnn_estimator: <name>``), level, message and key/values."""

    name: str
    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


class MapStats:
    """Rolling record of finished maps (end time, compute, latency) and of input changes."""

    def __init__(self, window: int = 500) -> None:
        self._lock = threading.Lock()
        self._maps: deque[tuple[float, float, float]] = deque(maxlen=window)
        self._changes: deque[float] = deque(maxlen=4 * window)
        self.maps = 0
        self.abandoned = 0
        self.problem: tuple[float, str, str] | None = None  # (time, kind, message) of the last
        self.dropped_total: dict[str, int] = {}
        self.people = 0  # people in the latest map's scene
        self.moving = 0  # of them, treated as moving (core.motion)

    def map_done(self, now: float, compute_s: float, latency_s: float) -> None:
        with self._lock:
            self._maps.append((now, compute_s, latency_s))
            self.maps += 1
            self.problem = None

    def dropped(self, counts: Mapping[str, int]) -> None:
        """Entities left out of a scene by the caps (`sngnn_ros.estimator.bounds`)."""
        with self._lock:
            for k, n in counts.items():
                self.dropped_total[k] = self.dropped_total.get(k, 0) + n

    def scene_people(self, people: int, moving: int) -> None:
        """The latest map's scene: how many people, how many treated as moving."""
        with self._lock:
            self.people, self.moving = people, moving

    def map_abandoned(self) -> None:
        with self._lock:
            self.abandoned += 1

    def map_failed(self, now: float, kind: str, message: str) -> None:
        with self._lock:
            self.problem = (now, kind, message)

    def input_changed(self, now: float) -> None:
        with self._lock:
            self._changes.append(now)

    def summary(self, now: float, period_s: float = 0.0) -> dict[str, float]:
        """Rates [Hz] over the last RATE_WINDOW_S, and compute / latency percentiles [ms].

        ``achievable_rate_hz`` is the map rate the inputs allowed: input changes
        counted at most once per `period_s` (changes that arrive together, or
        within one map period, make one map).
        """
        with self._lock:
            maps = list(self._maps)
            changes = [t for t in self._changes if now - t <= RATE_WINDOW_S]
            n = self.maps
        recent = [m for m in maps if now - m[0] <= RATE_WINDOW_S]
        slots, last = 0, -math.inf
        for t in changes:
            if t >= last + period_s:
                slots, last = slots + 1, t

        def pct(values: list[float], q: float) -> float:
            return float(np.percentile(values, q)) * 1e3 if values else math.nan

        comp = [m[1] for m in maps]
        lat = [m[2] for m in maps]
        return {
            "maps": float(n),
            "map_rate_hz": len(recent) / RATE_WINDOW_S,
            "input_rate_hz": len(changes) / RATE_WINDOW_S,
            "achievable_rate_hz": slots / RATE_WINDOW_S,
            "compute_p50_ms": pct(comp, 50), "compute_p95_ms": pct(comp, 95),
            "latency_p50_ms": pct(lat, 50), "latency_p95_ms": pct(lat, 95),
            "latency_p99_ms": pct(lat, 99),
        }


def _fmt(v: float) -> str:
    return "n/a" if isinstance(v, float) and math.isnan(v) else f"{v:.1f}"


def assess(now: float, state: str, config: EstimatorConfig, stats: MapStats,
           input_ages: Mapping[str, float | None], rejected: Mapping[tuple[str, str], int],
           model: Mapping[str, object], used_inputs: tuple[str, ...]) -> list[Status]:
    """The node's statuses (see the module docstring).

    Args:
        state: the lifecycle state label ('unconfigured', 'inactive', 'active', ...).
        input_ages: input kind -> seconds since its last accepted message (None: never).
        rejected: (input kind, reason) -> messages rejected so far.
        model: what the scorer reports (model path, backend, process, alive, ...).
        used_inputs: the inputs a map needs with this configuration.
    """
    s = stats.summary(now, 1.0 / config.rate_hz)
    values = {k: _fmt(v) for k, v in s.items()} | {
        "state": state, "rate_hz (target)": f"{config.rate_hz:g}",
        "maps abandoned (inputs overtook them)": str(stats.abandoned),
        "people (latest map)": str(stats.people),
        "people moving (latest map)": str(stats.moving),
    } | {f"left out ({k})": str(n) for k, n in sorted(stats.dropped_total.items())}
    if state != "active":
        costmap = Status("costmap", OK, f"{state}: no maps (lifecycle)", values)
    elif model.get("alive") is False:
        costmap = Status("costmap", ERROR, "no map possible: the inference process died", values)
    elif stats.problem is not None:
        _, kind, message = stats.problem
        costmap = Status("costmap", ERROR, f"no map possible ({kind}): {message}", values)
    else:
        achievable = s["achievable_rate_hz"]
        if stats.maps == 0:
            costmap = Status("costmap", WARN, "no map yet", values)
        # one map of slack: the newest change's map may still be in the making
        elif s["map_rate_hz"] + 1.0 / RATE_WINDOW_S < RATE_TOLERANCE * achievable:
            costmap = Status("costmap", WARN, f"map rate {s['map_rate_hz']:.1f} Hz is below "
                             f"{RATE_TOLERANCE:.0%} of {achievable:.1f} Hz", values)
        else:
            costmap = Status("costmap", OK, f"{s['map_rate_hz']:.1f} maps/s", values)

    ivalues: dict[str, str] = {}
    stale = []
    for kind, age in input_ages.items():
        ivalues[f"{kind} age [s]"] = "never received" if age is None else f"{age:.2f}"
        limit = config.max_input_age_s
        if kind in used_inputs and age is not None and limit > 0 and age > limit \
                and kind not in ("room", "objects"):
            stale.append(kind)
    for (kind, reason), n in sorted(rejected.items()):
        ivalues[f"rejected {kind} ({reason})"] = str(n)
    missing = [k for k in used_inputs if input_ages.get(k) is None and k != "objects"]
    if stale:
        inputs = Status("inputs", WARN, "stale: " + ", ".join(stale), ivalues)
    elif missing:
        inputs = Status("inputs", WARN, "never received: " + ", ".join(missing), ivalues)
    else:
        inputs = Status("inputs", OK, "receiving", ivalues)

    mvalues = {str(k): str(v) for k, v in model.items()}
    if model.get("alive") is False:
        model_status = Status("model", ERROR, "the inference process died", mvalues)
    elif not model:
        model_status = Status("model", OK if state == "unconfigured" else WARN,
                              "not loaded", mvalues)
    else:
        model_status = Status("model", OK, "loaded", mvalues)
    return [costmap, inputs, model_status]
