"""Partial map updates without ROS (issue 35): the patch (sngnn_ros.estimator.map_patch),
the message adapter (on the map_msgs stand-in), and which rooms an update makes
MapRooms derive again (sngnn_ros.estimator.map_rooms).

The maps are test_map_room.two_rooms: two 5 m x 4 m rooms side by side (x 0 .. 5 and
5.1 .. 10.1, y 0 .. 4), a 0.1 m wall between them with a door at y 1.6 .. 2.4; cells
of 0.05 m from (-1, -1).
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
import standins
from harness import wait_for
from sngnn_ros.msg_adapters import AdapterError, occupancy_grid_update_to_update
from std_msgs.msg import Header
from test_map_room import two_rooms

from sngnn_ros.core.costmap import GridGeometry
from sngnn_ros.core.map_room import OccupancyMap, RoomSettings
from sngnn_ros.estimator import map_rooms
from sngnn_ros.estimator.map_patch import ChangedCells, MapUpdate, MapUpdateError, apply_update
from sngnn_ros.estimator.map_rooms import MapRooms
from sngnn_ros.estimator.pipeline import ROBOT, InputError, SceneInputs, Stamped


def small() -> OccupancyMap:
    cells = np.zeros((4, 5), dtype=np.int8)
    cells.setflags(write=False)
    return OccupancyMap(GridGeometry(0.0, 0.0, 1.0, 5, 4), cells)


def update(x: int, y: int, w: int, h: int, data, frame: str = "map") -> MapUpdate:
    return MapUpdate(frame, 0, x, y, w, h, np.asarray(data))


# ------------------------------------------------------------------ the patch


def test_an_update_writes_its_patch_row_major_at_its_cell_into_a_new_map():
    occ = small()
    new, changed = apply_update(occ, "map", update(1, 2, 3, 2, [0, 100, -1, 0, 50, 0]))
    want = np.zeros((4, 5), dtype=np.int8)
    want[2, 1:4] = (0, 100, -1)  # row y = 2, columns x = 1 .. 3
    want[3, 1:4] = (0, 50, 0)
    assert (new.cells == want).all() and new.grid == occ.grid
    assert changed == ChangedCells(2, 4, 2, 4)  # only the cells whose value changed
    assert changed.extent(occ.grid) == (2.0, 2.0, 4.0, 4.0)
    assert not occ.cells.any()  # the old map is untouched (a derivation may read it)
    assert not new.cells.flags.writeable
    same, none = apply_update(new, "map", update(0, 0, 2, 1, [0, 0]))  # values it had
    assert same is new and none is None
    whole, _ = apply_update(occ, "map", update(0, 0, 5, 4, np.full(20, 100)))  # up to the edge
    assert (whole.cells == 100).all()


@pytest.mark.parametrize("args, kind, words", [
    ((update(0, 0, 1, 1, [100]),), "no_map", "before any map"),
    ((update(0, 0, 1, 1, [100], frame="odom"),), "frame", "frame 'odom', the map is in 'map'"),
    ((update(4, 0, 2, 1, [100, 100]),), "outside", "2 x 1 cells at cell (4, 0) does not fit"),
    ((update(0, 3, 1, 2, [100, 100]),), "outside", "does not fit the map of 5 x 4"),
    ((update(-1, 0, 1, 1, [100]),), "outside", "at cell (-1, 0)"),
    ((update(0, 0, 2, 2, [100, 100, 100]),), "size", "2 x 2 cells carries 3 values"),
    ((update(0, 0, 2, 1, [0, 120]),), "values", "-1..100"),
    ((update(0, 0, 2, 1, [-2, 0]),), "values", "got -2 .. 0"),
    ((update(0, 0, 2, 1, [0.0, float("nan")]),), "values", "not integers (NaN)"),
    ((update(0, 0, 2, 1, [0.5, 1.0]),), "values", "not integers (float64)"),
    ((update(0, 0, 1, 1, ["x"]),), "values", "not integers"),
])
def test_bad_updates_are_refused_with_the_reason(args, kind, words):
    occ = None if kind == "no_map" else small()
    with pytest.raises(MapUpdateError, match=words.replace("(", r"\(").replace(")", r"\)")) as e:
        apply_update(occ, "map", *args)
    assert e.value.kind == kind


def test_the_adapter_reads_the_messages_fields():
    assert [f.name for f in dataclasses.fields(standins.OccupancyGridUpdate)] == [
        "header", "x", "y", "width", "height", "data"]
    msg = standins.OccupancyGridUpdate(header=Header(frame_id="/map"), x=3, y=4, width=2,
                                       height=1, data=[100, -1])
    assert msg.data.typecode == "b"  # as rclpy keeps an int8[]
    msg.header.stamp.sec = 7
    got = occupancy_grid_update_to_update(msg)
    assert (got.frame_id, got.stamp_ns, got.x, got.y, got.width, got.height) == \
        ("map", 7_000_000_000, 3, 4, 2, 1)
    assert got.data.dtype == np.int8 and got.data.tolist() == [100, -1]
    msg.header.frame_id = ""
    with pytest.raises(AdapterError, match="frame_id is empty"):
        occupancy_grid_update_to_update(msg)
    with pytest.raises(OverflowError):  # rclpy refuses a value outside int8 too
        standins.OccupancyGridUpdate(data=[200])


# ------------------------------------------------------------ MapRooms


def rooms_of(occ: OccupancyMap, settings: RoomSettings | None = None):
    inputs = SceneInputs("map")
    rooms = MapRooms(inputs, settings or RoomSettings(), lambda: 0)
    rooms.set_map(occ, "map")
    return inputs, rooms


def at(inputs: SceneInputs, rooms: MapRooms, x: float, y: float) -> np.ndarray:
    """The robot at (x, y): its room's polygon once derived."""
    inputs.put(ROBOT, Stamped((x, y, 0.0), "map", 0), 0)

    def room():
        try:
            return [rooms.room_for((x, y, 0.0))]
        except InputError as exc:
            assert exc.kind == "missing", exc
            return None

    return wait_for(room, what=f"the room at ({x}, {y})")[0]


