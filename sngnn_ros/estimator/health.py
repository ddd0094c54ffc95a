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
- ``inputs``: WARN when a used input is older than ``max_input_age_s``,
  when every message of one was refused (and why: "stale by 57 years: is
  use_sim_time set?"), or when none has arrived (since a jump back of the
  clock, or ever); ages are on the node's clock, as the maps judge them;
- ``model``: ERROR when the inference process died.

`sngnn_ros.estimator.clock` adds ``clock`` (the jumps of the node's clock).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .node_config import EstimatorConfig
from .pipeline import KINDS

__all__ = ["ERROR", "OK", "STALE", "WARN", "InputTally", "MapStats", "Status", "assess"]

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


@dataclass(frozen=True)
class InputTally:
    """What the input subscriptions counted, for `assess`.

    Attributes:
        accepted: input kind -> messages accepted so far.
        rejected: (input kind, reason) -> messages refused so far.
        stamps_ns: input kind -> the node-clock time of its latest accepted message
            (its stamp, or its arrival when unstamped); forgotten at a jump back.
        refusals: input kind -> why its latest message was refused, while none has
            been accepted since.
    """

    accepted: Mapping[str, int] = field(default_factory=dict)
    rejected: Mapping[tuple[str, str], int] = field(default_factory=dict)
    stamps_ns: Mapping[str, int] = field(default_factory=dict)
    refusals: Mapping[str, str] = field(default_factory=dict)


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
           inputs: InputTally, now_ns: int, model: Mapping[str, object],
           used_inputs: tuple[str, ...]) -> list[Status]:
    """The node's statuses (see the module docstring).

    Args:
        now: `time.monotonic()` [s], for the map rate.
        state: the lifecycle state label ('unconfigured', 'inactive', 'active', ...).
        inputs: what the subscriptions counted.
        now_ns: the node's clock [ns], for the inputs' ages.
        model: what the scorer reports (model path, backend, process, alive, ...).
        used_inputs: the inputs a map needs with this configuration.
    """
    mvalues = {str(k): str(v) for k, v in model.items()}
    if model.get("alive") is False:
        model_status = Status("model", ERROR, "the inference process died", mvalues)
    elif not model:
        model_status = Status("model", OK if state == "unconfigured" else WARN,
                              "not loaded", mvalues)
    else:
        model_status = Status("model", OK, "loaded", mvalues)
    return [_costmap_status(now, state, config, stats, model, inputs.refusals),
            _inputs_status(config, inputs, now_ns, used_inputs), model_status]


def _costmap_status(now: float, state: str, config: EstimatorConfig, stats: MapStats,
                    model: Mapping[str, object], refusals: Mapping[str, str]) -> Status:
    s = stats.summary(now, 1.0 / config.rate_hz)
    values = {k: _fmt(v) for k, v in s.items()} | {
        "state": state, "rate_hz (target)": f"{config.rate_hz:g}",
        "maps abandoned (inputs overtook them)": str(stats.abandoned),
        "people (latest map)": str(stats.people),
        "people moving (latest map)": str(stats.moving),
    } | {f"left out ({k})": str(n) for k, n in sorted(stats.dropped_total.items())}
    if state != "active":
        return Status("costmap", OK, f"{state}: no maps (lifecycle)", values)
    if model.get("alive") is False:
        return Status("costmap", ERROR, "no map possible: the inference process died", values)
    if stats.problem is not None:
        _, kind, message = stats.problem
        if kind == "missing" and refusals:  # they do arrive: say why none is used
            message += "; every message refused: " + "; ".join(refusals.values())
        return Status("costmap", ERROR, f"no map possible ({kind}): {message}", values)
    achievable = s["achievable_rate_hz"]
    if stats.maps == 0:
        return Status("costmap", WARN, "no map yet", values)
    # one map of slack: the newest change's map may still be in the making
    if s["map_rate_hz"] + 1.0 / RATE_WINDOW_S < RATE_TOLERANCE * achievable:
        return Status("costmap", WARN, f"map rate {s['map_rate_hz']:.1f} Hz is below "
                      f"{RATE_TOLERANCE:.0%} of {achievable:.1f} Hz", values)
    return Status("costmap", OK, f"{s['map_rate_hz']:.1f} maps/s", values)


def _inputs_status(config: EstimatorConfig, inputs: InputTally, now_ns: int,
                   used_inputs: tuple[str, ...]) -> Status:
    """``inputs``: the age of each on the node's clock; stale, refused or missing ones."""
    values: dict[str, str] = {}
    stale, refused, missing = [], [], []
    limit = config.max_input_age_s
    for kind in KINDS:
        stamp = inputs.stamps_ns.get(kind)
        if stamp is None:
            values[f"{kind} age [s]"] = ("rejected" if kind in inputs.refusals else
                                         "none since the clock jumped back"
                                         if inputs.accepted.get(kind) else "never received")
            if kind in used_inputs and kind != "objects":
                if kind in inputs.refusals:
                    refused.append(inputs.refusals[kind])
                else:
                    missing.append(kind)
            continue
        age = (now_ns - stamp) * 1e-9
        values[f"{kind} age [s]"] = f"{age:.2f}"
        if kind in used_inputs and limit > 0 and age > limit and kind not in ("room", "objects"):
            stale.append(kind)
    for (kind, reason), n in sorted(inputs.rejected.items()):
        values[f"rejected {kind} ({reason})"] = str(n)
    if refused:
        return Status("inputs", WARN, "rejected: " + "; ".join(refused), values)
    if stale:
        return Status("inputs", WARN, "stale: " + ", ".join(stale), values)
    if missing:
        again = [k for k in missing if inputs.accepted.get(k)]
        never = [k for k in missing if not inputs.accepted.get(k)]
        parts = ([f"none since the clock jumped back: {', '.join(again)}"] if again else []) \
            + ([f"never received: {', '.join(never)}"] if never else [])
        return Status("inputs", WARN, "; ".join(parts), values)
    return Status("inputs", OK, "receiving", values)
