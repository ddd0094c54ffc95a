"""room_source 'map' over DDS: the node derives the robot's room from the `map` topic.

A map (two rooms joined by a door, test_map_room.two_rooms) published latched on
`map` as map_server does, a robot pose and a person: the markers and the costmap use
the room the robot is in; the robot walks through the door and the room changes; bad
maps are refused with the reason and the node keeps making maps. The rig (an estimator
and a client node spun in a thread) is test_node_robot's.

Partial updates (`map_subscribe_updates`, map_msgs/OccupancyGridUpdate on `map_updates`):
map_msgs is not on PyPI, so its stand-in (test/standins.py) is fed to the node's own
callback for the topic, as test_node_robot does for the other optional packages; the map
itself still comes over DDS.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

import standins  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from harness import wait_for  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sngnn_ros.msg_adapters import (  # noqa: E402
    entities_to_pose_array,
    occupancy_grid_to_cost,
    xyyaw_to_pose_stamped,
)
from std_msgs.msg import Header  # noqa: E402
from test_map_room import two_rooms  # noqa: E402
from test_map_updates import padded  # noqa: E402
from test_node_robot import SMALL, odom_source, rig, ros, standin_subscriptions  # noqa: E402, F401

from sngnn_ros.core.scene import Entity  # noqa: E402
from sngnn_ros.offline.building_map import load_map, slam_hall  # noqa: E402
from sngnn_ros.ros.node import SocialCostmapNode, StartupError  # noqa: E402
from sngnn_ros.ros.qos import LATCHED_INPUT_QOS  # noqa: E402

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]

MAP_ROOM = [Parameter("room_source", value="map"), Parameter("global_frame", value="map"),
            Parameter("markers", value=True)]


def grid_msg(cells: np.ndarray, origin=(0.0, 0.0), resolution: float = 0.05) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header = Header(frame_id="map")
    msg.info.resolution = resolution
    msg.info.height, msg.info.width = (int(v) for v in cells.shape)
    msg.info.origin.position.x, msg.info.origin.position.y = origin
    msg.info.origin.orientation.w = 1.0
    msg.data = cells.astype(np.int8).ravel().tolist()
    return msg


def house_msg() -> OccupancyGrid:
    occ = two_rooms(0.8)
    return grid_msg(occ.cells, (occ.grid.origin_x, occ.grid.origin_y), occ.grid.resolution)


def room_x(r) -> tuple[float, float] | None:
    """The x extent of the room marker of the latest markers."""
    for arr in reversed(r.markers):
        for m in arr.markers:
            if m.ns == "room" and m.points:
                xs = [p.x for p in m.points]
                return min(xs), max(xs)
    return None


def test_the_costmap_uses_the_room_the_robot_is_in_and_follows_it_through_the_door(rig):  # noqa: F811, E501
    r = rig(MAP_ROOM, source=odom_source())
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    latched.publish(house_msg())  # before the node's subscription matched: latched
    people, robot = r.pub(PoseArray, "people"), r.pub(PoseStamped, "robot_pose")
    now = r.now()
    robot.publish(xyyaw_to_pose_stamped(4.0, 2.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((Entity(0, 3.0, 2.5, math.pi),), "map", now))
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room")
    assert room_x(r)[0] == pytest.approx(0.0, abs=0.11)
    grid, cost = occupancy_grid_to_cost(r.maps[-1])
    xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    assert (cost[:, xs > 5.1] == -1).all() and (cost[:, xs < 4.9] >= 0).all()
    for x in np.arange(4.4, 6.0, 0.2):  # through the door (x 5.0 .. 5.1), y 2.0
        robot.publish(xyyaw_to_pose_stamped(float(x), 2.0, 0.0, "map", r.now()))
    wait_for(lambda: room_x(r) and abs(room_x(r)[0] - 5.1) < 0.11, what="the right room")
    grid, cost = occupancy_grid_to_cost(r.maps[-1])
    xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    assert (cost[:, xs < 5.0] == -1).all()
    assert r.node._estimation.rooms.describe()["room"].endswith("(from the map)")


def test_bad_maps_are_refused_with_the_reason_and_maps_go_on(rig):  # noqa: F811
    r = rig(MAP_ROOM, source=odom_source())
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    people, robot = r.pub(PoseArray, "people"), r.pub(PoseStamped, "robot_pose")
    wait_for(lambda: latched.get_subscription_count() > 0, what="the node on map")
    empty = grid_msg(np.zeros((0, 0)))
    nan = grid_msg(np.zeros((10, 10)), origin=(float("nan"), 0.0))
    huge = grid_msg(np.zeros((2, 2)))
    huge.info.width = huge.info.height = 100_000  # says 10^10 cells, carries 4
    for k, bad in enumerate((empty, nan, huge), start=1):
        latched.publish(bad)
        wait_for(lambda k=k: r.node.rejected[("map", "invalid")] >= k, what=f"bad map {k}")
    unknown = grid_msg(np.full((100, 100), -1))  # nothing mapped: the fallback room
    latched.publish(unknown)
    now = r.now()
    robot.publish(xyyaw_to_pose_stamped(1.0, 1.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((Entity(0, 2.0, 1.5, math.pi),), "map", now))
    rooms = r.node._estimation.rooms
    wait_for(lambda: rooms.describe()["room"].startswith("fallback: the robot at (1.00, 1.00) "
                                                         "is in unknown space"), what="the reason")
    wait_for(lambda: room_x(r) and room_x(r)[1] - room_x(r)[0] > 11.9, what="the fallback room")
    grid, cost = occupancy_grid_to_cost(r.maps[-1])
    assert (cost >= 0).all() and cost.max() > 0  # the person costs, in a room of 12 m
    latched.publish(house_msg())  # a good map: its room
    robot.publish(xyyaw_to_pose_stamped(1.0, 1.0, 0.0, "map", r.now()))
    people.publish(entities_to_pose_array((Entity(0, 2.0, 1.5, math.pi),), "map", r.now()))
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room")
    assert r.node.lifecycle_state == "active"


# ------------------------------------------------------- map updates (map_msgs stand-in)
UPDATES = MAP_ROOM + [Parameter("map_subscribe_updates", value=True)]


def patch(occ, x: float, y: float, w: int, h: int, value: int, frame: str = "map"):
    """A stand-in OccupancyGridUpdate: w x h cells of `value` from the cell at (x, y) [m]."""
    g = occ.grid
    col, row = round((x - g.origin_x) / g.resolution), round((y - g.origin_y) / g.resolution)
    return standins.OccupancyGridUpdate(header=Header(frame_id=frame), x=col, y=row, width=w,
                                        height=h, data=[value] * (w * h))


def inputs_status(msgs: list, node) -> dict[str, str] | None:
    name = f"{node.get_fully_qualified_name().lstrip('/')}: inputs"
    for m in reversed(list(msgs)):
        for st in m.status:
            if st.name == name:
                return {kv.key: kv.value for kv in st.values}
    return None


def test_map_updates_near_the_robot_change_the_costmaps_room_far_ones_derive_nothing(
        rig, monkeypatch, standin_subscriptions):  # noqa: F811
    standins.install_map_msgs(monkeypatch)
    r = rig(UPDATES, source=odom_source())
    occ = padded(two_rooms(0.8), 40.0)  # 40 m wide: the two rooms at its west end
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    latched.publish(grid_msg(occ.cells, (occ.grid.origin_x, occ.grid.origin_y)))
    updates = r.node._subs.callbacks["map_updates"]  # the node's subscription callback
    people, robot = r.pub(PoseArray, "people"), r.pub(PoseStamped, "robot_pose")
    robot.publish(xyyaw_to_pose_stamped(4.0, 2.0, 0.0, "map", r.now()))
    people.publish(entities_to_pose_array((Entity(0, 3.0, 2.5, math.pi),), "map", r.now()))
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room")
    rooms = r.node._estimation.rooms
    n = rooms.derivations
    updates(patch(occ, 5.0, 0.0, 2, 80, 0))  # the wall between the rooms opens
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 10.1) < 0.11, what="the joined room")
    grid, cost = occupancy_grid_to_cost(r.maps[-1])
    xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    assert (cost[:, xs > 5.2] >= 0).all()  # east of the old wall: in the room now
    assert rooms.derivations == n + 1
    updates(patch(occ, 5.0, 0.0, 2, 80, 100))  # closed again, the door too
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room again")
    time.sleep(0.3)  # the map of that room published
    n, room, maps = rooms.derivations, rooms.current, len(r.maps)
    updates(patch(occ, 30.0, 1.0, 10, 10, 100))  # 26 m east: outside the 24 m window
    time.sleep(0.5)
    assert rooms.derivations == n and rooms.current is room and len(r.maps) == maps
    assert r.node._subs.accepted["map_updates"] == 3


def test_bad_map_updates_are_refused_with_the_reason_and_maps_go_on(
        rig, monkeypatch, standin_subscriptions):  # noqa: F811
    standins.install_map_msgs(monkeypatch)
    r = rig(UPDATES, source=odom_source())
    msgs: list = []
    r.client.create_subscription(DiagnosticArray, "/diagnostics", msgs.append, 10)
    updates = r.node._subs.callbacks["map_updates"]
    occ = two_rooms(0.8)
    updates(patch(occ, 1.0, 1.0, 2, 2, 100))  # before any map
    assert r.node.rejected[("map_updates", "no_map")] == 1
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    latched.publish(house_msg())
    people, robot = r.pub(PoseArray, "people"), r.pub(PoseStamped, "robot_pose")
    robot.publish(xyyaw_to_pose_stamped(4.0, 2.0, 0.0, "map", r.now()))
    people.publish(entities_to_pose_array((Entity(0, 3.0, 2.5, math.pi),), "map", r.now()))
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room")
    short = patch(occ, 5.0, 0.0, 2, 80, 0)
    short.data = short.data[:-1]
    empty_frame = patch(occ, 5.0, 0.0, 2, 80, 0, frame="")
    for bad, reason in ((patch(occ, 5.0, 0.0, 2, 80, 0, frame="odom"), "frame"),
                        (patch(occ, 11.0, 0.0, 20, 20, 0), "outside"),
                        (short, "size"), (patch(occ, 5.0, 0.0, 2, 80, 101), "values"),
                        (empty_frame, "invalid")):
        updates(bad)  # each would open the wall
        assert r.node.rejected[("map_updates", reason)] == 1, reason
    values = wait_for(lambda: (v := inputs_status(msgs, r.node)) and "map updates" in v
                      and v["map updates"].endswith("6 refused") and v, what="the diagnostics")
    assert values["map updates"] == "0 applied, 6 refused"
    assert "frame_id is empty" in values["map update refused (latest)"]
    assert values["rejected map_updates (outside)"] == "1"
    maps = len(r.maps)
    robot.publish(xyyaw_to_pose_stamped(3.8, 2.0, 0.0, "map", r.now()))
    wait_for(lambda: len(r.maps) > maps, what="a map after the bad updates")
    assert abs(room_x(r)[1] - 5.0) < 0.11  # the wall is still there
    assert r.node.lifecycle_state == "active"


def test_without_map_subscribe_updates_map_msgs_is_never_imported(rig, monkeypatch):  # noqa: F811
    standins.hide_module(monkeypatch, "map_msgs")  # importing it would fail
    r = rig(MAP_ROOM, source=odom_source())
    assert r.node.lifecycle_state == "active"
    assert "map_updates" not in r.node._subs.callbacks
    ns = r.node.get_namespace()
    assert r.node.get_subscriptions_info_by_topic(f"{ns}/map")  # the query does see the map's
    assert r.node.get_subscriptions_info_by_topic(f"{ns}/map_updates") == []
    assert sys.modules["map_msgs"] is None


def test_map_subscribe_updates_without_map_msgs_is_a_startup_error_naming_it(
        ros, monkeypatch):  # noqa: F811
    standins.hide_module(monkeypatch, "map_msgs")
    with pytest.raises(StartupError, match="map_msgs.*apt install ros-jazzy-map-msgs"):
        SocialCostmapNode(context=ros, namespace="/map_updates_missing", transform_source=None,
                          parameter_overrides=SMALL + UPDATES)


# --------------------------------------------------- real maps (issue 43)
SHARED_MAPS = ROOT.parent / "shared" / "maps"
OPEN_FLOOR = MAP_ROOM + [Parameter("grid_width_m", value=8.0),
                         Parameter("grid_height_m", value=8.0),
                         Parameter("resolution", value=0.1),
                         Parameter("evaluation", value="adaptive")]


def floor_maps():
    """(name, map, robot position, open floor: the room is the whole floor near the robot)."""
    out = [("slam hall 0.05 m", slam_hall(30, 20, 0.05, seed=2), (15.0, 10.0), True),
           ("slam hall 0.03 m", slam_hall(30, 20, 0.03, seed=1), (10.0, 5.0), True),
           ("slam hall without shelves", slam_hall(24, 16, 0.05, shelves=False, seed=3),
            (12.0, 8.0), True)]
    for name, xy, open_floor in (("nav2_depot", (12.08, 9.98), True),
                                 ("aws_small_house", (3.0, -1.0), False)):
        path = SHARED_MAPS / name / "map.yaml"
        out.append((name, load_map(path) if path.exists() else None, xy, open_floor))
    return out


@pytest.mark.parametrize("name, occ, xy, open_floor", floor_maps(),
                         ids=[m[0] for m in floor_maps()])
def test_every_kind_of_real_map_gives_a_costmap_with_the_rooms_cells_known(
        rig, name, occ, xy, open_floor):  # noqa: F811
    """Maps as SLAM leaves them (ragged walls, shelves and pillars on a shop floor, 0.03 m
    cells; Nav2's depot and the AWS house from ../shared/maps when present), published
    latched as map_server does, a person 1 m ahead of the robot: a costmap comes whose cells
    in the robot's room are all known and on an open floor cover the floor around the
    robot, and the person costs."""
    if occ is None:
        pytest.skip(f"{SHARED_MAPS / name} is not beside the clone")
    r = rig(OPEN_FLOOR, source=odom_source())
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    g = occ.grid
    latched.publish(grid_msg(occ.cells, (g.origin_x, g.origin_y), g.resolution))
    people, robot = r.pub(PoseArray, "people"), r.pub(PoseStamped, "robot_pose")
    x, y = xy
    robot.publish(xyyaw_to_pose_stamped(x, y, 0.0, "map", r.now()))
    people.publish(entities_to_pose_array((Entity(0, x + 1.0, y, math.pi),), "map", r.now()))
    rooms = r.node._estimation.rooms

    def around_robot():
        return rooms.current is not None and r.maps and abs(
            r.maps[-1].info.origin.position.x - (x - 4.0)) < 0.2

    wait_for(around_robot, timeout=30.0, what=f"a costmap on {name}")
    room = rooms.current
    assert "(from the map)" in rooms.describe()["room"], rooms.describe()
    assert len(room.polygon) - 1 <= 2000  # what the node's max_room_vertices takes
    grid, cost = occupancy_grid_to_cost(r.maps[-1])
    cx = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    cy = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
    in_room = np.array([[room.contains(a, b) for a in cx] for b in cy])
    assert (cost[in_room] >= 0).all()
    col = np.clip(((cx - g.origin_x) / g.resolution).astype(int), 0, g.width - 1)
    row = np.clip(((cy - g.origin_y) / g.resolution).astype(int), 0, g.height - 1)
    free = occ.cells[row[:, None], col[None, :]] == 0
    if open_floor:
        assert (cost[free] >= 0).mean() >= 0.9, name
    near = np.hypot(cx[None, :] - x - 1.0, cy[:, None] - y) < 0.5
    assert near.any(), (grid, cost.shape)
    assert cost[near].max() > 50
