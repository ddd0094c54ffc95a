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
- no room can be derived (no map yet, the robot outside the map or in
  occupied or unknown space): `InputError('room')` with the reason; the
  derivation is retried only once the robot has moved a cell or the map
  changed.

At most one derivation runs at a time; requests that arrive meanwhile
collapse into the newest one.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..core.map_room import DerivedRoom, OccupancyMap, RoomError, RoomSettings, derive_room
from .pipeline import ROOM, InputError, SceneInputs, Stamped

__all__ = ["MapRooms"]

KEEP = 4  # rooms of the current map kept (a robot in a doorway switches without deriving)


class MapRooms:
    """See the module docstring.

    Args:
        inputs: where the derived room goes (as the ``room`` input).
        now_ns: the node clock [ns] (the room's arrival).
        derived: called after a derivation (``(seconds, error or None)``): logs, counts.
    """

    def __init__(self, inputs: SceneInputs, settings: RoomSettings, now_ns: Callable[[], int],
                 derived: Callable[[float, RoomError | None], None] | None = None) -> None:
        self._inputs = inputs
        self._settings = settings
        self._now_ns = now_ns
        self._derived = derived
        self._cond = threading.Condition()
        self._map: OccupancyMap | None = None
        self._frame = ""
        self._map_version = 0
        self._rooms: list[DerivedRoom] = []  # of the current map, newest first
        self._current: DerivedRoom | None = None
        self._error: tuple[int, tuple[int, int], RoomError] | None = None
        self._request: tuple[int, float, float] | None = None
        self._busy = False
        self._stopped = False
        self.derivations = 0
        self.last_ms = 0.0
        self._thread = threading.Thread(target=self._run, name="sngnn-rooms", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ any thread
    def set_map(self, occupancy: OccupancyMap, frame_id: str) -> None:
        """A new map (the ``map`` topic): its rooms are derived afresh when next asked."""
        with self._cond:
            self._map, self._frame = occupancy, frame_id
            self._map_version += 1
            self._rooms, self._current, self._error = [], None, None
        robot = self._inputs.latest("robot_pose")
        if robot is not None:
            self._ask(float(robot[0]), float(robot[1]))

    def room_for(self, robot: tuple[float, float, float] | None) -> NDArray[np.float64]:
        """The polygon of the room the robot is in (module doc).

        Raises:
            InputError: 'missing' (no map, no pose, or a derivation pending), 'room'
                (no room can be derived here: the reason).
        """
        if robot is None:
            raise InputError("missing", "waiting for robot_pose (room_source 'map' needs it)")
        x, y = float(robot[0]), float(robot[1])
        with self._cond:
            if self._map is None:
                raise InputError("missing", "waiting for the map (room_source 'map')")
            for room in self._rooms:
                if room.contains(x, y):
                    if room is not self._current:
                        self._current = room
                        self._publish(room)
                    return room.polygon
            err = self._error
            if err is not None and err[0] == self._map_version and err[1] == self._cell(x, y):
                raise InputError("room", f"no room from the map: {err[2]}")
        self._ask(x, y)
        raise InputError("missing", f"deriving the room at ({x:.2f}, {y:.2f}) from the map")

    @property
    def current(self) -> DerivedRoom | None:
        with self._cond:
            return self._current

    def describe(self) -> dict[str, str]:
        """For the diagnostics: the current room, the last derivation's time, the error."""
        with self._cond:
            room, err = self._current, self._error
            out = {"room source": "map", "room derivations": str(self.derivations),
                   "room derivation [ms] (latest)": f"{self.last_ms:.1f}"}
            if self._map is None:
                out["room"] = "no map received yet"
            elif err is not None and err[0] == self._map_version:
                out["room"] = f"none: {err[2]}"
            elif room is not None:
                out["room"] = (f"{len(room.polygon) - 1} corners, {room.area_m2:.1f} m2 "
                               "(from the map)")
            else:
                out["room"] = "being derived"
        return out

    def close(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)

    # --------------------------------------------------------------- internal
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        assert self._map is not None
        g = self._map.grid
        return int((x - g.origin_x) // g.resolution), int((y - g.origin_y) // g.resolution)

    def _ask(self, x: float, y: float) -> None:
        with self._cond:
            self._request = (self._map_version, x, y)
            self._cond.notify_all()

    def _publish(self, room: DerivedRoom) -> None:
        """The room becomes the ``room`` input (the next map uses it); a map in another
        frame than the scene's was refused by the node before it came here."""
        try:
            self._inputs.put(ROOM, Stamped(room.polygon, self._frame, 0), self._now_ns())
        except InputError:
            self._inputs.touch()

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._request is None and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return
                version, x, y = self._request  # type: ignore[misc]
                self._request = None
                occupancy = self._map
                if occupancy is None or version != self._map_version:
                    continue
                if any(r.contains(x, y) for r in self._rooms):
                    continue  # derived meanwhile
            t = time.perf_counter()
            error: RoomError | None = None
            try:
                room: DerivedRoom | None = derive_room(occupancy, x, y, self._settings)
            except RoomError as exc:
                room, error = None, exc
            seconds = time.perf_counter() - t
            with self._cond:
                self.derivations += 1
                self.last_ms = 1e3 * seconds
                if version != self._map_version:
                    continue  # a newer map arrived: its own request follows
                if room is None:
                    assert error is not None
                    self._error = (version, self._cell(x, y), error)
                    self._current = None
                else:
                    self._error = None
                    self._rooms = [room] + self._rooms[:KEEP - 1]
                    self._current = room
            if room is not None:
                self._publish(room)
            else:
                self._inputs.touch()  # the next map reports the reason
            if self._derived is not None:
                self._derived(seconds, error)
