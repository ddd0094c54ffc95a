"""What the estimator node does between messages and the model, without ROS.

`SceneInputs` keeps the latest accepted input of each kind (people, objects,
room, robot pose, explicit interactions) with its frame and times, enforces
the frame rule and the input age limit, and hands out consistent snapshots.
`build_scene`, `grid_for` and `headings_for` turn a snapshot and an
`EstimatorConfig` into the arguments of `sngnn_ros.core.costmap.compute_costmap`.

Times: ``stamp_ns`` are message stamps on the ROS clock ([ns], 0 = no
stamp); ``arrival_ns`` are `time.monotonic_ns()` readings taken when a
message arrived, used for latency. `check_stamp` is the age rule on the
node's clock (simulated under ``use_sim_time``); `SceneInputs.rewind` is what
a jump back of that clock does to the stored inputs (docs/node.md, "Time").
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry, HeadingPolicy
from ..core.interactions import infer_interactions
from ..core.room import is_clipped
from ..core.scene import Entity, Interaction, Scene
from .node_config import MAX_CELLS, EstimatorConfig

__all__ = [
    "InputError",
    "InteractionRef",
    "SceneInputs",
    "Snapshot",
    "Stamped",
    "build_scene",
    "check_stamp",
    "describe_age",
    "grid_for",
    "headings_for",
    "room_grid",
]

T = TypeVar("T")

PEOPLE, OBJECTS, ROOM, ROBOT = "people", "objects", "room", "robot_pose"
INTERACTIONS = "interactions"
KINDS = (PEOPLE, OBJECTS, ROOM, ROBOT, INTERACTIONS)
AGING = (PEOPLE, ROBOT)  # the kinds whose stamps `check_stamp` judges
#: a stamp this far [s] from the node's clock is another clock's, not a late or early
#: message (a bag's stamps on a node on the wall clock, or the other way round)
CLOCK_MISMATCH_S = 60.0


class InputError(ValueError):
    """An input that is not used, or a snapshot that cannot be made.

    Attributes:
        kind: a short machine-readable reason ('frame', 'stale', 'future', 'missing',
            'invalid').
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def describe_age(seconds: float) -> str:
    """A duration [s] as a person reads it: '0.62 s', '3.5 min', '4.0 h', '12 days', '57 years'."""
    s = abs(seconds)
    if s < 120:
        return f"{s:.2f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    year = 365.25 * 86400
    if s < 2 * year:
        return f"{s / 86400:.0f} days"
    return f"{s / year:.0f} years"


def check_stamp(kind: str, stamp_ns: int, now_ns: int, max_age_s: float,
                past: bool = True) -> None:
    """The age rule of people and robot poses, on the node's clock (`now_ns`, [ns]).

    With ``max_age_s`` > 0, a stamp older than that is stale, and one further
    ahead of the clock than that is from another clock or from before a jump
    back of this one (a looping bag's previous pass): neither is used. A zero
    stamp never ages. Past `CLOCK_MISMATCH_S` the message asks about
    ``use_sim_time``: the usual cause of a stamp years away from the clock.
    With ``past=False`` only stamps ahead of the clock are refused (tracked
    objects, which never age but must not poison their tracker).

    Raises:
        InputError: 'stale' or 'future', the message saying by how much.
    """
    if max_age_s <= 0 or not stamp_ns:
        return
    age = (now_ns - stamp_ns) * 1e-9
    if age >= -max_age_s and (age <= max_age_s or not past):
        return
    clocks = abs(age) > CLOCK_MISMATCH_S
    if age > 0:
        hint = ": is use_sim_time set?" if clocks else ""
        raise InputError("stale", f"{kind} is stale by {describe_age(age)} (max_input_age_s "
                                  f"{max_age_s:g}){hint}")
    hint = (": is use_sim_time set on this node and not on the publisher?" if clocks
            else " (a message from before the clock jumped back?)")
    raise InputError("future", f"{kind} is stamped {describe_age(age)} ahead of the node's "
                               f"clock (max_input_age_s {max_age_s:g}){hint}")


@dataclass(frozen=True)
class Stamped(Generic[T]):
    """A converted value with the frame and time of the message it came from.

    Attributes:
        value: the plain-Python/numpy content.
        frame_id: ``header.frame_id`` of the message ('' for header-less messages).
        stamp_ns: ``header.stamp`` [ns]; 0 means "no stamp": the value never ages.
    """

    value: T
    frame_id: str
    stamp_ns: int


@dataclass(frozen=True)
class InteractionRef:
    """An explicit interaction by array index: people[person] with people/objects[other]."""

    person: int
    other: int
    other_is_object: bool


