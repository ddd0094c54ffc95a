"""The task rule of `sngnn navigate --scenes` (offline.navigate.tasks) and its rooms
(offline.navigate.rooms), on the SocNav1 fixture: every task keeps the rule."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from sngnn_ros.core.scene import points_in_polygon
from sngnn_ros.offline.navigate.planner import plan_path
from sngnn_ros.offline.navigate.rooms import OBJECT, PEOPLE, RoomWorld, segment_distance
from sngnn_ros.offline.navigate.tasks import CONTROL, TaskRule, room_tasks

pytest.importorskip("skimage")


@pytest.fixture(scope="module")
def tasks(_fixture_scenes_cache):
    return room_tasks(list(_fixture_scenes_cache))


def test_the_fixture_makes_tasks_of_every_kind_each_scenario_once(tasks, _fixture_scenes_cache):
    kinds = Counter(t.kind for t in tasks)
    assert kinds[PEOPLE] >= 5 and kinds[OBJECT] >= 5 and kinds[CONTROL] >= 5, kinds
    per_scene = Counter((t.identifier, t.kind) for t in tasks)
    assert max(per_scene.values()) == 1  # at most one task of each kind per scene
    assert len({t.key()["task"] for t in tasks}) == len(tasks)
    again = room_tasks(list(_fixture_scenes_cache) * 2)  # the same scenario twice: once
    assert [t.key() for t in again] == [t.key() for t in tasks]


def test_every_task_crosses_its_pair_in_the_middle_from_clear_places(tasks):
    rule = TaskRule()
    for t in tasks:
        (px, py), (qx, qy) = t.ends
        m = np.array([(px + qx) / 2, (py + qy) / 2])
        s, g = np.array(t.start_xy), np.array(t.goal_xy)
        assert t.straight >= rule.min_distance - 1e-9
        for end in (s, g):
            d = math.dist(end, m)
            assert 1.0 - 1e-9 <= d <= 3.0 + 1e-9
            room = t.scene.room
            assert points_in_polygon(end[None], room)[0]
            assert segment_distance(end[None], room[:-1], room[1:]).min() >= rule.wall_clearance
            bodies = np.array([(e.x, e.y) for e in t.scene.humans + t.scene.objects])
            assert np.hypot(*(bodies - end).T).min() >= rule.body_clearance
        # start, midpoint and goal on one line, perpendicular to the pair
        u = np.array([qx - px, qy - py])
        assert abs(np.dot(g - s, u)) < 1e-6 * np.hypot(*u) * t.straight
        v, w = g - s, m - s
        assert abs(v[0] * w[1] - v[1] * w[0]) < 1e-6 * t.straight


def test_a_path_that_crosses_no_interaction_exists_and_controls_are_not_linked(tasks):
    for t in tasks[:40]:
        world = RoomWorld(t.scene)
        segs = tuple((s.p, s.q) for s in world.segments)
        if t.kind == CONTROL:
            linked = {frozenset((s.a, s.b)) for s in world.segments}
            assert frozenset((t.a, t.b)) not in linked
            segs += (t.ends,)
        else:
            assert any({s.a, s.b} == {t.a, t.b} and s.kind == t.kind for s in world.segments)
        costs = np.where(world.blocked | world.band(segs), np.inf, 1.0)
        assert plan_path(world.grid, costs, t.start_xy, t.goal_xy) is not None
        straight = np.where(world.blocked, np.inf, 1.0)  # the cheapest path goes through
        path = plan_path(world.grid, straight, t.start_xy, t.goal_xy)
        assert path is not None


def test_the_world_blocks_bodies_walls_and_outside(tasks):
    t = next(t for t in tasks if t.scene.objects)
    world = RoomWorld(t.scene)
    g = world.grid
    for e, radius in ((t.scene.humans[0], 0.45), (t.scene.objects[0], 0.55)):
        r, c = g.cell_of(e.x, e.y)
        assert world.blocked[r, c]
        k = int(radius / g.resolution) + 2
        assert not world.blocked[r - k:r + k + 1, c - k:c + k + 1].all()  # a body, not a wall
    assert world.blocked[0].all() and world.blocked[-1].all()  # the margin outside the room
    links = world.links()
    assert len(links) == len(world.segments)
    assert all(0 <= ref.person < len(t.scene.humans) for ref in links)


def test_kinds_keeps_only_those_tasks_and_picks_among_them(tasks):
    """--kinds people object: the tasks through an interaction, --episodes spread over
    those (not over all, then filtered)."""
    from pathlib import Path

    from sngnn_ros.offline.navigate.room_run import RoomBench, select_tasks

    fixture = Path(__file__).resolve().parent / "data" / "socnav1_fixture.json"
    every, run = select_tasks(fixture, RoomBench(kinds=(PEOPLE, OBJECT), tasks=6))
    through = [t.key() for t in tasks if t.kind != CONTROL]
    assert [t.key() for t in every] == through
    assert len(run) == 6 and {t.kind for t in run} <= {PEOPLE, OBJECT}


def test_the_world_measures_near_its_walls_bodies_and_links_as_over_every_cell(
        _fixture_scenes_cache):
    """The world measures walls, bodies and interaction bands only around each of them (a
    hall's grid has millions of cells); what it blocks and bands is what measuring every
    cell against everything gives, cell for cell."""
    from sngnn_ros.offline.navigate.rooms import WorldSettings

    s = WorldSettings()
    for ls in list(_fixture_scenes_cache)[:40]:
        if not ls.scene.humans:
            continue
        world = RoomWorld(ls.scene, s)
        g, room = world.grid, ls.scene.room
        centres = g.cell_centres()
        free = g.inside(room) & (
            segment_distance(centres, room[:-1], room[1:]).min(axis=1) >= s.robot_radius)
        for entities, radius in ((ls.scene.humans, s.person_radius),
                                 (ls.scene.objects, s.object_radius)):
            if entities:
                xy = np.array([(e.x, e.y) for e in entities])
                near = np.hypot(centres[:, None, 0] - xy[None, :, 0],
                                centres[:, None, 1] - xy[None, :, 1])
                free &= (near > radius + s.robot_radius).all(axis=1)
        np.testing.assert_array_equal(world.blocked, ~free.reshape(g.height, g.width))
        segments = tuple((seg.p, seg.q) for seg in world.segments) + (
            ((room[0, 0], room[0, 1]), (room[2, 0], room[2, 1])),)  # and one across the room
        ends = np.asarray(segments, np.float64)
        d = segment_distance(centres, ends[:, 0], ends[:, 1]).min(axis=1)
        band = world.band(segments)
        np.testing.assert_array_equal(band, (d <= g.resolution).reshape(band.shape))
        assert band.any()
