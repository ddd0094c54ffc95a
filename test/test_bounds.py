"""`sngnn_ros.estimator.bounds`: what is left out of a scene before planning, and its effect."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.scene import Entity
from sngnn_ros.estimator.bounds import Bounds, Region, bound_snapshot, radius_effect
from sngnn_ros.estimator.pipeline import InputError, InteractionRef, Snapshot

ROOM = np.array([(-6.0, -6.0), (6.0, -6.0), (6.0, 6.0), (-6.0, 6.0)])  # of SocNav1's size
GRID = Region(-4.0, -4.0, 4.0, 4.0)


def snap(people, objects=(), inter=None, room=ROOM) -> Snapshot:
    return Snapshot(1, "map", tuple(people), tuple(objects), room, (0.0, 0.0, 0.0), inter, 0, 0)


def person(x: float, y: float) -> Entity:
    return Entity(0, x, y, 0.0)


def test_region_distance() -> None:
    d = GRID.distance(np.array([(0.0, 0.0), (5.0, 0.0), (-7.0, 8.0), (4.0, -4.0)]))
    np.testing.assert_allclose(d, [0.0, 1.0, 5.0, 0.0])
    r = Region.around(np.array([(1.0, 2.0), (-1.0, 5.0)]))
    assert (r.x0, r.y0, r.x1, r.y1) == (-1.0, 2.0, 1.0, 5.0) and r.centre == (0.0, 3.5)


def test_far_entities_are_left_out_and_interactions_follow() -> None:
    people = [person(1, 0), person(20, 0), person(2, 1), person(4.5, 0)]
    objects = [Entity(0, -30.0, 0.0, 0.0), Entity(0, 0.0, 3.0, 0.0)]
    inter = (InteractionRef(0, 2, False), InteractionRef(1, 2, False), InteractionRef(2, 1, True),
             InteractionRef(2, 0, True))
    out, dropped = bound_snapshot(snap(people, objects, inter), GRID, Bounds(1.0, 0, 0, 0))
    assert [e.x for e in out.people] == [1, 2, 4.5]
    assert [e.x for e in out.objects] == [0.0]
    # people[2] is now people[1]; objects[1] is now objects[0]; links to dropped ones are gone
    assert out.interactions == (InteractionRef(0, 1, False), InteractionRef(1, 0, True))
    assert dropped == {"people_far": 1, "people_over_cap": 0, "objects_far": 1,
                       "objects_over_cap": 0}


def test_caps_keep_the_nearest_in_their_order() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-4, 4, (500, 2))
    people = [person(x, y) for x, y in xy]
    out, dropped = bound_snapshot(snap(people), GRID, Bounds(0.0, 20, 0, 0))
    assert len(out.people) == 20 and dropped["people_over_cap"] == 480
    d = np.hypot(xy[:, 0], xy[:, 1])
    kept = sorted(np.argsort(d)[:20])
    assert [(e.x, e.y) for e in out.people] == [tuple(xy[i]) for i in kept]


def test_nothing_to_drop_returns_the_same_snapshot_and_big_rooms_are_refused() -> None:
    s = snap([person(1, 1)])
    out, dropped = bound_snapshot(s, GRID, Bounds(3.0, 100, 50, 100))
    assert out is s and not any(dropped.values())
    t = np.linspace(0, 2 * math.pi, 200, endpoint=False)
    round_room = np.column_stack([10 * np.cos(t), 10 * np.sin(t)])
    with pytest.raises(InputError, match="200 corners.*max_room_vertices"):
        bound_snapshot(snap([person(1, 1)], room=round_room), GRID, Bounds(0.0, 0, 0, 100))


def test_a_room_past_socnav1s_corners_is_given_as_the_room_it_outlines() -> None:
    """A 200-point round room (within max_room_vertices) is given to the network with at
    most room_corners corners, computed once per room: the next snapshot with the same
    polygon gets the same array, which nobody can change; room_corners 0 keeps it."""
    t = np.linspace(0, 2 * math.pi, 200, endpoint=False)
    round_room = np.column_stack([7 * np.cos(t), 7 * np.sin(t)])  # within SocNav1's size
    s = snap([person(1, 1)], room=round_room)
    bounds = Bounds(0.0, 0, 0, 2000, room_corners=20, room_tolerance_m=0.1)
    out, dropped = bound_snapshot(s, GRID, bounds)
    assert 3 <= len(out.room) <= 20 and not any(dropped.values())
    assert all(any(np.array_equal(c, p) for p in round_room) for c in out.room)
    again, _ = bound_snapshot(snap([person(2, 2)], room=round_room.copy()), GRID, bounds)
    assert again.room is out.room and not out.room.flags.writeable
    kept, _ = bound_snapshot(s, GRID, Bounds(0.0, 0, 0, 2000, room_corners=0))
    assert kept is s


def test_a_room_larger_than_socnav1s_reaches_the_network_as_the_square_around_the_map() -> None:
    """A 30 m x 15 m hall (a depot) is given to the network as its part within the
    room_clip_m square around the region's centre, wherever that is; a 14 m room, within
    SocNav1's sizes, and room_clip_m 0 keep the room whole."""
    hall = np.array([(0.0, 0.0), (30.0, 0.0), (30.0, 15.0), (0.0, 15.0)])
    bounds = Bounds(0.0, 0, 0, 2000, room_clip_m=12.0)
    for cx, cy in ((5.0, 3.0), (15.0, 7.5), (28.0, 14.0)):
        region = Region(cx - 4.0, cy - 4.0, cx + 4.0, cy + 4.0)
        out, _ = bound_snapshot(snap([person(cx + 1, cy)], room=hall), region, bounds)
        lo, hi = out.room.min(axis=0), out.room.max(axis=0)
        np.testing.assert_allclose(lo, [max(cx - 6, 0), max(cy - 6, 0)])
        np.testing.assert_allclose(hi, [min(cx + 6, 30), min(cy + 6, 15)])
        assert len(np.unique(out.room, axis=0)) == 4  # a rectangle: the hall cut by the box
    whole, _ = bound_snapshot(snap([person(1, 1)], room=hall), GRID,
                              Bounds(0.0, 0, 0, 2000, room_clip_m=0.0))
    assert whole.room is hall
    room14 = np.array([(-7.0, -5.0), (7.0, -5.0), (7.0, 5.0), (-7.0, 5.0)])
    kept, _ = bound_snapshot(snap([person(1, 1)], room=room14), GRID, bounds)
    assert kept.room is room14