@dataclass(frozen=True)
class _Slot:
    value: Any
    frame_id: str
    stamp_ns: int
    arrival_ns: int  # monotonic clock
    received_ns: int  # node clock


@dataclass(frozen=True)
class Snapshot:
    """A consistent set of inputs (all in `frame_id`) taken at one instant."""

    version: int  # SceneInputs.version when taken
    frame_id: str
    people: tuple[Entity, ...]
    objects: tuple[Entity, ...]
    room: NDArray[np.float64]
    robot: tuple[float, float, float] | None  # x [m], y [m], yaw [rad]
    interactions: tuple[InteractionRef, ...] | None  # None: no explicit interactions in use
    latest_arrival_ns: int  # monotonic arrival time of the newest input used
    data_stamp_ns: int  # node-clock time of the newest input used (`_data_stamp`)


class SceneInputs:
    """Thread-safe store of the latest input of each kind.

    Frame rule: with ``frame_id`` set, every input must be in that frame; with
    ``frame_id=''`` the frame of the first accepted input is adopted and all
    later inputs must agree. Inputs are never transformed (no tf2).

    Age rule (``max_age_ns`` > 0, `check_stamp`): people and the robot pose
    whose stamp is older than the limit on the node clock, or further ahead of
    it, are not used; a zero stamp never ages. The room and the objects never
    age (map data, often published once, latched; tracked objects leave
    through their tracker's timeout instead). Explicit interactions (no
    header) age from their arrival on the node clock.
    """

    def __init__(self, frame_id: str = "", monotonic_ns: Any = time.monotonic_ns) -> None:
        self._lock = threading.Lock()
        self._fixed_frame = frame_id
        self._frame: str | None = frame_id or None
        self._slots: dict[str, _Slot] = {}
        self._version = 0
        self._monotonic_ns = monotonic_ns

    @property
    def frame_id(self) -> str | None:
        """The frame in use (None until the first input when not fixed)."""
        with self._lock:
            return self._frame

    @property
    def version(self) -> int:
        """Incremented by every accepted input (and by `touch`)."""
        with self._lock:
            return self._version

    def touch(self) -> None:
        """Mark the inputs changed (e.g. after a parameter change) without new data."""
        with self._lock:
            self._version += 1

    def check_frame(self, frame_id: str, what: str) -> str:
        """Raise `InputError('frame')` unless `frame_id` is the frame in use; return the frame."""
        with self._lock:
            return self._check_frame(frame_id, what, adopt=False)

    def _check_frame(self, frame_id: str, what: str, adopt: bool) -> str:
        if self._frame is None:
            if adopt:
                self._frame = frame_id
            return frame_id
        if frame_id != self._frame:
            origin = ("parameter global_frame (or frame_id)" if self._fixed_frame
                      else "the first input")
            raise InputError(
                "frame",
                f"{what} is in frame '{frame_id}' but the scene is in frame '{self._frame}' "
                f"(set by {origin}); inputs are only transformed with tf2 and global_frame set",
            )
        return frame_id

    @staticmethod
    def _age_s(stamp_ns: int, now_ns: int) -> float:
        return (now_ns - stamp_ns) * 1e-9 if stamp_ns else 0.0

    def put(self, kind: str, item: Stamped[Any], now_ns: int, max_age_s: float = 0.0) -> None:
        """Accept the latest `item` of `kind` (see KINDS); `InputError` when it is not used.

        Args:
            now_ns: the node clock [ns], to judge the stamp's age.
            max_age_s: the age limit [s]; 0 = none.
        """
        if kind not in KINDS:
            raise ValueError(f"unknown input kind {kind!r}")
        if kind in AGING:
            check_stamp(kind, item.stamp_ns, now_ns, max_age_s)
        with self._lock:
            if kind != INTERACTIONS:
                self._check_frame(item.frame_id, kind, adopt=True)
            self._slots[kind] = _Slot(item.value, item.frame_id, item.stamp_ns,
                                      self._monotonic_ns(), now_ns)
            self._version += 1

    def rewind(self, now_ns: int, keep: Sequence[str] = (ROOM,)) -> None:
        """The node's clock jumped back to `now_ns` [ns]: forget every input but `keep`.

        The inputs of the time before the jump describe a future the clock has
        not reached again (a looping bag's previous pass). The kinds in `keep`
        (map data that is often published once, latched: the room, objects that
        are not tracked) keep their value, with no stamp and received now, so
        that neither their age nor a map's stamp comes from before the jump.
        """
        with self._lock:
            self._slots = {k: replace(v, stamp_ns=0, arrival_ns=self._monotonic_ns(),
                                      received_ns=now_ns)
                           for k, v in self._slots.items() if k in keep}
            self._version += 1

    def latest(self, kind: str) -> Any:
        """The latest accepted value of `kind` (unchecked), or None."""
        with self._lock:
            slot = self._slots.get(kind)
        return None if slot is None else slot.value

    def snapshot(self, now_ns: int, max_age_s: float = 0.0, need_robot: bool = True) -> Snapshot:
        """The latest inputs, checked for presence and age; `InputError` with the reason.

        People and room are required, the robot pose only with `need_robot`;
        objects never received count as none; explicit interactions count only
        while not older than `max_age_s`.
        """
        with self._lock:
            slots = dict(self._slots)
            version, frame = self._version, self._frame
        required = [PEOPLE, ROOM] + ([ROBOT] if need_robot else [])
        missing = [k for k in required if k not in slots]
        if missing:
            raise InputError("missing", "waiting for " + ", ".join(missing))
        if max_age_s > 0:
            for k in (PEOPLE, ROBOT):
                if k not in slots:
                    continue
                age = self._age_s(slots[k].stamp_ns, now_ns)
                if age <= max_age_s:
                    continue
                if k == ROBOT and not need_robot:
                    del slots[k]  # optional here: a stale pose is simply not used
                    continue
                raise InputError("stale", f"latest {k} is {describe_age(age)} old "
                                          f"(max_input_age_s {max_age_s:g})")
        inter = slots.get(INTERACTIONS)
        if inter is not None and max_age_s > 0:
            if (now_ns - inter.received_ns) * 1e-9 > max_age_s:  # on the node's clock
                inter = None
        located = [slots[k] for k in (PEOPLE, OBJECTS, ROOM, ROBOT) if k in slots]
        used = located + ([inter] if inter is not None else [])
        robot = slots[ROBOT].value if ROBOT in slots else None
        return Snapshot(
            version=version,
            frame_id=frame or "",
            people=tuple(slots[PEOPLE].value),
            objects=tuple(slots[OBJECTS].value) if OBJECTS in slots else (),
            room=slots[ROOM].value,
            robot=tuple(robot) if robot is not None else None,
            interactions=tuple(inter.value) if inter is not None else None,
            latest_arrival_ns=max(s.arrival_ns for s in used),
            data_stamp_ns=_data_stamp(located, inter),
        )


