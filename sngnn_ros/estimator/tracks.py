"""People (and objects) from trackers: one state per track id, a heading for each, timeouts.

ROS-free. Trackers (people_msgs, ROS4HRI, vision_msgs detections) report
positions, sometimes velocities, rarely the direction a person faces, yet
the SNGNN model needs that direction (in SocNav1, standing in front of a
person costs more than standing behind). The message adapters turn each
message into `Observation`s; `Tracker` keeps them per id and hands out the
scene's `Entity`s with a heading chosen by this rule:

1. the observation's own yaw, when the message carries one (PoseArray, a
   simulator's yaw in ``position.z``, a ROS4HRI ``person_<id>`` frame);
2. else the heading of the velocity, when the speed is at least
   ``speed_threshold`` [m/s] (the message's velocity, or one estimated from
   successive positions of the same id when ``velocity_from_positions``);
3. else the track's last heading known by rule 1 or 2;
4. else the default (`TrackerConfig.default_heading`, one of `HEADING_DEFAULTS`;
   `DEFAULT_HEADING` = 'robot_heading', the one that cost least in dev MSE,
   ``sngnn orientation``; docs/node.md, "Unknown orientation"). It is computed
   once, from the robot pose when the track is first handed out, and kept until a
   real heading arrives, so assumed headings do not turn with the robot.

Tracks not updated for ``timeout_s`` disappear; with ``complete=True`` a message
is the full list of tracks and ids missing from it disappear at once.
Observations without an id (PoseArray) are not tracked: each such message
replaces the previous untracked set.

Every position, velocity and yaw must already be in one fixed frame
(``global_frame``): velocities from successive positions are only meaningful
there. Positions [m], velocities [m/s], angles [rad], times [ns] (ROS clock).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..core.scene import Entity
from .frames import Transform2D

__all__ = [
    "DEFAULT_HEADING",
    "HEADING_DEFAULTS",
    "Groups",
    "Observation",
    "Tracker",
    "TrackerConfig",
    "default_heading",
    "transform_observations",
]

#: Candidate headings for a person whose orientation is unknown (see `default_heading`).
HEADING_DEFAULTS = ("face_robot", "face_away", "robot_heading", "against_robot",
                    "face_nearest", "zero")
#: The default, picked by the dev-split measurement in docs/node.md ("Unknown orientation").
DEFAULT_HEADING = "robot_heading"


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def default_heading(policy: str, x: float, y: float,
                    robot: Sequence[float] | None,
                    others: Sequence[tuple[float, float]] = ()) -> float:
    """The yaw [rad] assumed for someone at (x, y) [m] whose orientation is unknown.

    Policies:
        face_robot: towards the robot's position (people tend to look at a robot);
        face_away: away from the robot;
        robot_heading: the robot's yaw (walking the same way as the robot);
        against_robot: the robot's yaw + pi (towards the robot's direction of travel);
        face_nearest: towards the nearest of `others` (the other people), else face_robot;
        zero: yaw 0 in the fixed frame.

    Args:
        robot: the robot pose (x [m], y [m], yaw [rad]) in the same frame; None when
            unknown: every robot-based policy then gives 0.
        others: positions [m] of the other people, for face_nearest (a position
            equal to (x, y) is skipped).

    Raises:
        ValueError: an unknown policy.
    """
    if policy not in HEADING_DEFAULTS:
        raise ValueError(f"unknown heading default {policy!r}; one of {HEADING_DEFAULTS}")
    if policy == "face_nearest":
        near = [(ox, oy) for ox, oy in others if (ox, oy) != (x, y)]
        if near:
            ox, oy = min(near, key=lambda p: math.hypot(p[0] - x, p[1] - y))
            return math.atan2(oy - y, ox - x)
        policy = "face_robot"
    if policy == "zero" or robot is None:
        return 0.0
    rx, ry, ryaw = float(robot[0]), float(robot[1]), float(robot[2])
    if policy in ("face_robot", "face_away"):
        if (rx, ry) == (x, y):
            toward = _wrap(ryaw + math.pi)
        else:
            toward = math.atan2(ry - y, rx - x)
        return toward if policy == "face_robot" else _wrap(toward + math.pi)
    return ryaw if policy == "robot_heading" else _wrap(ryaw + math.pi)


@dataclass(frozen=True)
class Observation:
    """One person or object in one message, in the fixed frame.

    Attributes:
        key: the tracker's id ('' = untracked: kept only until the next message).
        x, y: position [m].
        yaw: facing direction [rad], None when the message does not say.
        vx, vy: velocity [m/s], None when the message does not say.
    """

    key: str
    x: float
    y: float
    yaw: float | None = None
    vx: float | None = None
    vy: float | None = None


def transform_observations(observations: Iterable[Observation],
                           transform: Transform2D) -> tuple[Observation, ...]:
    """Observations moved into the target frame of `transform` (``T_target_source``).

    Positions are transformed, yaws rotated, velocities rotated (never translated).
    """
    out = []
    for o in observations:
        x, y = transform.apply_point(o.x, o.y)
        yaw = None if o.yaw is None else transform.apply_yaw(o.yaw)
        vx, vy = o.vx, o.vy
        if vx is not None and vy is not None:
            vx, vy = transform.apply_vector(vx, vy)
        out.append(Observation(o.key, x, y, yaw, vx, vy))
    return tuple(out)


@dataclass(frozen=True)
class TrackerConfig:
    """How `Tracker` turns observations into entities.

    Attributes:
        timeout_s: a track not updated for this long disappears [s] (> 0).
        speed_threshold: below this speed [m/s] a velocity says nothing about
            the heading (people standing still sway and trackers jitter).
        default_heading: one of `HEADING_DEFAULTS`, for tracks never seen with a heading.
        velocity_from_positions: estimate velocity from successive positions
            of the same id when the message has none (vision_msgs detections).
        velocity_smoothing: weight of the previous estimate in the exponential
            average of estimated velocities (0 = the last difference only, < 1).
        min_dt_s: successive positions closer in time than this [s] do not
            update the velocity estimate (avoids dividing noise by tiny dt).
    """

    timeout_s: float = 1.0
    speed_threshold: float = 0.2
    default_heading: str = DEFAULT_HEADING
    velocity_from_positions: bool = False
    velocity_smoothing: float = 0.5
    min_dt_s: float = 0.05

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0 [s], got {self.timeout_s}")
        if not (math.isfinite(self.speed_threshold) and self.speed_threshold >= 0):
            raise ValueError(f"speed_threshold must be >= 0 [m/s], got {self.speed_threshold}")
        if self.default_heading not in HEADING_DEFAULTS:
            raise ValueError(f"default_heading must be one of {HEADING_DEFAULTS}, "
                             f"got {self.default_heading!r}")
        if not 0.0 <= self.velocity_smoothing < 1.0:
            raise ValueError(f"velocity_smoothing must be in [0, 1), got "
                             f"{self.velocity_smoothing}")
        if not (math.isfinite(self.min_dt_s) and self.min_dt_s >= 0):
            raise ValueError(f"min_dt_s must be >= 0 [s], got {self.min_dt_s}")


@dataclass
class _Track:
    order: int  # first-seen order: stable entity order
    x: float
    y: float
    stamp_ns: int
    yaw: float | None  # the observation's own yaw (latest message)
    vx: float | None
    vy: float | None
    known_heading: float | None  # last heading from a yaw or a fast enough velocity
    assumed: float | None = None  # the default, fixed when first needed


class Tracker:
    """Per-id state of people (or objects) across messages (thread-safe); see module doc."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._tracks: dict[str, _Track] = {}
        self._untracked: tuple[Observation, ...] = ()
        self._untracked_ns = 0
        self._next = 0
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._tracks) + len(self._untracked)

    def clear(self) -> None:
        with self._lock:
            self._tracks.clear()
            self._untracked = ()

    def update(self, observations: Iterable[Observation], stamp_ns: int,
               complete: bool = False, listed: Iterable[str] = ()) -> None:
        """Merge one message's observations, all made at `stamp_ns` [ns] (> 0).

        Args:
            complete: the message lists every current track (ROS4HRI's tracked
                ids): tracks not in it are dropped now.
            listed: with `complete`, ids the message lists but has no observation
                of (a ROS4HRI person whose tf frame is not there yet): such a
                track keeps its last state and stamp, so it stays until
                ``timeout_s`` after its last observation instead of leaving.

        Raises:
            ValueError: a non-positive stamp, a non-finite number, or an id twice.
        """
        if stamp_ns <= 0:
            raise ValueError("stamp_ns must be > 0 (use the arrival time for unstamped messages)")
        obs = tuple(observations)
        keys = [o.key for o in obs if o.key]
        if len(set(keys)) != len(keys):
            dup = sorted({k for k in keys if keys.count(k) > 1})
            raise ValueError(f"the same id appears twice in one message: {dup}")
        for o in obs:
            vals = [o.x, o.y] + [v for v in (o.yaw, o.vx, o.vy) if v is not None]
            if not all(math.isfinite(v) for v in vals):
                raise ValueError(f"observation {o.key!r} has NaN/inf values {vals}")
        cfg = self.config
        with self._lock:
            self._untracked = tuple(o for o in obs if not o.key)
            self._untracked_ns = stamp_ns
            if complete:
                for k in set(self._tracks) - set(keys) - set(listed):
                    del self._tracks[k]
            for o in obs:
                if not o.key:
                    continue
                tr = self._tracks.get(o.key)
                if tr is not None and stamp_ns < tr.stamp_ns:
                    continue  # an older message than the one already used
                vx, vy = o.vx, o.vy
                if (vx is None or vy is None) and cfg.velocity_from_positions and tr is not None:
                    dt = (stamp_ns - tr.stamp_ns) * 1e-9
                    if dt < cfg.min_dt_s:  # too close in time: keep the previous estimate
                        vx, vy = tr.vx, tr.vy
                    elif dt <= cfg.timeout_s:
                        ex, ey = (o.x - tr.x) / dt, (o.y - tr.y) / dt
                        a = cfg.velocity_smoothing if tr.vx is not None else 0.0
                        vx = a * (tr.vx or 0.0) + (1 - a) * ex
                        vy = a * (tr.vy or 0.0) + (1 - a) * ey
                known = tr.known_heading if tr is not None else None
                if o.yaw is not None:
                    known = _wrap(o.yaw)
                elif (vx is not None and vy is not None
                      and math.hypot(vx, vy) >= max(cfg.speed_threshold, 1e-9)):
                    known = math.atan2(vy, vx)
                if tr is None:
                    tr = _Track(self._next, o.x, o.y, stamp_ns, o.yaw, vx, vy, known)
                    self._next += 1
                    self._tracks[o.key] = tr
                else:
                    tr.x, tr.y, tr.stamp_ns, tr.yaw = o.x, o.y, stamp_ns, o.yaw
                    tr.vx, tr.vy, tr.known_heading = vx, vy, known

    def entities(self, now_ns: int, robot: Sequence[float] | None = None,
                 first_id: int = 0) -> tuple[Entity, ...]:
        """`snapshot`'s entities only."""
        return self.snapshot(now_ns, robot, first_id)[1]

    def snapshot(self, now_ns: int, robot: Sequence[float] | None = None,
                 first_id: int = 0) -> tuple[tuple[str, ...], tuple[Entity, ...]]:
        """The current people/objects: tracks in first-seen order, then untracked ones.

        Tracks whose last update is older than ``timeout_s`` at `now_ns` [ns] are
        dropped (so are untracked observations of an older message). Headings
        follow the module rule; `robot` (x, y, yaw in the same frame, or None)
        is used by the default (fixed per track the first time it is needed).
        Entity ids are ``first_id + index``.

        Returns:
            (keys, entities): the track id of each entity ('' for untracked ones)
            and the entities, in the same order.
        """
        cfg = self.config
        limit = int(cfg.timeout_s * 1e9)
        with self._lock:
            for k in [k for k, t in self._tracks.items() if now_ns - t.stamp_ns > limit]:
                del self._tracks[k]
            keyed = list(self._tracks.items())
            tracks = sorted(self._tracks.values(), key=lambda t: t.order)
            untracked = self._untracked if now_ns - self._untracked_ns <= limit else ()
        positions = [(t.x, t.y) for t in tracks] + [(o.x, o.y) for o in untracked]
        out: list[Entity] = []
        for t in tracks:
            yaw = t.known_heading
            if yaw is None:
                with self._lock:
                    if t.assumed is None:
                        t.assumed = default_heading(cfg.default_heading, t.x, t.y, robot,
                                                    positions)
                    yaw = t.assumed
            out.append(Entity(first_id + len(out), t.x, t.y, yaw, t.vx or 0.0, t.vy or 0.0))
        for o in untracked:
            yaw = o.yaw
            if yaw is None and o.vx is not None and o.vy is not None \
                    and math.hypot(o.vx, o.vy) >= max(cfg.speed_threshold, 1e-9):
                yaw = math.atan2(o.vy, o.vx)
            if yaw is None:
                yaw = default_heading(cfg.default_heading, o.x, o.y, robot, positions)
            out.append(Entity(first_id + len(out), o.x, o.y, _wrap(yaw), o.vx or 0.0,
                              o.vy or 0.0))
        keys = tuple(t_key for t_key, _ in sorted(keyed, key=lambda kv: kv[1].order))
        return keys + ("",) * len(untracked), tuple(out)