def test_radius_effect_is_measured_not_assumed(fixture_scenes) -> None:
    est = ComplianceEstimator.load()
    scenes = [ls.scene for ls in fixture_scenes[:20]]
    far, near = radius_effect(scenes, est, [1000.0, 0.01], size_m=4.0, resolution=0.25)
    assert far["scenes_losing_entities"] == 0 and far["max_share_changed_cells"] == 0
    assert near["scenes_losing_entities"] > 0
    # dropping everything beyond 1 cm of a 4 m grid changes some published cells
    assert near["scenes_with_changed_cells"] > 0 and near["max_abs_delta_compliance_at_robot"] > 0
    assert 0 < near["max_share_changed_cells"] <= 1


def test_default_caps_keep_every_person_a_cell_of_the_default_map_sees(shipped_model_path):
    """Each pose sees its nearest 20 people; in a crowd of one person per square metre the
    default caps (relevance radius, max_people) must keep every person that is among the
    nearest 20 of some cell of the default 8 m grid. With the former cap of 100 the map's
    corners lost the people beyond them (docs/crowds.md: a cell 79 units too low)."""
    from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
    from sngnn_ros.core.scene import Scene
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.offline.bench import crowd_scene

    cfg = EstimatorConfig()
    hall = crowd_scene(576, 24.0, seed=0)  # 24 m x 24 m, one person per m2
    people = tuple(Entity(i + 1, h.x, h.y, h.yaw) for i, h in enumerate(hall.humans))
    bounds = Bounds.of(cfg)
    grid_m = cfg.grid_width_m
    out, dropped = bound_snapshot(snap(people, room=hall.room),
                                  Region(-grid_m / 2, -grid_m / 2, grid_m / 2, grid_m / 2), bounds)
    assert dropped["people_over_cap"] > 0  # the cap is at work
    est = ComplianceEstimator.load(shipped_model_path)
    grid = GridGeometry.centred(0.0, 0.0, grid_m, grid_m, 0.2)
    pol = HeadingPolicy.fixed(0.0)
    kept = compute_costmap(est, Scene(out.people, (), (), hall.room), grid, pol)
    within = bound_snapshot(snap(people, room=hall.room),
                            Region(-grid_m / 2, -grid_m / 2, grid_m / 2, grid_m / 2),
                            Bounds(cfg.relevance_radius_m, 0, 0, 0))[0]
    every = compute_costmap(est, Scene(within.people, (), (), hall.room), grid, pol)
    assert np.array_equal(kept.cost, every.cost)