def _data_stamp(located: list[_Slot], inter: _Slot | None) -> int:
    """When a snapshot's data were taken: the newest stamp among the people, objects, room
    and pose used (one without a stamp counting by its arrival on the node's clock), and
    the interactions' only if they carry one: ``interactions`` (an Int32MultiArray) says
    who interacts, not when, so a map is stamped with the time of what it shows."""
    stamps = [s.stamp_ns or s.received_ns for s in located]
    if inter is not None and inter.stamp_ns:
        stamps.append(inter.stamp_ns)
    return max(stamps)


def build_scene(snap: Snapshot, config: EstimatorConfig) -> tuple[Scene, list[str]]:
    """The validated `Scene` of a snapshot, and warnings about dropped explicit interactions.

    Ids follow SocNav1: robot 0, people 1..n, objects n+1..n+m (array order).
    Interactions: the explicit ones when a message is in use, else inferred
    (`infer_interactions` with the configured thresholds) when enabled, else none.

    With nobody in it, the scene is the empty room: its objects are left out.
    No SocNav1 scene has objects without people (an object matters through the
    people who use it), and the shipped model scores such a scene as if the
    robot disturbed somebody, down to 0.0 (test_pipeline.py: under 0.1 for a
    fixture scene's objects alone, over 0.9 for its empty room). Every person of a
    tracker dropping out at once (a ROS4HRI message whose tf frames come late),
    or all people beyond `relevance_radius_m`, must not turn the map lethal.

    Raises:
        SceneError: the scene is unusable (see `Scene.validate`).
    """
    n = len(snap.people)
    humans = tuple(replace(e, id=1 + k) for k, e in enumerate(snap.people))
    objects = tuple(replace(e, id=1 + n + k) for k, e in enumerate(snap.objects)) if n else ()
    warnings: list[str] = []
    inters: tuple[Interaction, ...]
    if not n:
        inters = ()  # nobody: nothing to interact (explicit pairs all index people)
    elif snap.interactions is not None:
        kept = []
        for r in snap.interactions:
            limit = len(objects) if r.other_is_object else n
            if not (0 <= r.person < n and 0 <= r.other < limit):
                kind = "objects" if r.other_is_object else "people"
                warnings.append(f"interaction people[{r.person}] - {kind}[{r.other}] dropped: "
                                f"index out of range ({n} people, {len(objects)} objects)")
                continue
            other = objects[r.other] if r.other_is_object else humans[r.other]
            if other.id != humans[r.person].id:
                kept.append(Interaction(humans[r.person].id, other.id))
        inters = tuple(kept)
    elif config.infer_interactions:
        inters = infer_interactions(
            humans, objects, config.interaction_hh_distance, config.interaction_ho_distance,
            math.radians(config.interaction_facing_deg),
        )
    else:
        inters = ()
    scene = Scene(humans, objects, inters, snap.room).validate()
    return scene, warnings


