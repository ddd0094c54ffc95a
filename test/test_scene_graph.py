"""Scene model, SocNav1 I/O and the two scene-to-graph transforms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sngnn_ros.core.graph import (
    EDGE_TYPES,
    FEATURES,
    HUMAN,
    INTERACTION,
    NODE_TYPES,
    OBJECT,
    ROBOT,
    ROOM,
    WALL,
    build_topology,
    featurize,
)
from sngnn_ros.core.scene import (
    Entity,
    Interaction,
    Scene,
    SceneError,
    from_socnav1,
    mirror,
    points_in_polygon,
    read_socnav1,
    to_socnav1,
    write_socnav1,
)

SQUARE = [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)]


def col(name: str) -> int:
    return FEATURES.index(name)


def scene_two_people_and_table() -> Scene:
    return Scene(
        humans=(Entity(1, 1.0, 0.0, math.pi), Entity(2, 2.0, 0.0, 0.0)),
        objects=(Entity(3, 0.0, 2.0, 0.0),),
        interactions=(Interaction(1, 2), Interaction(2, 1), Interaction(2, 3)),
        room=SQUARE,
    )


# ---------------------------------------------------------------- SocNav1 frame
def test_socnav1_mapping_to_rep103():
    # A human 100 cm in front of the robot (SocNav1: robot faces -y) facing the robot.
    rec = {"identifier": "t", "score": 50, "humans": [
        {"id": 1, "xPos": 0, "yPos": -100, "orientation": 180},
        {"id": 2, "xPos": 100, "yPos": 0, "orientation": 90},  # on the robot's right
    ], "objects": [], "links": [], "room": [[-500, -500], [500, -500], [500, 500], [-500, 500],
                                            [-500, -500]]}
    ls = from_socnav1(rec)
    front, right = ls.scene.humans
    assert (front.x, front.y) == pytest.approx((1.0, 0.0))
    # facing the robot = facing -x in REP 103
    assert math.cos(front.yaw) == pytest.approx(-1.0)
    assert (right.x, right.y) == pytest.approx((0.0, -1.0))
    # orientation 90 faces the robot's right (SocNav1 +x) = REP 103 -y
    assert (math.cos(right.yaw), math.sin(right.yaw)) == pytest.approx((0.0, -1.0), abs=1e-12)
    assert ls.score == pytest.approx(0.5)


def test_ahead_and_behind_give_different_features():
    ahead = Scene(humans=(Entity(1, 1.0, 0.0, math.pi),), room=SQUARE)
    behind = Scene(humans=(Entity(1, -1.0, 0.0, 0.0),), room=SQUARE)
    fa = featurize(build_topology(ahead), np.zeros((1, 3)))
    fb = featurize(build_topology(behind), np.zeros((1, 3)))
    h = build_topology(ahead).first_entity
    assert fa[h, 0, col("human_bearing_cos")] == pytest.approx(1.0)
    assert fb[h, 0, col("human_bearing_cos")] == pytest.approx(-1.0)
    # both face the robot, so their orientation relative to the robot differs by pi
    assert fa[h, 0, col("human_orient_cos")] == pytest.approx(-1.0)
    assert fb[h, 0, col("human_orient_cos")] == pytest.approx(1.0)


def test_socnav1_round_trip(tmp_path, fixture_scenes):
    out = tmp_path / "rt.json"
    write_socnav1(out, fixture_scenes)
    back = read_socnav1(out)
    assert len(back) == len(fixture_scenes)
    for a, b in zip(fixture_scenes, back, strict=True):
        assert a.identifier == b.identifier and a.score == pytest.approx(b.score)
        assert np.allclose(a.scene.room, b.scene.room)
        assert [e.id for e in a.scene.humans] == [e.id for e in b.scene.humans]
        np.testing.assert_allclose([(e.x, e.y, e.yaw) for e in a.scene.humans],
                                   [(e.x, e.y, e.yaw) for e in b.scene.humans], atol=1e-9)
        assert a.scene.interactions == b.scene.interactions
    rec = to_socnav1(fixture_scenes[0])
    assert set(rec) >= {"identifier", "score", "humans", "objects", "links", "room"}


def test_mirror_negates_lateral_coordinates(fixture_scenes):
    ls = next(s for s in fixture_scenes if s.scene.humans)
    m = mirror(ls)
    for a, b in zip(ls.scene.humans, m.scene.humans, strict=True):
        assert (b.x, b.y, b.yaw) == pytest.approx((a.x, -a.y, -a.yaw))
    assert np.allclose(m.scene.room[:, 1], -ls.scene.room[:, 1])
    assert m.score == ls.score


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("scene, reason", [
    (Scene(humans=(Entity(1, math.nan, 0, 0),), room=SQUARE), "non-finite"),
    (Scene(humans=(Entity(1, 0, 0, math.inf),), room=SQUARE), "non-finite"),
    (Scene(room=[(0, 0), (1, 0)]), "at least 3 corners"),
    (Scene(room=[]), "at least 3 corners"),
    (Scene(room=[(0, 0), (1, 0), (2, 0)]), "degenerate"),
    (Scene(room=[(0, 0), (1, 0), (1, 0), (0, 1)]), "zero-length"),
    (Scene(room=[(0, 0), (math.nan, 0), (0, 1)]), "non-finite"),
    (Scene(humans=(Entity(1, 0, 0, 0),), interactions=(Interaction(1, 9),), room=SQUARE),
     "unknown id 9"),
    (Scene(objects=(Entity(1, 0, 0, 0), Entity(2, 1, 0, 0)), interactions=(Interaction(1, 2),),
           room=SQUARE), "two objects"),
    (Scene(humans=(Entity(1, 0, 0, 0), Entity(1, 1, 0, 0)), room=SQUARE), "unique"),
])
def test_invalid_scenes_are_rejected_with_reason(scene, reason):
    with pytest.raises(SceneError, match=reason):
        scene.validate()
    with pytest.raises(SceneError):
        build_topology(scene)


def test_room_is_closed_on_construction():
    sc = Scene(room=SQUARE)
    assert len(sc.room) == 5 and np.array_equal(sc.room[0], sc.room[-1])
    sc.validate()  # no people at all is a valid scene


def test_bad_socnav1_file_names_the_line(tmp_path):
    p = tmp_path / "bad.json"
    good = json.dumps({"identifier": "a", "score": 1, "humans": [], "objects": [], "links": [],
                       "room": [[0, 0], [100, 0], [0, 100], [0, 0]]})
    p.write_text(good + "\n" + "{not json\n")
    with pytest.raises(SceneError, match=":2:"):
        read_socnav1(p)
    p.write_text(json.dumps({"humans": []}) + "\n")
    with pytest.raises(SceneError, match="not a SocNav1 record"):
        read_socnav1(p)


def test_points_in_polygon():
    poly = Scene(room=SQUARE).room
    pts = np.array([[0, 0], [2.9, 2.9], [3.1, 0], [-4, -4]])
    assert points_in_polygon(pts, poly).tolist() == [True, True, False, False]


# ----------------------------------------------------------------- transform 1
def test_transform1_structure():
    sc = scene_two_people_and_table()
    t = build_topology(sc, 1)
    n_w = 4
    types = t.node_type.tolist()
    assert types == [ROBOT, ROOM] + [WALL] * n_w + [HUMAN, HUMAN, OBJECT] + [INTERACTION] * 2
    edges = set(zip(t.src.tolist(), t.dst.tolist(), strict=True))
    n = len(types)
    assert all((i, i) in edges for i in range(n)), "self-loops everywhere"
    assert (ROOM, ROBOT) in edges
    for w in range(2, 2 + n_w):
        assert (w, ROOM) in edges
    h1, h2, o = 2 + n_w, 3 + n_w, 4 + n_w
    for e in (h1, h2, o):
        assert (e, ROBOT) in edges
    i12, i23 = 5 + n_w, 6 + n_w  # the pair listed both ways gives one interaction node
    for a, b in ((i12, h1), (i12, h2), (i23, h2), (i23, o)):
        assert (a, b) in edges and (b, a) in edges
    assert len(edges) == len(t.src), "no duplicate edges"
    assert len(t.src) == n + 1 + n_w + 3 + 8


def test_transform1_features_of_each_type():
    sc = scene_two_people_and_table()
    t = build_topology(sc, 1)
    f = featurize(t, np.zeros((1, 3)))[:, 0]
    assert np.array_equal(f[:, :6].argmax(1), t.node_type)
    h1 = t.first_entity
    assert f[h1, col("human_dist")] == pytest.approx(1.0)
    assert f[h1, col("human_orient_cos")] == pytest.approx(-1.0)
    assert f[ROOM, col("room_closest_human_dist")] == pytest.approx(1.0)
    assert f[ROOM, col("room_n_humans")] == 2
    obj = h1 + 2
    assert f[obj, col("object_dist")] == pytest.approx(2.0)
    assert f[obj, col("object_bearing_sin")] == pytest.approx(1.0)  # on the robot's left
    # first wall runs from (-3,-3) to (3,-3): centre (0,-3), tangent +x
    w0 = 2
    assert f[w0, col("wall_dist")] == pytest.approx(3.0)
    assert f[w0, col("wall_orient_cos")] == pytest.approx(1.0)
    i12 = obj + 1
    assert f[i12, col("interaction_dist")] == pytest.approx(1.5)
    assert f[i12, col("interaction_orient_cos")] == pytest.approx(1.0)
    # columns of other types are zero
    assert f[h1, col("object_dist")] == 0 and f[w0, col("human_dist")] == 0


def test_features_follow_the_candidate_pose():
    sc = Scene(humans=(Entity(1, 2.0, 1.0, 0.0),), room=SQUARE)
    t = build_topology(sc)
    f = featurize(t, [[2.0, 0.0, math.pi / 2]])[:, 0]
    h = t.first_entity
    assert f[h, col("human_dist")] == pytest.approx(1.0)
    assert f[h, col("human_bearing_cos")] == pytest.approx(1.0)  # straight ahead
    assert f[h, col("human_orient_sin")] == pytest.approx(-1.0)  # facing the robot's right


@pytest.mark.parametrize("seed", range(5))
def test_rigid_transform_invariance(seed, fixture_scenes):
    """Scene and robot pose moved by the same rigid transform give identical features."""
    rng = np.random.default_rng(seed)
    ls = fixture_scenes[seed * 7 % len(fixture_scenes)]
    tx, ty, th = rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi)
    poses = np.column_stack([rng.uniform(-4, 4, 50), rng.uniform(-4, 4, 50),
                             rng.uniform(-math.pi, math.pi, 50)])
    c, s = math.cos(th), math.sin(th)
    moved_poses = np.column_stack([c * poses[:, 0] - s * poses[:, 1] + tx,
                                   s * poses[:, 0] + c * poses[:, 1] + ty, poses[:, 2] + th])
    f0 = featurize(build_topology(ls.scene), poses)
    f1 = featurize(build_topology(ls.scene.transformed(tx, ty, th)), moved_poses)
    np.testing.assert_allclose(f0, f1, atol=2e-5)


def test_robot_frame_scene_equals_map_frame_scene(fixture_scenes):
    ls = fixture_scenes[3]
    moved = ls.scene.transformed(5.0, -2.0, 0.7)
    f0 = featurize(build_topology(ls.scene), np.zeros((1, 3)))
    f1 = featurize(build_topology(moved), [[5.0, -2.0, 0.7]])
    np.testing.assert_allclose(f0, f1, atol=2e-5)


# ----------------------------------------------------------------- transform 2
def test_transform2_structure():
    sc = scene_two_people_and_table()
    t = build_topology(sc, 2)
    assert INTERACTION not in t.node_type.tolist()
    n_w = 4
    h1, h2, o = 2 + n_w, 3 + n_w, 4 + n_w
    labelled = {(s, d): EDGE_TYPES[e] for s, d, e in
                zip(t.src.tolist(), t.dst.tolist(), t.edge_type.tolist(), strict=True)}
    assert labelled[(2, ROOM)] == "w-r"
    assert labelled[(ROOM, ROBOT)] == "r-R"
    assert labelled[(h1, ROBOT)] == "h-R" and labelled[(o, ROBOT)] == "o-R"
    assert labelled[(h1, h2)] == "h-h" and labelled[(h2, h1)] == "h-h"
    assert labelled[(h2, o)] == "h-o" and labelled[(o, h2)] == "o-h"
    assert labelled[(h1, h1)] == "self"
    assert set(labelled.values()) == set(EDGE_TYPES)
    assert (t.edge_type >= 0).all()
    f = featurize(t, np.zeros((1, 3)))
    assert f.shape == (len(t.node_type), 1, len(FEATURES))


def test_every_fixture_scene_builds_both_transforms(fixture_scenes):
    for ls in fixture_scenes:
        for tr in (1, 2):
            t = build_topology(ls.scene, tr)
            assert t.node_type[0] == ROBOT and len(NODE_TYPES) == 6
            assert np.isfinite(featurize(t, np.zeros((2, 3)))).all()
