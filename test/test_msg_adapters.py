"""Message adapters (sngnn_ros.msg_adapters): conversions only, no ROS graph."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point32, PolygonStamped, Pose, PoseArray, PoseStamped, Quaternion
from nav_msgs.msg import OccupancyGrid
from sngnn_ros.msg_adapters import (
    AdapterError,
    costmap_to_occupancy_grid,
    entities_to_pose_array,
    fill_response,
    interactions_from_msg,
    interactions_to_msg,
    make_header,
    ns_to_stamp,
    occupancy_grid_to_cost,
    polygon_to_room,
    pose_array_to_entities,
    pose_stamped_to_xyyaw,
    poses_from_request,
    quaternion_to_yaw,
    room_to_polygon,
    stamp_to_ns,
    xyyaw_to_pose_stamped,
    yaw_to_quaternion,
)
from std_msgs.msg import Int32MultiArray

from sngnn_ros.core.costmap import Costmap, GridGeometry
from sngnn_ros.core.scene import Entity, from_socnav1
from sngnn_ros.estimator.pipeline import InteractionRef

# ------------------------------------------------------------------ yaw / quaternion


@pytest.mark.parametrize("yaw", [0.0, 0.3, math.pi / 2, 3.0, -3.0, -math.pi / 2])
def test_yaw_quaternion_round_trip(yaw: float) -> None:
    assert quaternion_to_yaw(yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_yaw_of_a_known_quaternion_and_of_a_tilted_one() -> None:
    s = math.sqrt(0.5)
    assert quaternion_to_yaw(Quaternion(x=0.0, y=0.0, z=s, w=s)) == pytest.approx(math.pi / 2)
    # 90 deg yaw then a 10 deg roll: the yaw survives
    r = math.radians(10) / 2
    qz = (0.0, 0.0, s, s)
    qr = (math.sin(r), 0.0, 0.0, math.cos(r))
    x1, y1, z1, w1 = qz
    x2, y2, z2, w2 = qr
    q = Quaternion(x=w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, y=w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                   z=w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w=w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)
    assert quaternion_to_yaw(q) == pytest.approx(math.pi / 2, abs=1e-9)


@pytest.mark.parametrize("q, words", [
    (Quaternion(x=0.0, y=0.0, z=0.0, w=0.0), "not a unit"),
    (Quaternion(x=0.0, y=0.0, z=0.0, w=2.0), "not a unit"),
    (Quaternion(x=0.0, y=0.0, z=math.nan, w=1.0), "NaN"),
    (Quaternion(x=0.0, y=0.0, z=0.0, w=math.inf), "NaN/inf"),
])
def test_bad_quaternions_are_rejected(q: Quaternion, words: str) -> None:
    with pytest.raises(AdapterError, match=words):
        quaternion_to_yaw(q)


# ------------------------------------------------------------------ PoseArray


def _pose_array(frame: str, xyyaw: list[tuple[float, float, float]]) -> PoseArray:
    return entities_to_pose_array([Entity(k, *p) for k, p in enumerate(xyyaw)], frame, 5)


def test_pose_array_round_trip_keeps_frame_stamp_and_poses() -> None:
    msg = _pose_array("map", [(1.0, 2.0, 0.5), (-3.0, 0.25, -2.0)])
    out = pose_array_to_entities(msg, "people", first_id=7)
    assert out.frame_id == "map" and out.stamp_ns == 5
    assert [e.id for e in out.value] == [7, 8]
    got = [(e.x, e.y, e.yaw) for e in out.value]
    assert np.allclose(got, [(1.0, 2.0, 0.5), (-3.0, 0.25, -2.0)])


def test_empty_pose_array_is_zero_people() -> None:
    assert pose_array_to_entities(_pose_array("map", []), "people").value == ()


def test_pose_array_rejects_nan_names_the_index_and_needs_a_frame() -> None:
    msg = _pose_array("map", [(1.0, 2.0, 0.5), (0.0, 0.0, 0.0)])
    msg.poses[1].position.x = math.nan
    with pytest.raises(AdapterError, match=r"people\.poses\[1\].*NaN"):
        pose_array_to_entities(msg, "people")
    msg = _pose_array("map", [(1.0, 2.0, 0.5)])
    msg.poses[0].orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(AdapterError, match="unit quaternion"):
        pose_array_to_entities(msg, "people")
    with pytest.raises(AdapterError, match="frame_id is empty"):
        pose_array_to_entities(_pose_array("", [(1.0, 2.0, 0.5)]), "people")


def test_socnav1_person_ahead_and_behind_map_to_opposite_x() -> None:
    """Only the side differs: a person 1 m ahead of / behind the robot, facing it."""
    def scene(y_pos: float, orientation: float) -> PoseArray:
        rec = {"humans": [{"id": 1, "xPos": 0, "yPos": y_pos, "orientation": orientation}],
               "objects": [], "links": [],
               "room": [[-300, -300], [300, -300], [300, 300], [-300, 300]]}
        return entities_to_pose_array(from_socnav1(rec).scene.humans, "base_link", 0)

    # SocNav1: the robot faces -y; facing the robot from ahead is orientation 180
    ahead = pose_array_to_entities(scene(-100, 180), "people").value[0]
    behind = pose_array_to_entities(scene(100, 0), "people").value[0]
    assert ahead.x == pytest.approx(1.0) and behind.x == pytest.approx(-1.0)
    assert ahead.y == pytest.approx(0.0, abs=1e-12) and behind.y == pytest.approx(0.0, abs=1e-12)
    assert math.cos(ahead.yaw) == pytest.approx(-1.0)  # looks back along -x, at the robot
    assert math.cos(behind.yaw) == pytest.approx(1.0)  # looks along +x, at the robot
    # a person on the robot's right (SocNav1 +x) is at ROS -y
    rec = {"humans": [{"id": 1, "xPos": 100, "yPos": 0, "orientation": 90}], "objects": [],
           "links": [], "room": [[-300, -300], [300, -300], [300, 300], [-300, 300]]}
    right = from_socnav1(rec).scene.humans[0]
    assert right.y == pytest.approx(-1.0)


# ------------------------------------------------------------------ PoseStamped


def test_pose_stamped_round_trip_and_rejects() -> None:
    msg = xyyaw_to_pose_stamped(1.5, -2.0, 2.5, "odom", 3_000_000_123)
    out = pose_stamped_to_xyyaw(msg)
    assert out.value == pytest.approx((1.5, -2.0, 2.5))
    assert (out.frame_id, out.stamp_ns) == ("odom", 3_000_000_123)
    bad = PoseStamped(header=make_header("odom", 0), pose=Pose())
    bad.pose.position.y = math.inf
    with pytest.raises(AdapterError, match="NaN/inf"):
        pose_stamped_to_xyyaw(bad)


def test_stamps() -> None:
    assert stamp_to_ns(ns_to_stamp(12_345_678_901)) == 12_345_678_901
    assert ns_to_stamp(1_500_000_000).sec == 1 and ns_to_stamp(1_500_000_000).nanosec == 5 * 10**8


# ------------------------------------------------------------------ PolygonStamped


def _poly(points: list[tuple[float, float]], frame: str = "map") -> PolygonStamped:
    msg = PolygonStamped(header=make_header(frame, 0))
    msg.polygon.points = [Point32(x=float(x), y=float(y), z=0.0) for x, y in points]
    return msg


def test_polygon_open_or_closed() -> None:
    square = [(0, 0), (4, 0), (4, 3), (0, 3)]
    for pts in (square, square + [square[0]]):
        room = polygon_to_room(_poly(pts)).value
        assert room.shape[1] == 2 and room[:4].tolist() == [list(map(float, p)) for p in square]
    back = polygon_to_room(room_to_polygon(np.array(square, float), "map", 0)).value
    assert back.tolist() == [list(map(float, p)) for p in square]


@pytest.mark.parametrize("pts, words", [
    ([], "at least 3"),
    ([(0, 0), (1, 1)], "at least 3"),
    ([(0, 0), (1, 1), (0, 0)], "at least 3"),
    ([(0, 0), (1, 1), (2, 2)], "zero area"),
    ([(0, 0), (1, math.nan), (2, 0)], "NaN"),
])
def test_degenerate_polygons_are_rejected(pts: list, words: str) -> None:
    with pytest.raises(AdapterError, match=words):
        polygon_to_room(_poly(pts))


def test_polygon_needs_a_frame() -> None:
    with pytest.raises(AdapterError, match="frame_id"):
        polygon_to_room(_poly([(0, 0), (1, 0), (0, 1)], frame=" "))


# ------------------------------------------------------------------ OccupancyGrid


def _costmap(grid: GridGeometry, cost: np.ndarray) -> Costmap:
    inside = cost >= 0
    comp = np.where(inside, 1 - cost / 100.0, np.nan).astype(np.float32)
    return Costmap(grid, comp, cost.astype(np.int8), inside)


def test_occupancy_grid_layout_and_round_trip() -> None:
    grid = GridGeometry(-1.25, 2.5, 0.25, width=5, height=3)  # not square: catches transposes
    rng = np.random.default_rng(0)
    cost = rng.integers(-1, 101, size=(3, 5)).astype(np.int8)
    cost[1, 2] = 77
    cost[0, 0] = -1
    msg = costmap_to_occupancy_grid(_costmap(grid, cost), "map", 42)
    assert isinstance(msg, OccupancyGrid)
    assert msg.header.frame_id == "map" and stamp_to_ns(msg.header.stamp) == 42
    info = msg.info
    assert (info.width, info.height, info.resolution) == (5, 3, 0.25)
    assert (info.origin.position.x, info.origin.position.y) == (-1.25, 2.5)
    assert (info.origin.orientation.w, info.origin.orientation.z) == (1.0, 0.0)
    assert len(msg.data) == 15
    assert msg.data[1 * 5 + 2] == 77  # row-major: index = row * width + col
    assert msg.data[0] == -1
    # the centre of cell (row 1, col 2) is at origin + (col + 0.5, row + 0.5) * resolution
    cx, cy = -1.25 + 2.5 * 0.25, 2.5 + 1.5 * 0.25
    assert grid.cell_of(cx, cy) == (1, 2)
    grid2, cost2 = occupancy_grid_to_cost(msg)
    assert grid2 == grid
    assert cost2.dtype == np.int8 and np.array_equal(cost2, cost)


def test_occupancy_grid_inverse_rejects_bad_messages() -> None:
    grid = GridGeometry(0.0, 0.0, 0.5, 2, 2)
    msg = costmap_to_occupancy_grid(_costmap(grid, np.zeros((2, 2), np.int8)), "map", 0)
    msg.info.origin.orientation = yaw_to_quaternion(0.3)
    with pytest.raises(AdapterError, match="rotated"):
        occupancy_grid_to_cost(msg)
    msg = costmap_to_occupancy_grid(_costmap(grid, np.zeros((2, 2), np.int8)), "map", 0)
    msg.info.width = 3
    with pytest.raises(AdapterError, match="width"):
        occupancy_grid_to_cost(msg)


# ------------------------------------------------------------------ interactions


def test_interactions_encoding() -> None:
    refs = interactions_from_msg(Int32MultiArray(data=[0, 1, 2, -1, 3, -2]))
    assert refs == (InteractionRef(0, 1, False), InteractionRef(2, 0, True),
                    InteractionRef(3, 1, True))
    assert list(interactions_to_msg(refs).data) == [0, 1, 2, -1, 3, -2]
    assert interactions_from_msg(Int32MultiArray(data=[])) == ()


@pytest.mark.parametrize("data, words", [
    ([0, 1, 2], "pairs"), ([-1, 0], "person"), ([2, 2], "itself"),
])
def test_bad_interactions(data: list[int], words: str) -> None:
    with pytest.raises(AdapterError, match=words):
        interactions_from_msg(Int32MultiArray(data=data))


# ------------------------------------------------------------------ GetCompliance


def test_service_request_and_response() -> None:
    srv = pytest.importorskip("sngnn_interfaces.srv")
    req = srv.GetCompliance.Request()
    req.poses = [xyyaw_to_pose_stamped(1.0, 2.0, 0.5, "map", 0),
                 xyyaw_to_pose_stamped(-1.0, 0.0, -1.0, "odom", 0)]
    frames, poses = poses_from_request(req)
    assert frames == ["map", "odom"]
    assert poses.shape == (2, 3) and poses[0] == pytest.approx([1.0, 2.0, 0.5])
    frames, poses = poses_from_request(srv.GetCompliance.Request())
    assert frames == [] and poses.shape == (0, 3)
    req.poses[1].pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(AdapterError, match=r"poses\[1\]"):
        poses_from_request(req)
    resp = fill_response(srv.GetCompliance.Response(), True, "", np.array([1.0, 0.25, 1.5]))
    assert resp.success and list(resp.compliance) == [1.0, 0.25, 1.0]
    assert list(resp.costs) == pytest.approx([0.0, 75.0, 0.0])
    resp = fill_response(srv.GetCompliance.Response(), False, "why")
    assert not resp.success and resp.message == "why" and len(resp.costs) == 0


def test_player_turns_socnav1_links_into_index_pairs() -> None:
    from sngnn_ros.core.scene import Interaction, Scene
    from sngnn_ros.ros.player import interaction_refs

    humans = tuple(Entity(i, float(i), 0.0, 0.0) for i in (1, 3, 4, 5))
    objects = (Entity(2, 0.0, 1.0, 0.0),)
    links = (Interaction(1, 2), Interaction(4, 5), Interaction(5, 4), Interaction(2, 3))
    scene = Scene(humans, objects, links, [(-9, -9), (9, -9), (9, 9), (-9, 9)])
    assert interaction_refs(scene) == (InteractionRef(0, 0, True), InteractionRef(2, 3, False),
                                       InteractionRef(1, 0, True))
    # round trip through the message: the estimator rebuilds the same pairs
    assert interactions_from_msg(interactions_to_msg(interaction_refs(scene))) == \
        interaction_refs(scene)