def grid_for(config: EstimatorConfig, robot: Sequence[float] | None,
             map_grid: GridGeometry | None = None,
             room: NDArray[np.float64] | None = None) -> GridGeometry:
    """The grid to evaluate: fixed, the `map` topic's, the room's, or centred on the robot
    (snapped).

    ``grid_mode`` 'map' uses `map_grid` (the geometry of the latest ``map``
    message) as it is; `InputError('missing')` until there is one. ``grid_mode`` 'room'
    covers `room` (the room polygon (N, 2) [m] of the snapshot: `room_grid`);
    `InputError('missing')` without one. ``grid_mode`` 'auto' (the default) is 'room'
    where there is a room whose grid has at most ``room_grid_max_cells`` cells, and
    'robot' otherwise: the window's costs inside the room, and the rest of the room too,
    so that a planner across the room never sees its far side as free. A room the network
    is given clipped around the map's centre (`is_clipped` with
    ``room_clip_m``) keeps the window, whose centre is the robot.

    Snapping keeps cell boundaries in place as the robot moves (no sub-cell
    shimmer): the grid centre is within one cell of the robot. The resolution
    is rounded to float32, the type of OccupancyGrid's ``info.resolution``, so
    the published message describes exactly the cells that were evaluated.
    """
    w, h = config.grid_cells
    res = float(np.float32(config.resolution))
    if config.grid_mode == "fixed":
        return GridGeometry(config.fixed_origin_x, config.fixed_origin_y, res, w, h)
    if config.grid_mode == "map":
        if map_grid is None:
            raise InputError("missing", "waiting for map (grid_mode 'map')")
        return map_grid
    if config.grid_mode == "room":
        return room_grid(room, res)
    if config.grid_mode == "auto" and room is not None and len(room) >= 3:
        whole = _room_cells(room, res)
        if whole.n_cells <= config.room_grid_max_cells and not is_clipped(room,
                                                                           config.room_clip_m):
            return whole
    if robot is None:
        raise ValueError("grid_mode 'robot' needs the robot pose")
    ox = math.floor((robot[0] - 0.5 * w * res) / res + 0.5) * res
    oy = math.floor((robot[1] - 0.5 * h * res) / res + 0.5) * res
    return GridGeometry(ox, oy, res, w, h)


def room_grid(room: NDArray[np.float64] | None, resolution: float) -> GridGeometry:
    """The smallest grid of cells on multiples of `resolution` [m] that holds the room
    polygon (N, 2) [m] (``grid_mode`` 'room': the planner's whole room costed, wherever the
    robot is in it).

    Raises:
        InputError: 'missing' without a room; 'invalid' for a room of more than
            `MAX_CELLS` cells.
    """
    if room is None or len(room) < 3:
        raise InputError("missing", "waiting for a room (grid_mode 'room': the room topic, "
                                    "room_polygon or room_source 'map')")
    g = _room_cells(room, resolution)
    if g.n_cells > MAX_CELLS:
        raise InputError("invalid", f"the room's grid of {g.width * resolution:g} x "
                                    f"{g.height * resolution:g} m at {resolution:g} m/cell has "
                                    f"{g.n_cells} cells, more than {MAX_CELLS} (grid_mode 'room')")
    return g


def _room_cells(room: NDArray[np.float64], resolution: float) -> GridGeometry:
    """The cells on multiples of `resolution` [m] over the bounding box of `room` (N >= 3, 2)."""
    pts = np.asarray(room, np.float64)
    x0, y0 = (math.floor(v / resolution) * resolution for v in pts.min(axis=0))
    x1, y1 = pts.max(axis=0)
    w = max(1, math.ceil((x1 - x0) / resolution - 1e-9))
    h = max(1, math.ceil((y1 - y0) / resolution - 1e-9))
    return GridGeometry(x0, y0, resolution, w, h)


def headings_for(config: EstimatorConfig, robot: Sequence[float] | None) -> HeadingPolicy:
    """The robot heading(s) each cell is scored with."""
    if config.heading_mode == "robot":
        if robot is None:
            raise ValueError("heading_mode 'robot' needs the robot pose")
        return HeadingPolicy.fixed(robot[2])
    return HeadingPolicy.around(config.n_headings, config.heading_mode)  # type: ignore[arg-type]
