"""The room polygon as the model learned it (sngnn_ros.core.room).

SocNav1 rooms have at most 20 corners, each side a wall node of the graph. A
room from a map has straight walls cut into pieces and walls traced in steps;
`room_as_learned` gives the network the room those outline, and leaves
SocNav1's own rooms as they are.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.room import SOCNAV1_MAX_CORNERS, room_as_learned
from sngnn_ros.core.scene import Entity, Scene, polygon_area, read_socnav1

SQUARE = np.array([(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)])


def cut(room: np.ndarray, pieces: int) -> np.ndarray:
    t = np.arange(pieces)[:, None] / pieces
    n = len(room)
    return np.vstack([room[i] + t * (room[(i + 1) % n] - room[i]) for i in range(n)])


def stairs(room: np.ndarray, step: float) -> np.ndarray:
    """Each side of `room` drawn as axis-aligned steps of about `step` (a wall traced
    on a grid): along the side, one step in x then one in y, corner to corner."""
    out = []
    n = len(room)
    for i in range(n):
        a, b = room[i], room[(i + 1) % n]
        k = max(1, int(math.ceil(np.abs(b - a).max() / step)))
        for j in range(k):
            p, q = a + (b - a) * j / k, a + (b - a) * (j + 1) / k
            out += [p, (q[0], p[1])]
    pts = np.array(out)
    return pts[np.any(pts != np.roll(pts, -1, axis=0), axis=1)]  # no repeated point


def rotated(room: np.ndarray, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    return room @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])


@pytest.fixture(scope="module")
def shipped() -> ComplianceEstimator:
    return ComplianceEstimator.load()


@pytest.mark.parametrize("pieces", [2, 7, 40])
@pytest.mark.parametrize("as_float32", [False, True], ids=["float64", "float32"])
def test_sides_cut_into_pieces_are_the_room_itself(shipped, pieces, as_float32):
    """However its sides are cut (and through a PolygonStamped's float32 points), the
    network is given the four corners, in order, and scores exactly as for the square;
    as given, it scores lower."""
    room = cut(SQUARE, pieces)
    if as_float32:
        room = room.astype(np.float32).astype(np.float64)
    learned = room_as_learned(room, SOCNAV1_MAX_CORNERS, 0.1)
    assert np.array_equal(learned, SQUARE)
    poses = np.array([(0.0, 0.0, 0.0), (-3.5, -3.5, 0.8), (2.0, 1.0, 2.0)])
    person = (Entity(1, 1.0, 0.5, math.pi),)
    for people in ((), person):
        want = shipped.score(Scene(people, (), (), SQUARE), poses)
        assert np.array_equal(shipped.score(Scene(people, (), (), learned), poses), want)
    given = shipped.score(Scene((), (), (), room), poses)
    assert given.max() < want.max() - 0.005  # the empty room: 8 walls already read busier


def test_a_closed_polygon_stays_closed_and_a_room_within_the_limits_stays_as_it_is():
    closed = np.vstack([cut(SQUARE, 3), SQUARE[:1]])
    learned = room_as_learned(closed, SOCNAV1_MAX_CORNERS, 0.1)
    assert np.array_equal(learned, np.vstack([SQUARE, SQUARE[:1]]))
    # an L-shaped room with a 1 cm jog: 8 corners, within SocNav1's 20: kept as it is
    ell = np.array([(0, 0), (6, 0), (6, 3), (3.01, 3), (3.01, 3.01), (3, 3.01), (3, 6), (0, 6)],
                   dtype=np.float64)
    assert room_as_learned(ell, SOCNAV1_MAX_CORNERS, 0.1) is ell
    assert room_as_learned(cut(SQUARE, 40), 0, 0.1).shape == (160, 2)  # 0: as given


def test_socnav1_rooms_are_left_as_they_are(fixture_scenes):
    """The network learned SocNav1's rooms as they are: none has more than 20 corners
    or a corner on a straight side, so none changes."""
    assert all(room_as_learned(ls.scene.room, SOCNAV1_MAX_CORNERS, 0.1) is ls.scene.room
               for ls in fixture_scenes)


def test_no_room_of_either_split_changes(socnav_dir):
    for split in ("socnav_training.json", "socnav_dev.json"):
        rooms = [ls.scene.room for ls in read_socnav1(socnav_dir / split)]
        assert max(len(r) - 1 for r in rooms) <= SOCNAV1_MAX_CORNERS
        assert all(room_as_learned(r, SOCNAV1_MAX_CORNERS, 0.1) is r for r in rooms)


@pytest.mark.parametrize("degrees", [0.0, 20.0, 45.0])
def test_a_stepped_room_scores_like_the_room_it_outlines(shipped, degrees):
    """A 7 m x 5 m room traced in 0.05 m steps (hundreds of corners): the network is given
    its four corners (within a step of the true ones), and the empty room's map is within
    1 cost unit of the rectangle's where both rooms hold the cell; as given, it is off by
    many units."""
    true = rotated(np.array([(-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5)]), degrees)
    room = stairs(true, 0.05)
    assert len(room) > 200
    learned = room_as_learned(room, SOCNAV1_MAX_CORNERS, 0.1)
    assert len(learned) == 4
    assert max(np.hypot(*(learned - c).T).min() for c in true) <= 0.1
    grid, pol = GridGeometry.centred(0.0, 0.0, 8, 8, 0.2), HeadingPolicy.fixed(0.3)

    def costs(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sc = Scene((), (), (), poly)
        m = compute_costmap(shipped, sc, grid, pol, evaluation="exact").cost.astype(int)
        return m, grid.inside(sc.room).reshape(m.shape)

    want, inside = costs(true)
    got, got_in = costs(learned)
    raw, raw_in = costs(room)
    assert np.abs(got - want)[inside & got_in].max() <= 1
    assert np.abs(raw - want)[inside & raw_in].max() >= 10


def test_past_the_limit_the_corners_that_shape_the_room_least_go_first():
    """A 40-gon (no straight sides, every corner 0.04 m off its neighbours' line, under
    the 0.1 m tolerance) becomes the 3..20 corners that shape it most, in order; at
    tolerance 0 it is cut to exactly 20, a subset in the same order, its area within 2 %."""
    t = np.linspace(0.0, 2 * math.pi, 40, endpoint=False)
    gon = np.column_stack([5 * np.cos(t), 5 * np.sin(t)])
    for tol, want in ((0.0, 20), (0.1, None)):
        out = room_as_learned(gon, SOCNAV1_MAX_CORNERS, tol)
        idx = [int(np.flatnonzero((gon == p).all(axis=1))[0]) for p in out]
        assert idx == sorted(idx)
        assert len(out) == want if want else 3 <= len(out) <= 20
    area = abs(polygon_area(np.vstack([gon, gon[:1]])))
    cut20 = room_as_learned(gon, SOCNAV1_MAX_CORNERS, 0.0)
    assert abs(polygon_area(np.vstack([cut20, cut20[:1]]))) > 0.98 * area
    # a triangle with sides cut into pieces keeps its 3 corners, never fewer
    tri = np.array([(0.0, 0.0), (4.0, 0.0), (0.0, 3.0)])
    assert np.array_equal(room_as_learned(cut(tri, 30), 2, 10.0), tri)


def test_a_traced_room_is_scored_as_learned_and_covers_the_cells_it_outlines(shipped):
    """The map of a room traced on a grid covers exactly the traced cells (`outline`), where
    the room as learned (its few corners, within 0.1 m) would cover others along slanted
    walls, and its costs are those of the learned room."""
    true = rotated(np.array([(-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5)]), 20)
    traced = stairs(true, 0.05)
    learned = room_as_learned(traced, SOCNAV1_MAX_CORNERS, 0.1)
    grid, pol = GridGeometry.centred(0.0, 0.0, 8, 8, 0.05), HeadingPolicy.fixed(0.3)
    sc = Scene((), (), (), learned)
    as_learned = compute_costmap(shipped, sc, grid, pol)
    outlined = compute_costmap(shipped, sc, grid, pol, outline=traced)
    want = grid.inside(traced).reshape(outlined.inside.shape)
    assert np.array_equal(outlined.inside, want)
    assert (as_learned.inside != want).sum() > 20  # the learned corners cut other cells
    both = outlined.inside & as_learned.inside
    assert np.array_equal(outlined.cost[both], as_learned.cost[both])
    assert (outlined.cost[~outlined.inside] == -1).all()
