"""Rooms from real SLAM maps (issue 43): outlines that close, rooms the node takes, open
floors whose room is the floor, the fallback room, and large floors without a cost floor.

On synthetic maps that reproduce what SLAM leaves (`building_map.slam_hall`: ragged walls,
shelves and pillars, 0.05 m and 0.03 m cells), and on Nav2's depot and the AWS house of
../shared/maps when they are beside the clone (skipped with the reason otherwise). The
same maps go through the node over DDS in test_node_map_room.py; tools/map_rooms.py
measures the time.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_map_room import box, two_rooms

from sngnn_ros.core.map_room import (
    OccupancyMap,
    RoomError,
    RoomSettings,
    derive_room,
    fallback_room,
    label_components,
    trace_outline,
)
from sngnn_ros.core.scene import polygon_area
from sngnn_ros.offline.building_map import draw_room, load_map, slam_hall

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT.parent / "shared" / "maps"
DEPOT, HOUSE = MAPS / "nav2_depot" / "map.yaml", MAPS / "aws_small_house" / "map.yaml"
needs_depot = pytest.mark.skipif(not DEPOT.exists(), reason=f"{DEPOT} is not beside the clone")
needs_maps = pytest.mark.skipif(not (DEPOT.exists() and HOUSE.exists()),
                                reason=f"{MAPS} is not beside the clone")


def without_holes(mask: np.ndarray) -> np.ndarray:
    """`mask` with the pockets not 8-connected to the edge added."""
    out, _ = label_components(~mask, eight=True)
    edge = np.unique(np.concatenate([out[0], out[-1], out[:, 0], out[:, -1]]))
    return mask | ~np.isin(out, edge[edge > 0])


def test_the_outline_closes_where_cells_of_the_region_touch_only_at_a_corner():
    """Random 4-connected regions full of cells that meet diagonally: the outline is one
    closed loop around the region (its area is the region's), never a part of it."""
    rng = np.random.default_rng(0)
    for _ in range(60):
        mask = rng.random((30, 40)) < rng.uniform(0.45, 0.7)
        labels, n = label_components(mask)
        sizes = np.bincount(labels.ravel())[1:]
        region = without_holes(labels == 1 + int(np.argmax(sizes)))
        pts = trace_outline(region)
        assert polygon_area(np.vstack([pts, pts[:1]])) == pytest.approx(region.sum())
    hook = np.zeros((7, 8), bool)  # two blocks touching at a corner, joined around a pocket
    hook[1:3, 1:3] = hook[3:5, 3:5] = True
    hook[1, 3:6] = hook[1:5, 5] = True
    pts = trace_outline(hook)  # the pocket is open to the outside at the corner
    assert polygon_area(np.vstack([pts, pts[:1]])) == hook.sum()
    assert sum(bool(np.array_equal(p, (3.0, 3.0))) for p in pts) == 2  # passed twice


def coverage(occ: OccupancyMap, room, x: float, y: float, half: float = 4.0) -> float:
    """The share of the free cells of the 8 m square around (x, y) in `room`."""
    g = occ.grid
    xs = g.origin_x + (np.arange(g.width) + 0.5) * g.resolution
    ys = g.origin_y + (np.arange(g.height) + 0.5) * g.resolution
    cols = np.flatnonzero(np.abs(xs - x) < half)
    rows = np.flatnonzero(np.abs(ys - y) < half)
    sub = occ.cells[np.ix_(rows, cols)]
    rr, cc = np.nonzero((sub >= 0) & (sub < 65))
    return float(np.mean([room.contains(xs[cols[c]], ys[rows[r]])
                          for r, c in zip(rr, cc, strict=True)]))


def free_positions(occ: OccupancyMap, step: float) -> list[tuple[float, float]]:
    g = occ.grid
    out = []
    for y in np.arange(g.origin_y + step / 2, g.origin_y + g.height * g.resolution, step):
        for x in np.arange(g.origin_x + step / 2, g.origin_x + g.width * g.resolution, step):
            if 0 <= occ.cells[int((y - g.origin_y) / g.resolution),
                              int((x - g.origin_x) / g.resolution)] < 65:
                out.append((float(x), float(y)))
    return out


@pytest.mark.parametrize("resolution, seed", [(0.05, 2), (0.03, 1)])
def test_a_slam_shop_floor_gives_a_room_the_node_takes_and_it_is_the_floor(resolution, seed):
    """The maps that gave 4000-corner rooms in seconds (ragged walls, shelves 0.8 m deep
    with aisles of 0.9-1.8 m): from anywhere on the floor the room has no more corners than
    the node takes (max_room_vertices) and covers the floor around the robot, not the aisle
    it stands in; cut to fewer corners it still outlines the same floor."""
    occ = slam_hall(30, 20, resolution, seed=seed)
    settings = RoomSettings()
    for x, y in free_positions(occ, 3.0):
        try:
            room = derive_room(occ, x, y)
        except RoomError:
            continue  # on a speck of unknown: the fallback's case
        assert len(room.polygon) - 1 <= settings.max_corners
        assert coverage(occ, room, x, y) >= 0.9, (x, y)
    room = derive_room(occ, 15.0, 10.0)
    few = derive_room(occ, 15.0, 10.0, RoomSettings(max_corners=40))
    assert len(room.polygon) - 1 > 40 >= len(few.polygon) - 1
    assert polygon_area(few.polygon) == pytest.approx(polygon_area(room.polygon), rel=0.03)


def test_racks_with_narrow_aisles_are_furniture_and_a_thin_wall_with_two_doors_a_wall():
    """A hall with racks 10 m long and 1 m deep, aisles 0.8 m wide (narrower than a door):
    one room. Two rooms split by a 0.1 m wall standing free between two doors (a piece of
    wall 3.2 m long, connected to nothing): still two rooms."""
    occ = draw_room(box(0, 0, 20, 12))
    cells, g = occ.cells.copy(), occ.grid

    def rc(x, y):
        return int((y - g.origin_y) / g.resolution), int((x - g.origin_x) / g.resolution)

    for k in range(4):
        (r0, c0), (r1, c1) = rc(5.0, 3.0 + 1.8 * k), rc(15.0, 4.0 + 1.8 * k)
        cells[r0:r1, c0:c1] = 100
        cells[r0 + 2:r1 - 2, c0 + 2:c1 - 2] = -1  # the inside of a rack: never seen
    hall = OccupancyMap(g, cells)
    aisle = derive_room(hall, 10.0, 4.4)  # between the first two racks
    assert aisle.contains(2.0, 10.0) and aisle.contains(18.0, 1.0)
    assert aisle.area_m2 > 0.95 * 20 * 12
    split = two_rooms(0.8)
    cells, g = split.cells.copy(), split.grid
    (lo, c), (hi, _) = rc(5.0, 0.4), rc(5.0, 3.6)
    (r0, _), (r1, _) = rc(5.0, 0.0), rc(5.0, 4.0)
    cells[r0:r1, c:c + 2] = 0
    cells[lo:hi, c:c + 2] = 100  # the wall from y 0.4 to 3.6, doors of 0.4 m at both ends
    walled = OccupancyMap(g, cells)
    left = derive_room(walled, 1.0, 1.0)
    assert not left.contains(8.0, 3.0) and left.area_m2 < 21


@needs_depot
@pytest.mark.slow
def test_on_the_depot_the_room_is_the_hall_from_every_free_position_of_a_1_m_grid():
    """Nav2's depot: one hall with pillars, pallets and shelving; at every free position of
    a 1 m grid (in the middle of a pallet block the laser saw under included) the room
    covers at least 90 % of the free cells of the robot's 8 m map."""
    occ = load_map(DEPOT)
    shares = [coverage(occ, derive_room(occ, x, y), x, y) for x, y in free_positions(occ, 1.0)]
    assert len(shares) > 400 and min(shares) >= 0.9


def test_where_no_room_is_found_the_fallback_is_a_square_cut_by_the_walls():
    occ = two_rooms(0.8)  # free inside 0..10.1 x 0..4, a wall around, 1 m of unknown
    with pytest.raises(RoomError, match="unknown space"):
        derive_room(occ, -0.8, 1.0)
    beside = fallback_room(occ, -0.8, 1.0)
    lo, hi = beside.polygon.min(axis=0), beside.polygon.max(axis=0)
    assert np.all(hi - lo <= 12.0 + 1e-9) and beside.contains(-0.8, 1.0)
    assert not beside.contains(1.0, 1.0)  # the rooms behind the wall are not in it
    off = fallback_room(occ, 60.0, 60.0)  # off the map: the square itself
    assert off.area_m2 == pytest.approx(144.0) and off.contains(60.0, 60.0)
    in_wall = fallback_room(occ, 5.05, 0.0)
    assert in_wall.area_m2 == pytest.approx(144.0)
    inside = fallback_room(occ, 1.0, 1.0)  # on the floor: the floor within the square
    assert inside.contains(1.0, 1.0) and not inside.contains(-0.5, 1.0)
    with pytest.raises(RoomError, match="not finite"):
        fallback_room(occ, float("nan"), 0.0)


@needs_maps
def test_the_empty_depot_floor_costs_no_more_than_an_empty_house_room(shipped_model_path):
    """The depot hall (30 m x 15 m) costs, empty, no more than the rooms of the house do
    (median over the robot's 8 m map, the node's defaults, positions 3 m apart), where the
    whole hall given to the network cost about twice as much; a person in the hall costs
    as in a room of SocNav1's size."""
    from sngnn_ros.core.scene import Entity, Scene
    from sngnn_ros.estimator.bounds import Bounds, learned_room
    from sngnn_ros.estimator.estimation import map_job, published
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.estimator.pipeline import grid_for
    from sngnn_ros.estimator.scorer import make_scorer

    # the linear cost shows the floor that the room clip removes (the default shape,
    # disturbing, publishes every empty floor as free, clipped or not)
    cfg = EstimatorConfig(resolution=0.1, cost_shape="power")
    scorer = make_scorer(str(shipped_model_path), cfg.chunk, 1, in_process=True,
                         nearest=cfg.nearest)

    def cost_map(polygon, x, y, clip, people=()):
        bounds = Bounds.of(cfg) if clip else replace(Bounds.of(cfg), room_clip_m=0.0)
        net = learned_room(polygon, bounds, (x, y))
        res = scorer.costmap(map_job(("t", x, y, clip, len(people)), Scene(people, room=net),
                                     grid_for(cfg, (x, y, 0.0)), cfg, (x, y, 0.0), polygon))
        return published(res.costmap, cfg).cost

    def floor(path, clip=True):
        occ = load_map(path)
        medians = []
        for x, y in free_positions(occ, 3.0):
            try:
                polygon = derive_room(occ, x, y).polygon
            except RoomError:
                continue
            cost = cost_map(polygon, x, y, clip)
            medians.append(float(np.median(cost[cost >= 0])))
        return float(np.median(medians))

    try:
        house, depot, whole = floor(HOUSE), floor(DEPOT), floor(DEPOT, clip=False)
        assert depot <= house < whole, (depot, house, whole)
        occ = load_map(DEPOT)
        person = (Entity(1, 16.0, 7.5, np.pi),)
        hall = cost_map(derive_room(occ, 15.0, 7.5).polygon, 15.0, 7.5, True, person)
        socnav = cost_map(box(9.0, 1.5, 21.0, 13.5), 15.0, 7.5, True, person)
        near = np.zeros_like(hall, bool)
        near[30:50, 40:60] = True  # 2 m around the robot and the person
        assert np.abs(hall[near].astype(int) - socnav[near]).mean() < 3
    finally:
        scorer.close()