class Groups:
    """Groups of people by id (ROS4HRI ``hri_msgs/Group``), as interactions (thread-safe).

    Each group message names its members; a group not updated within
    `timeout_s` [s], or updated with no members, is gone. Every pair of members
    that are both among the current people interacts (both directions).
    """

    def __init__(self, timeout_s: float = 1.0) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0 [s], got {timeout_s}")
        self.timeout_s = timeout_s
        self._groups: dict[str, tuple[tuple[str, ...], int]] = {}
        self._lock = threading.Lock()

    def clear(self) -> None:
        with self._lock:
            self._groups.clear()

    def update(self, group_id: str, members: Sequence[str], stamp_ns: int) -> None:
        """Set (or, with no members, remove) a group as of `stamp_ns` [ns]."""
        with self._lock:
            if members:
                self._groups[group_id] = (tuple(dict.fromkeys(members)), stamp_ns)
            else:
                self._groups.pop(group_id, None)

    def pairs(self, keys: Sequence[str], now_ns: int) -> tuple[tuple[int, int], ...]:
        """Index pairs (i, j), i != j, into `keys` (the people in scene order) that interact.

        Both directions are listed, each pair once, in the order the groups and
        members were given. Members not in `keys` are ignored.
        """
        index = {k: i for i, k in enumerate(keys) if k}
        limit = int(self.timeout_s * 1e9)
        with self._lock:
            for g in [g for g, (_, st) in self._groups.items() if now_ns - st > limit]:
                del self._groups[g]
            groups = [m for m, _ in self._groups.values()]
        seen: set[tuple[int, int]] = set()
        out: list[tuple[int, int]] = []
        for members in groups:
            idx = [index[m] for m in members if m in index]
            for a in idx:
                for b in idx:
                    if a != b and (a, b) not in seen:
                        seen.add((a, b))
                        out.append((a, b))
        return tuple(out)
