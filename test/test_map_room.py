"""The room the robot is in, from a building map (sngnn_ros.core.map_room, estimator.map_rooms).

On the house map of ../shared/maps (aws_small_house; rooms marked in
test/data/aws_small_house_rooms.json), on rooms drawn into a grid, and on
SocNav1's rooms drawn into a grid and derived back.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from harness import wait_for

from sngnn_ros.core.costmap import GridGeometry
from sngnn_ros.core.map_room import (
    OccupancyMap,
    RoomError,
    RoomSettings,
    derive_room,
    label_components,
    trace_outline,
)
from sngnn_ros.core.room import SOCNAV1_MAX_CORNERS, room_as_learned
from sngnn_ros.core.scene import points_in_polygon, polygon_area
from sngnn_ros.estimator.map_rooms import MapRooms
from sngnn_ros.estimator.pipeline import ROBOT, ROOM, InputError, SceneInputs, Stamped
from sngnn_ros.offline.building_map import draw_room, load_map

ROOT = Path(__file__).resolve().parents[1]
HOUSE = ROOT.parent / "shared" / "maps" / "aws_small_house" / "map.yaml"
MARKED = json.loads((ROOT / "test" / "data" / "aws_small_house_rooms.json").read_text())
needs_house = pytest.mark.skipif(not HOUSE.exists(), reason="../shared/maps not beside the clone")


def flood(mask: np.ndarray, r: int, c: int, eight: bool) -> np.ndarray:
    """The component of (r, c): an independent breadth-first oracle."""
    out = np.zeros_like(mask)
    steps = [(-1, 0), (1, 0), (0, -1), (0, 1)] + ([(-1, -1), (-1, 1), (1, -1), (1, 1)]
                                                 if eight else [])
    todo = [(r, c)]
    out[r, c] = True
    while todo:
        a, b = todo.pop()
        for da, db in steps:
            x, y = a + da, b + db
            if 0 <= x < mask.shape[0] and 0 <= y < mask.shape[1] and mask[x, y] and not out[x, y]:
                out[x, y] = True
                todo.append((x, y))
    return out


@pytest.mark.parametrize("eight", [False, True])
def test_components_match_a_flood_fill(eight):
    rng = np.random.default_rng(3)
    for _ in range(5):
        mask = rng.random((40, 50)) < 0.55
        labels, n = label_components(mask, eight)
        assert set(np.unique(labels)) == set(range(n + 1))
        for r, c in zip(*np.nonzero(mask), strict=True):
            if labels[r, c] == labels[mask][0]:
                assert np.array_equal(labels == labels[r, c], flood(mask, r, c, eight))
                break
        assert n == len({labels[r, c] for r, c in zip(*np.nonzero(mask), strict=True)})


def test_outline_of_an_l_shape():
    m = np.zeros((6, 7), bool)
    m[1:5, 1:3] = True
    m[1:3, 3:6] = True
    pts = trace_outline(m)
    assert len(pts) == 6  # a corner only where it turns
    assert polygon_area(np.vstack([pts, pts[:1]])) == pytest.approx(m.sum())


def box(x0, y0, x1, y1):
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def two_rooms(door_m: float) -> OccupancyMap:
    """Two 5 m x 4 m rooms side by side, a 0.1 m wall between them with a door of door_m
    in its middle, a table (a 1 m square outline) in the left room."""
    occ = draw_room(box(0, 0, 10.1, 4))
    cells = occ.cells.copy()
    g = occ.grid

    def rc(x, y):
        return int((y - g.origin_y) / g.resolution), int((x - g.origin_x) / g.resolution)

    (r0, c0), (r1, _) = rc(5.0, 0), rc(5.0, 4.0)
    cells[r0:r1, c0:c0 + 2] = 100
    lo, hi = rc(5.0, 2 - door_m / 2)[0], rc(5.0, 2 + door_m / 2)[0]
    cells[lo:hi, c0:c0 + 2] = 0
    (a, b), (c, d) = rc(2, 1.5), rc(3, 2.5)
    cells[a:c, b:d] = 100
    cells[a + 1:c - 1, b + 1:d - 1] = -1  # inside the furniture: unknown, as SLAM leaves it
    return OccupancyMap(g, cells)


@pytest.mark.parametrize("door_m", [0.8, 1.0, 2.0])
def test_rooms_are_cut_at_the_door_and_keep_their_furniture(door_m):
    occ = two_rooms(door_m)
    left, right = derive_room(occ, 1.0, 1.0), derive_room(occ, 8.0, 3.0)
    for room, (x0, x1) in ((left, (0, 5.0)), (right, (5.1, 10.1))):
        learned = room_as_learned(room.polygon, SOCNAV1_MAX_CORNERS, 0.1)
        xs = learned[:, 0]
        assert xs.min() == pytest.approx(x0, abs=0.11) and xs.max() == pytest.approx(x1, abs=0.11)
        assert polygon_area(learned) == pytest.approx((x1 - x0) * 4.0, rel=0.03)
    assert left.contains(2.5, 2.0)  # the table is inside the room
    assert not left.contains(8.0, 3.0) and not right.contains(1.0, 1.0)


def test_a_wide_opening_joins_rooms_when_it_is_wider_than_the_wall_gap():
    occ = two_rooms(2.0)  # 1 m of wall on each side: cut by the wall-gap rule only
    assert not derive_room(occ, 1.0, 1.0).contains(8.0, 3.0)
    assert derive_room(occ, 1.0, 1.0, RoomSettings(wall_gap_m=1.5)).contains(8.0, 3.0)


def test_robot_beside_a_wall_snaps_and_bad_places_are_errors():
    occ = two_rooms(0.8)
    assert derive_room(occ, 5.05, 1.0).area_m2 > 15  # in the wall: its nearest free cell
    with pytest.raises(RoomError, match="outside the map") as e:
        derive_room(occ, 50.0, 1.0)
    assert e.value.kind == "outside"
    with pytest.raises(RoomError, match="unknown space") as e:
        derive_room(occ, -0.8, 1.0)
    assert e.value.kind == "unknown"
    unknown = OccupancyMap(occ.grid, np.full_like(occ.cells, -1))
    with pytest.raises(RoomError, match="no free cell in the window") as e:
        derive_room(unknown, 1.0, 1.0)
    with pytest.raises(RoomError, match="not finite"):
        derive_room(occ, float("nan"), 1.0)


def test_work_is_bounded_on_a_4000_cell_square_map():
    """A 200 m x 200 m map of 10 m rooms (4000 x 4000 cells): one derivation looks at the
    window only (tools/map_rooms.py measures the time)."""
    n = 4000
    cells = np.zeros((n, n), np.int8)
    cells[::200, :] = 100
    cells[:, ::200] = 100
    for k in range(100, n, 200):  # a door in every wall
        cells[k - 8:k + 8, ::200] = 0
        cells[::200, k - 8:k + 8] = 0
    occ = OccupancyMap(GridGeometry(0.0, 0.0, 0.05, n, n), cells)
    t = time.perf_counter()
    room = derive_room(occ, 105.0, 105.0)
    assert time.perf_counter() - t < 5.0
    assert room.area_m2 == pytest.approx(9.95 ** 2, rel=0.02)
    assert room.region.width * room.region.height <= (RoomSettings().window_m / 0.05) ** 2


# ------------------------------------------------------------------ the house
def closed(poly: np.ndarray) -> np.ndarray:
    return np.vstack([poly, poly[:1]])


def marked_room(room) -> tuple[str, float, float]:
    """The marked room the derived one is: (name, share of its cells in it, share of the
    marked room's free cells it covers)."""
    g = room.region
    xy = g.cell_centres()[room.inside.ravel()]
    best = ("", 0.0, 0.0)
    for name, spec in MARKED["rooms"].items():
        poly = closed(np.array(spec["polygon"]))
        share = float(points_in_polygon(xy, poly).mean())
        if share > best[1]:
            best = (name, share, 0.0)
    return best


@pytest.fixture(scope="module")
def house() -> OccupancyMap:
    return load_map(HOUSE)


def positions(house: OccupancyMap, poly: np.ndarray, step: float = 1.0) -> list[tuple]:
    """Robot positions every `step` in a marked room, on free cells."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    g = house.grid
    out = []
    for x in np.arange(lo[0] + 0.5, hi[0], step):
        for y in np.arange(lo[1] + 0.5, hi[1], step):
            r, c = int((y - g.origin_y) / g.resolution), int((x - g.origin_x) / g.resolution)
            if points_in_polygon(np.array([[x, y]]), poly)[0] and house.cells[r, c] == 0:
                out.append((float(x), float(y)))
    return out


@needs_house
@pytest.mark.parametrize("name", list(MARKED["rooms"]))
def test_every_position_in_a_house_room_derives_that_room(house, name):
    poly = closed(np.array(MARKED["rooms"][name]["polygon"]))
    pts = positions(house, poly)
    assert len(pts) > 30
    areas = set()
    for x, y in pts:
        room = derive_room(house, x, y)
        got, share, _ = marked_room(room)
        assert got == name and share > 0.97, (x, y, got, share)
        areas.add(round(room.area_m2, 1))
    assert max(areas) <= 1.05 * min(areas), areas  # the same room from anywhere in it


@needs_house
def test_walking_through_the_doorway_switches_rooms_in_the_first_map_after(house):
    """MapRooms as the node uses it: after each step, the first room it gives (a map) is
    the room on the robot's side of the doorway."""
    inputs = SceneInputs("map")
    rooms = MapRooms(inputs, RoomSettings(), lambda: 0)
    try:
        for door in MARKED["doorways"]:
            (x0, y0), (x1, y1) = door["walk"]
            rooms.set_map(house, "map")
            for t in np.linspace(0.0, 1.0, 81):
                x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
                if abs(x - door["crossing_x"]) < 0.1:
                    continue  # in the doorway itself
                inputs.put(ROBOT, Stamped((x, y, 0.0), "map", 0), 0)

                def room(x=x, y=y):
                    try:
                        return [rooms.room_for((x, y, 0.0))]
                    except InputError as exc:
                        assert exc.kind == "missing", exc
                        return None

                polygon = wait_for(room, what="the room")[0]
                assert inputs.latest(ROOM) is polygon
                expect = door["between"][0] if x < door["crossing_x"] else door["between"][1]
                assert marked_room(rooms.current)[0] == expect, (x, y)
        assert rooms.derivations == 2  # once per room: walking within a room derives nothing
    finally:
        rooms.close()


def test_map_rooms_say_why_there_is_no_room_and_give_the_fallback():
    """Off the mapped floor (unknown space beyond the wall) the room is the fallback, a
    square around the robot cut by the map's walls, and the diagnostics name the map, the
    position and the reason; back on the floor, the room; a position that is not finite
    has no room at all."""
    inputs = SceneInputs("map")
    rooms = MapRooms(inputs, RoomSettings(), lambda: 0, name="building_map")
    try:
        with pytest.raises(InputError, match="waiting for the map"):
            rooms.room_for((1.0, 1.0, 0.0))
        rooms.set_map(two_rooms(0.8), "map")
        with pytest.raises(InputError, match="waiting for robot_pose"):
            rooms.room_for(None)

        def room_at(x, y):
            def attempt():
                try:
                    return [rooms.room_for((x, y, 0.0))]
                except InputError as exc:
                    assert exc.kind == "missing", exc
                    return None
            return wait_for(attempt, what="a room")[0]

        fallback = room_at(-0.8, 1.0)
        lo, hi = fallback.min(axis=0), fallback.max(axis=0)
        assert hi[0] - lo[0] <= 12.0 + 1e-6 and hi[1] - lo[1] <= 12.0 + 1e-6
        given = rooms.current  # cut by the map's walls: the floor outside, not the rooms
        assert given.contains(-0.8, 1.0) and not given.contains(1.0, 1.0)
        assert not given.contains(8.0, 3.0) and given.contains(-0.8, 4.5)
        assert inputs.latest(ROOM) is fallback
        said = rooms.describe()["room"]
        assert said.startswith("fallback: the robot at (-0.80, 1.00) is in unknown space")
        assert "'building_map'" in said
        assert room_at(1.0, 1.0) is not fallback  # back on the floor: the room itself
        assert rooms.current.contains(1.0, 1.0) and rooms.current.area_m2 < 21

        with pytest.raises(InputError, match="'building_map': the robot position .* not finite"):
            rooms.room_for((float("nan"), 1.0, 0.0))
    finally:
        rooms.close()


# ------------------------------------------------------------------ SocNav1 rooms
def test_socnav1_rooms_drawn_on_a_grid_come_back(fixture_scenes):
    """Each fixture room drawn at 0.05 m and derived back covers the same cells and, as the
    network is given it, lies within a cell of the polygon (tools/map_rooms.py measures
    the costmaps over the whole dev split)."""
    for ls in fixture_scenes:
        room = ls.scene.room
        occ = draw_room(room)
        got = derive_room(occ, 0.0, 0.0)
        free = occ.cells == 0
        assert np.array_equal(got.inside, free), ls.identifier
        learned = room_as_learned(got.polygon, SOCNAV1_MAX_CORNERS, 0.1)
        assert polygon_area(learned) == pytest.approx(polygon_area(room), rel=0.03)


def test_inline_map_rooms_derive_on_the_callers_thread_at_once():
    """MapRooms(inline=True), as `sngnn bag` uses it: the first call gives the room (or the
    fallback) with no thread and no waiting, the same rooms as the node's thread derives."""
    inputs = SceneInputs("map")
    occ = two_rooms(0.8)
    derived = []
    rooms = MapRooms(inputs, RoomSettings(), lambda: 0, lambda s, e, f: derived.append(e),
                     inline=True)
    try:
        rooms.set_map(occ, "map")
        left = rooms.room_for((1.0, 1.0, 0.0))
        assert np.array_equal(left, derive_room(occ, 1.0, 1.0).polygon)
        assert inputs.latest(ROOM) is left and rooms.derivations == 1 and derived == [None]
        assert rooms.room_for((2.0, 2.0, 0.0)) is left and rooms.derivations == 1
        outside = rooms.room_for((-0.8, 1.0, 0.0))  # unknown space: the fallback, at once
        assert rooms.describe()["room"].startswith("fallback:") and outside is not left
        assert isinstance(derived[-1], RoomError)
    finally:
        rooms.close()
