"""room_source 'map' over DDS: the node derives the robot's room from the `map` topic.

A map (two rooms joined by a door, test_map_room.two_rooms) published latched on
`map` as map_server does, a robot pose and a person: the markers and the costmap use
the room the robot is in; the robot walks through the door and the room changes; bad
maps are refused with the reason and the node keeps making maps. The rig (an estimator
and a client node spun in a thread) is test_node_robot's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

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
from test_node_robot import odom_source, rig, ros  # noqa: E402, F401

from sngnn_ros.core.scene import Entity  # noqa: E402
from sngnn_ros.ros.qos import LATCHED_INPUT_QOS  # noqa: E402

pytestmark = pytest.mark.ros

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
    unknown = grid_msg(np.full((100, 100), -1))
    latched.publish(unknown)
    now = r.now()
    robot.publish(xyyaw_to_pose_stamped(1.0, 1.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((Entity(0, 2.0, 1.5, math.pi),), "map", now))
    rooms = r.node._estimation.rooms
    wait_for(lambda: rooms.describe()["room"].startswith("none: the robot at (1.00, 1.00) is "
                                                         "in unknown space"), what="the reason")
    wait_for(lambda: r.node.stats.problem and r.node.stats.problem[1] == "room",
             what="no map possible (room)")
    latched.publish(house_msg())  # a good map: maps again
    robot.publish(xyyaw_to_pose_stamped(1.0, 1.0, 0.0, "map", r.now()))
    people.publish(entities_to_pose_array((Entity(0, 2.0, 1.5, math.pi),), "map", r.now()))
    wait_for(lambda: room_x(r) and abs(room_x(r)[1] - 5.0) < 0.11, what="the left room")
    assert r.node.lifecycle_state == "active"