def cell(occ: OccupancyMap, x: float, y: float) -> tuple[int, int]:
    g = occ.grid
    return int(round((x - g.origin_x) / g.resolution)), int(round((y - g.origin_y) / g.resolution))


def wall_update(occ: OccupancyMap, value: int, y0: float = 0.0, y1: float = 4.0) -> MapUpdate:
    """The inner wall (x 5.0 .. 5.1) between y0 and y1 set to `value`."""
    (c, r0), (_, r1) = cell(occ, 5.0, y0), cell(occ, 5.0, y1)
    return update(c, r0, 2, r1 - r0, np.full(2 * (r1 - r0), value))


def padded(occ: OccupancyMap, width_m: float) -> OccupancyMap:
    """The same map, its unknown margin widened to the east to width_m."""
    g = occ.grid
    w = int(round(width_m / g.resolution))
    cells = np.full((g.height, w), -1, dtype=np.int8)
    cells[:, :g.width] = occ.cells
    return OccupancyMap(GridGeometry(g.origin_x, g.origin_y, g.resolution, w, g.height), cells)


def x_extent(polygon: np.ndarray) -> tuple[float, float]:
    return float(polygon[:, 0].min()), float(polygon[:, 0].max())


def test_an_update_near_the_robot_derives_its_room_again():
    occ = two_rooms(0.8)
    inputs, rooms = rooms_of(occ)
    try:
        assert x_extent(at(inputs, rooms, 4.0, 2.0)) == pytest.approx((0.0, 5.0), abs=0.11)
        assert rooms.update(wall_update(occ, 0)) is True  # the wall opened: one room
        wait_for(lambda: rooms.current is not None
                 and x_extent(rooms.current.polygon)[1] > 10.0, what="the joined room")
        assert x_extent(at(inputs, rooms, 4.0, 2.0)) == pytest.approx((0.0, 10.1), abs=0.11)
        assert rooms.derivations == 2
        opened = rooms.current
        rooms.update(wall_update(occ, 100))  # closed again, the door too
        wait_for(lambda: rooms.current is not opened, what="the room after the wall closed")
        assert x_extent(at(inputs, rooms, 4.0, 2.0)) == pytest.approx((0.0, 5.0), abs=0.11)
        assert rooms.derivations == 3
        assert rooms.describe()["map updates"] == "2 applied, 0 refused"
    finally:
        rooms.close()


