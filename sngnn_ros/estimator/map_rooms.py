"""``room_source: map``: which room of the building's map the robot is in, without ROS.

`MapRooms` keeps the latest map (`set_map`, from the ``map`` topic's
callback) and the rooms derived from it (`sngnn_ros.core.map_room`). The
map cycle asks `room_for(robot)`:

- the robot is in the current room (or in one derived before from the same
  map: a robot in a doorway goes back and forth): that room's polygon, at
  once (a lookup of one cell);
- otherwise (it left the room, the map changed, or nothing is derived yet)
  a derivation is asked for and `InputError('missing')` says so: no map is
  made with a room the robot is no longer in. The derivation runs on a
  thread of its own, never on the map-making one; when it ends, its room is
  stored as the ``room`` input (where a `room` message would go), which
  starts the next map;
- no room can be derived (the robot outside the map or in occupied or
  unknown space: not mapped yet, a localisation error): the fallback room
  (`sngnn_ros.core.map_room.fallback_room`: a square of the size the network
  learned to judge around the robot, cut by the map's walls) is given, and
  `describe` says why; the derivation is retried once the robot has moved a
  cell (the fallback is given meanwhile while the robot is in it) or the map
  changed. A position that is not finite has no room at all:
  `InputError('room')`. No map yet, no pose: `InputError('missing')`.

At most one derivation runs at a time; requests that arrive meanwhile
collapse into the newest one.

Partial updates (`update`, from ``<map_topic>_updates`` with
``map_subscribe_updates``) patch the stored map (`sngnn_ros.estimator.map_patch`;
a refused one keeps the map and says why). An update that changes cells:

- drops the kept rooms whose window it touches (their derivation read those
  cells); the others stay, so an update far away derives nothing;
- when it touches the window around the robot (``window_m``), or the current
  room's, the robot's room is derived again. Until that ends, the current room
  is still given while the robot is in it (maps go on, as with a Nav2 static
  layer that applies the patch at its next update); a robot that left it gets
  no room, as always;
- a derivation running on cells that the update changed in its window is
  thrown away and run again on the new map.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..core.map_room import (
    DerivedRoom,
    OccupancyMap,
    RoomError,
    RoomSettings,
    derive_room,
    fallback_room,
)
from .map_patch import (
    Extent,
    MapUpdate,
    MapUpdateError,
    apply_update,
    overlaps,
    region_extent,
    window_extent,
)
from .pipeline import ROOM, InputError, SceneInputs, Stamped

__all__ = ["MapRooms"]

KEEP = 4  # rooms of the current map kept (a robot in a doorway switches without deriving)


class MapRooms:
    """See the module docstring.

    Args:
        inputs: where the derived room goes (as the ``room`` input).
        now_ns: the node clock [ns] (the room's arrival).
        derived: called after a derivation (``(seconds, error or None, the fallback room
            given for the error or None)``): logs, counts.
        name: the map's name in messages (the node's map_topic).
        inline: derive on the caller's thread, at once (a bag's replay, which must give the
            same rooms every run), instead of on a thread of its own.
    """

    def __init__(self, inputs: SceneInputs, settings: RoomSettings, now_ns: Callable[[], int],
                 derived: Callable[[float, RoomError | None, DerivedRoom | None], None]
                 | None = None, name: str = "map", inline: bool = False) -> None:
        self._inputs = inputs
        self.name = name
        self._inline = inline
        self._settings = settings
        self._now_ns = now_ns
        self._derived = derived
        self._cond = threading.Condition()
        self._writing = threading.Lock()  # one map change (a map, an update) at a time
        self._map: OccupancyMap | None = None
        self._frame = ""
        self._map_version = 0
        self._rooms: list[DerivedRoom] = []  # of the current map, newest first
        self._current: DerivedRoom | None = None
        self._held: DerivedRoom | None = None  # the current room, touched by an update
        #: no room here: (map version, the robot's cell, why, the fallback room or None)
        self._error: tuple[int, tuple[int, int], RoomError, DerivedRoom | None] | None = None
        self._request: tuple[int, float, float] | None = None
        self._running: tuple[float, float] | None = None  # where the derivation in progress is
        self._running_stale = False  # an update changed cells in its window
        self._stopped = False
        self.derivations = 0
        self.last_ms = 0.0
        self.updates_applied = 0
        self.updates_refused = 0
        self._refusal = ""
        self._thread = None if inline else threading.Thread(target=self._run,
                                                            name="sngnn-rooms", daemon=True)
        if self._thread is not None:
            self._thread.start()

    # ------------------------------------------------------------ any thread
    def set_map(self, occupancy: OccupancyMap, frame_id: str) -> None:
        """A new map (the ``map`` topic): its rooms are derived afresh when next asked."""
        with self._writing, self._cond:
            self._map, self._frame = occupancy, frame_id
            self._map_version += 1
            self._rooms, self._current, self._held, self._error = [], None, None, None
        robot = self._inputs.latest("robot_pose")
        if robot is not None:
            self._ask(float(robot[0]), float(robot[1]))

    def set_settings(self, settings: RoomSettings) -> None:
        """New room parameters (the node's, changed at run time): the rooms are derived
        afresh with them when next asked, as for a new map."""
        with self._writing, self._cond:
            if settings == self._settings:
                return
            self._settings = settings
            self._map_version += 1  # a derivation running with the old settings is dropped
            self._rooms, self._current, self._held, self._error = [], None, None, None
        robot = self._inputs.latest("robot_pose")
        if robot is not None and self._map is not None:
            self._ask(float(robot[0]), float(robot[1]))

    def update(self, update: MapUpdate) -> bool:
        """A partial update of the current map (module doc); True when it re-derives the
        robot's room.

        Raises:
            MapUpdateError: refused (no map yet, another frame, outside the map, bad
                data): the map is kept.
        """
        with self._writing:
            with self._cond:
                base, frame = self._map, self._frame
            try:  # outside the lock: a large map's copy does not hold up room_for
                occupancy, changed = apply_update(base, frame, update)
            except MapUpdateError as exc:
                self.refused(str(exc))
                raise
            robot = self._inputs.latest("robot_pose")
            with self._cond:
                self.updates_applied += 1
                if changed is None:
                    return False
                self._map = occupancy
                near = self._invalidate(changed.extent(occupancy.grid), robot)
        if near and robot is not None:
            self._ask(float(robot[0]), float(robot[1]))
        return near

    def refused(self, reason: str) -> None:
        """An update that was not applied (here or by its adapter): counted, reason kept."""
        with self._cond:
            self.updates_refused += 1
            self._refusal = reason

    def room_for(self, robot: tuple[float, float, float] | None) -> NDArray[np.float64]:
        """The polygon of the room the robot is in (module doc); inline, any derivation it
        asks for is made first.

        Raises:
            InputError: 'missing' (no map, no pose, or a derivation pending), 'room'
                (no room can be derived here: the reason).
        """
        try:
            polygon = self._room_for(robot)
        except InputError as exc:
            if not (self._inline and exc.kind == "missing"):
                raise
            return self._room_for(robot)  # derived meanwhile (or still no map, no pose)
        if self._inline and self._request is not None:  # the fallback, a move to derive
            self._drain()
            polygon = self._room_for(robot)
        return polygon

    def _room_for(self, robot: tuple[float, float, float] | None) -> NDArray[np.float64]:
        if robot is None:
            raise InputError("missing", "waiting for robot_pose (room_source 'map' needs it)")
        x, y = float(robot[0]), float(robot[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError("room", f"no room from the map '{self.name}': the robot position "
                                     f"({x}, {y}) is not finite")
        with self._cond:
            if self._map is None:
                raise InputError("missing", "waiting for the map (room_source 'map')")
            for room in self._rooms:
                if room.contains(x, y):
                    if room is not self._current:
                        self._current = room
                        self._publish(room)
                    return room.polygon
            held = self._held
            if held is not None and held.contains(x, y):  # re-derived after an update
                if self._request is None and self._running is None:
                    self._request = (self._map_version, x, y)
                    self._cond.notify_all()
                return held.polygon
            err = self._error
            if err is not None and err[0] == self._map_version:
                _, cell, why, fallback = err
                here = cell == self._cell(x, y)
                if fallback is None and here:
                    raise InputError("room", f"no room from the map '{self.name}': {why}")
                if fallback is not None and (here or fallback.contains(x, y)):
                    if not here and self._request is None and self._running is None:
                        self._request = (self._map_version, x, y)  # moved: derive again
                        self._cond.notify_all()
                    if fallback is not self._current:
                        self._current = fallback
                        self._publish(fallback)
                    return fallback.polygon
        self._ask(x, y)
        raise InputError("missing", f"deriving the room at ({x:.2f}, {y:.2f}) from the map")

    @property
    def current(self) -> DerivedRoom | None:
        with self._cond:
            return self._current

    def describe(self) -> dict[str, str]:
        """For the diagnostics: the current room, the last derivation's time, the error,
        the map updates applied and refused (with the latest refusal's reason)."""
        with self._cond:
            room, err = self._current, self._error
            out = {"room source": "map", "room derivations": str(self.derivations),
                   "room derivation [ms] (latest)": f"{self.last_ms:.1f}"}
            if self._map is None:
                out["room"] = "no map received yet"
            elif err is not None and err[0] == self._map_version and err[3] is not None:
                fb = err[3]
                out["room"] = (f"fallback: {err[2]}; given a {self._settings.fallback_m:g} m "
                               f"square around the robot cut by the walls of map "
                               f"'{self.name}' ({len(fb.polygon) - 1} corners, "
                               f"{fb.area_m2:.1f} m2)")
            elif err is not None and err[0] == self._map_version:
                out["room"] = f"none: {err[2]}"
            elif room is not None:
                out["room"] = (f"{len(room.polygon) - 1} corners, {room.area_m2:.1f} m2 "
                               "(from the map" + ("; being derived again after a map "
                                                  "update)" if room is self._held else ")"))
            else:
                out["room"] = "being derived"
            if self.updates_applied or self.updates_refused:
                out["map updates"] = (f"{self.updates_applied} applied, "
                                      f"{self.updates_refused} refused")
            if self._refusal:
                out["map update refused (latest)"] = self._refusal
        return out

    def close(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    # --------------------------------------------------------------- internal
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        assert self._map is not None
        g = self._map.grid
        return int((x - g.origin_x) // g.resolution), int((y - g.origin_y) // g.resolution)

    def _invalidate(self, box: Extent, robot: tuple[float, float, float] | None) -> bool:
        """Cells in `box` changed (under the lock): drop the rooms whose window it touches,
        mark a derivation reading it stale; whether the robot's room must be derived again."""
        assert self._map is not None
        res = self._map.grid.resolution
        eps, window = 0.5 * res, self._settings.window_m

        def touched(extent: Extent) -> bool:
            return overlaps(box, extent, eps)

        self._rooms = [r for r in self._rooms if not touched(region_extent(r.region))]
        current = self._current
        current_touched = current is not None and touched(region_extent(current.region))
        if current_touched:
            self._held = current  # still given while re-derived (module doc)
        if self._running is not None and touched(window_extent(*self._running, window, res)):
            self._running_stale = True
        near = current_touched or (robot is not None and touched(
            window_extent(float(robot[0]), float(robot[1]), window, res)))
        if near:
            self._error = None  # the reason may be gone with the change
        return near

    def _ask(self, x: float, y: float) -> None:
        with self._cond:
            self._request = (self._map_version, x, y)
            self._cond.notify_all()
        if self._inline:
            self._drain()

    def _publish(self, room: DerivedRoom) -> None:
        """The room becomes the ``room`` input (the next map uses it); a map in another
        frame than the scene's was refused by the node before it came here."""
        try:
            self._inputs.put(ROOM, Stamped(room.polygon, self._frame, 0), self._now_ns())
        except InputError:
            self._inputs.touch()

    def _take(self) -> tuple[int, float, float, OccupancyMap] | None:
        """The request to derive, taken (under the lock); None when there is none to make."""
        while self._request is not None:
            version, x, y = self._request
            self._request = None
            occupancy = self._map
            if occupancy is None or version != self._map_version:
                continue
            if any(r.contains(x, y) for r in self._rooms):
                continue  # derived meanwhile
            self._running, self._running_stale = (x, y), False
            return version, x, y, occupancy
        return None

    def _next(self) -> tuple[int, float, float, OccupancyMap] | None:
        """The next request to derive (waits for one); None when stopped."""
        with self._cond:
            while True:
                while self._request is None and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return None
                job = self._take()
                if job is not None:
                    return job

    def _drain(self) -> None:
        """Inline: make the derivations asked for, one after another."""
        while True:
            with self._cond:
                job = self._take()
            if job is None:
                return
            self._work(*job)

    def _run(self) -> None:
        while (job := self._next()) is not None:
            self._work(*job)

    def _work(self, version: int, x: float, y: float, occupancy: OccupancyMap) -> None:
        """One derivation: the room (or the reason and the fallback), stored and given."""
        t = time.perf_counter()
        error: RoomError | None = None
        fallback: DerivedRoom | None = None
        try:
            room: DerivedRoom | None = derive_room(occupancy, x, y, self._settings)
        except RoomError as exc:
            room, error = None, exc
            try:
                fallback = fallback_room(occupancy, x, y, self._settings)
            except RoomError:
                pass  # not finite: no room at all
        seconds = time.perf_counter() - t
        if not self._store(version, x, y, room, error, fallback, seconds):
            return
        if room is not None:
            self._publish(room)
        else:
            self._inputs.touch()  # the next map takes the fallback or reports the reason
        if self._derived is not None:
            self._derived(seconds, error, fallback)

    def _store(self, version: int, x: float, y: float, room: DerivedRoom | None,
               error: RoomError | None, fallback: DerivedRoom | None, seconds: float) -> bool:
        """Keep a derivation's result; False when it is out of date (a newer map, or an
        update in its window: then it runs again on the new cells)."""
        with self._cond:
            self.derivations += 1
            self.last_ms = 1e3 * seconds
            stale, self._running, self._running_stale = self._running_stale, None, False
            if version != self._map_version:
                return False  # a newer map arrived: its own request follows
            if stale:
                if self._request is None:
                    self._request = (version, x, y)
                return False
            self._held = None
            if room is None:
                assert error is not None
                self._error = (version, self._cell(x, y), error, fallback)
                self._current = None
            else:
                self._error = None
                self._rooms = [room] + self._rooms[:KEEP - 1]
                self._current = room
        return True