def test_an_update_far_from_the_robot_derives_nothing():
    occ = padded(two_rooms(0.8), 40.0)  # 40 m wide: x -1 .. 39, the rooms at its west end
    inputs, rooms = rooms_of(occ)
    try:
        before = at(inputs, rooms, 4.0, 2.0)
        room = rooms.current
        c, r = cell(occ, 30.0, 1.0)  # beyond the window of 24 m around the robot (x < 16)
        assert rooms.update(update(c, r, 10, 10, np.full(100, 100))) is False
        assert rooms.room_for((4.0, 2.0, 0.0)) is before and rooms.current is room
        assert rooms.derivations == 1
        assert (rooms._map.cells[r:r + 10, c:c + 10] == 100).all()  # the map has it
        assert rooms.describe()["map updates"] == "1 applied, 0 refused"
    finally:
        rooms.close()


def test_an_update_drops_the_kept_rooms_it_touches_and_no_others():
    """A 6 m window: the left room's window (x -1 .. 5) and the right one's (5 .. 11) do
    not meet. An obstacle put in the right room, the robot in the left one: nothing is
    derived, but walking back into the right room derives it again."""
    occ = two_rooms(0.8)
    inputs, rooms = rooms_of(occ, RoomSettings(window_m=6.0))
    try:
        at(inputs, rooms, 2.0, 2.0)
        right = at(inputs, rooms, 8.0, 2.0)
        at(inputs, rooms, 2.0, 2.0)
        assert rooms.derivations == 2  # both rooms kept
        c, r = cell(occ, 8.0, 3.0)
        assert rooms.update(update(c, r, 10, 10, np.full(100, 100))) is False
        assert rooms.derivations == 2
        again = at(inputs, rooms, 8.0, 2.0)
        assert rooms.derivations == 3 and again is not right
        at(inputs, rooms, 2.0, 2.0)
        assert rooms.derivations == 3  # the left room was kept
    finally:
        rooms.close()


@pytest.fixture
def gate(monkeypatch):
    """Derivations wait while the gate is closed (gate.clear()); open by default."""
    opened = threading.Event()
    opened.set()
    real = map_rooms.derive_room

    def gated(*args, **kwargs):
        assert opened.wait(10.0)
        return real(*args, **kwargs)

    monkeypatch.setattr(map_rooms, "derive_room", gated)
    return opened


def test_while_the_room_is_derived_again_the_robot_keeps_it_only_while_in_it(gate):
    occ = two_rooms(0.8)
    inputs, rooms = rooms_of(occ)
    try:
        left = at(inputs, rooms, 4.0, 2.0)
        gate.clear()
        rooms.update(wall_update(occ, 0))
        assert rooms.room_for((4.0, 2.0, 0.0)) is left  # maps go on meanwhile
        assert "being derived again" in rooms.describe()["room"]
        with pytest.raises(InputError, match="deriving"):  # not in it: no room, as always
            rooms.room_for((8.0, 2.0, 0.0))
        gate.set()
        wait_for(lambda: rooms.current is not None and rooms.current.contains(8.0, 2.0),
                 what="the joined room")
    finally:
        gate.set()
        rooms.close()


def test_a_derivation_running_on_cells_an_update_changed_runs_again(gate):
    occ = two_rooms(0.8)
    inputs, rooms = rooms_of(occ)
    try:
        gate.clear()
        inputs.put(ROBOT, Stamped((4.0, 2.0, 0.0), "map", 0), 0)
        with pytest.raises(InputError, match="deriving"):
            rooms.room_for((4.0, 2.0, 0.0))
        wait_for(lambda: rooms._running is not None, what="the derivation to start")
        rooms.update(wall_update(occ, 0))  # while it reads the old cells
        gate.set()
        polygon = at(inputs, rooms, 4.0, 2.0)
        assert x_extent(polygon) == pytest.approx((0.0, 10.1), abs=0.11)  # the new cells'
        assert rooms.derivations == 2  # the first one's result was thrown away
    finally:
        gate.set()
        rooms.close()


def test_refused_updates_keep_the_map_and_say_why():
    inputs = SceneInputs("map")
    rooms = MapRooms(inputs, RoomSettings(), lambda: 0)
    try:
        with pytest.raises(MapUpdateError, match="before any map"):
            rooms.update(update(0, 0, 1, 1, [100]))
        occ = two_rooms(0.8)
        rooms.set_map(occ, "map")
        with pytest.raises(MapUpdateError, match="does not fit"):
            rooms.update(update(240, 0, 5, 1, [100] * 5))
        assert rooms._map is occ
        d = rooms.describe()
        assert d["map updates"] == "0 applied, 2 refused"
        assert "does not fit the map of 242 x 120 cells" in d["map update refused (latest)"]
    finally:
        rooms.close()
