"""The estimator node on a robot (issue 11): frames through a transform source, robot pose
sources, tracker message types, grid_mode map and markers.

DDS tests for the installed types (PoseArray, PoseWithCovarianceStamped, Odometry,
OccupancyGrid, MarkerArray); the transform source is the in-memory one
(`sngnn_ros.estimator.frames.InMemoryTransformSource`) passed to the node; tf2_ros is not
installed here, which the "no tf2" tests rely on. The message types that are not on
PyPI (people_msgs, hri_msgs, vision_msgs) are stand-ins (test/standins.py) fed to the
node's own subscription callbacks without DDS.
"""

from __future__ import annotations

import math
import os
import random
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

import standins  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import (  # noqa: E402
    Point,
    PolygonStamped,
    PoseArray,
    PoseStamped,
    PoseWithCovarianceStamped,
)
from harness import ros_domain, wait_for  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sngnn_ros.msg_adapters import (  # noqa: E402
    entities_to_pose_array,
    ns_to_stamp,
    occupancy_grid_to_cost,
    room_to_polygon,
    xyyaw_to_pose_stamped,
    yaw_to_quaternion,
)
from std_msgs.msg import Empty, Float32, Header  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from sngnn_ros.core.costmap import HeadingPolicy, compute_costmap  # noqa: E402
from sngnn_ros.core.engine import ComplianceEstimator  # noqa: E402
from sngnn_ros.core.interactions import infer_interactions  # noqa: E402
from sngnn_ros.core.scene import Entity, Scene  # noqa: E402
from sngnn_ros.estimator.estimation import published  # noqa: E402
from sngnn_ros.estimator.frames import InMemoryTransformSource, Transform2D  # noqa: E402
from sngnn_ros.estimator.node_config import EstimatorConfig  # noqa: E402
from sngnn_ros.estimator.pipeline import INTERACTIONS, PEOPLE, ROBOT, InteractionRef  # noqa: E402
from sngnn_ros.ros.node import (  # noqa: E402
    COMPLIANCE_QOS,
    MAP_QOS,
    SocialCostmapNode,
    StartupError,
)

srv = pytest.importorskip("sngnn_interfaces.srv")

pytestmark = pytest.mark.ros

ROOM = np.array([(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])
PERSON = Entity(0, 1.0, 0.4, math.pi)
SMALL = [Parameter("grid_mode", value="robot"),  # the window (the default: the room)
         Parameter("grid_width_m", value=4.0), Parameter("grid_height_m", value=4.0),
         Parameter("resolution", value=0.2), Parameter("rate_hz", value=20.0),
         Parameter("max_input_age_s", value=0.0),
         Parameter("evaluation", value="exact"),  # compared with the core's exact maps
         # these tests are about inputs, frames and pose sources, not where the network
         # runs: in this process, not a spawned worker each (test_node.py and the
         # executables' tests cover the default inference process)
         Parameter("inference_process", value=False)]
WAIT = 20.0
T_MAP_ODOM = Transform2D(0.5, -0.5, math.pi / 2)


@pytest.fixture(scope="module")
def ros() -> Iterator[Context]:
    dom = ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = Context()
    rclpy.init(context=ctx, domain_id=dom)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.fixture(scope="module")
def oracle() -> ComplianceEstimator:
    return ComplianceEstimator.load()


@dataclass
class Rig:
    """An estimator node and a client node in one namespace, spun in a thread."""

    node: SocialCostmapNode
    client: Any
    executor: Any
    maps: list[OccupancyGrid] = field(default_factory=list)
    markers: list[MarkerArray] = field(default_factory=list)
    pubs: dict[str, Any] = field(default_factory=dict)

    def now(self) -> int:
        return self.client.get_clock().now().nanoseconds

    def pub(self, msg_type: Any, topic: str, qos: Any = 1) -> Any:
        p = self.client.create_publisher(msg_type, topic, qos)
        wait_for(lambda: p.get_subscription_count() > 0, what=f"a subscriber on {topic}")
        self.pubs[topic] = p
        return p

    def next_map(self, after: int, where: Callable[[OccupancyGrid], bool] | None = None
                 ) -> OccupancyGrid:
        return wait_for(lambda: next((m for m in self.maps[after:]
                                      if where is None or where(m)), None), what="a costmap")


@pytest.fixture
def rig(ros: Context) -> Iterator[Callable[..., Rig]]:
    made: list[Rig] = []
    executor = MultiThreadedExecutor(num_threads=4, context=ros)
    import threading

    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and ros.ok():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()

    def factory(params: list[Parameter] | None = None, source: Any = "tf2 when present",
                spin_node: bool = True) -> Rig:
        """`source`: the transform source; by default the node's own (tf2 when importable)."""
        ns = f"/r{os.getpid()}_{len(made)}_{random.randint(0, 1 << 30)}"
        overrides = {p.name: p for p in SMALL} | {p.name: p for p in (params or [])}
        kwargs = {} if isinstance(source, str) else {"transform_source": source}
        node = SocialCostmapNode(context=ros, namespace=ns,
                                 parameter_overrides=list(overrides.values()), **kwargs)
        client = rclpy.create_node("robot_test_client", namespace=ns, context=ros)
        r = Rig(node, client, executor)
        client.create_subscription(OccupancyGrid, "social_costmap", r.maps.append, MAP_QOS)
        client.create_subscription(MarkerArray, "social_markers", r.markers.append, MAP_QOS)
        if spin_node:
            executor.add_node(node)
        executor.add_node(client)
        made.append(r)
        return r

    yield factory
    stop.set()
    thread.join(timeout=10)
    executor.shutdown(timeout_sec=10)
    for r in made:
        r.node.destroy_node()
        r.client.destroy_node()


def scene_of(people: tuple[Entity, ...], room: Any = ROOM) -> Scene:
    humans = tuple(Entity(1 + k, e.x, e.y, e.yaw) for k, e in enumerate(people))
    room32 = np.asarray(room, dtype=np.float32).astype(np.float64)
    return Scene(humans, (), infer_interactions(humans, ()), room32)


def odom_source() -> InMemoryTransformSource:
    src = InMemoryTransformSource()
    src.set_transform("map", "odom", T_MAP_ODOM, static=True)
    return src


# ------------------------------------------------------------ frames (DDS)


def test_inputs_in_another_frame_are_transformed_into_global_frame(rig, oracle) -> None:
    r = rig([Parameter("global_frame", value="map")], source=odom_source())
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    robot = r.pub(PoseStamped, "robot_pose")
    now = r.now()
    # room and robot in map, people in odom (with a leading '/', which is ignored)
    room.publish(room_to_polygon(ROOM, "map", now))
    robot.publish(xyyaw_to_pose_stamped(0.2, 0.1, 0.3, "odom", now))
    people.publish(entities_to_pose_array((PERSON,), "/odom", now))
    assert r.next_map(0).header.frame_id == "map"  # the blank first map or a real one
    x, y, yaw = T_MAP_ODOM.apply_pose(PERSON.x, PERSON.y, PERSON.yaw)
    got = wait_for(lambda: r.node.inputs.latest(PEOPLE), what="the people")[0]
    wait_for(lambda: r.node.inputs.latest(ROBOT), what="the robot pose")
    assert (got.x, got.y, got.yaw) == pytest.approx((x, y, yaw), abs=1e-6)
    rx, ry, ryaw = T_MAP_ODOM.apply_pose(0.2, 0.1, 0.3)
    assert r.node.inputs.latest(ROBOT) == pytest.approx((rx, ry, ryaw), abs=1e-6)
    grid, cost = occupancy_grid_to_cost(r.next_map(0, lambda m: abs(
        m.info.origin.position.x - (round((rx - 2.0) / 0.2) * 0.2)) < 1e-3))
    expected = published(compute_costmap(oracle, scene_of((Entity(0, x, y, yaw),)), grid,
                                         HeadingPolicy.fixed(ryaw)), EstimatorConfig()).cost
    assert np.abs(cost.astype(int) - expected).max() <= 1


def test_stamps_fallback_and_errors_through_the_node(rig) -> None:
    src = InMemoryTransformSource()
    r = rig([Parameter("global_frame", value="map"),
             Parameter("transform_tolerance", value=0.3)], source=src)
    people = r.pub(PoseArray, "people")
    t1 = r.now() - 2_000_000_000
    t2 = t1 + 1_000_000_000
    src.set_transform("map", "odom", Transform2D(0.0, 0.0, 0.0), stamp_ns=t1)
    src.set_transform("map", "odom", Transform2D(1.0, 0.0, 0.0), stamp_ns=t2)

    def send(stamp: int, frame: str = "odom") -> None:
        people.publish(entities_to_pose_array((PERSON,), frame, stamp))

    def person_x() -> float | None:
        value = r.node.inputs.latest(PEOPLE)
        return value[0].x if value else None

    send(t1 + 500_000_000)  # between the samples: interpolated
    wait_for(lambda: person_x() is not None, what="the people")
    assert person_x() == pytest.approx(PERSON.x + 0.5)
    send(t2 + 200_000_000)  # 0.2 s after the newest: the latest, as a fall-back
    wait_for(lambda: person_x() == pytest.approx(PERSON.x + 1.0), what="the fall-back")
    assert r.node.transformer.fallbacks["odom"] == 1
    send(t2 + 1_000_000_000)  # 1 s after: further than transform_tolerance
    wait_for(lambda: r.node.rejected[("people", "frame_stale")] == 1, what="a stale rejection")
    send(t2, frame="nowhere")
    wait_for(lambda: r.node.rejected[("people", "frame_lookup")] == 1, what="a lookup error")
    assert r.node.transformer.errors[("nowhere", "lookup")] == 1
    assert person_x() == pytest.approx(PERSON.x + 1.0)  # the rejected ones changed nothing
    # /diagnostics carries the counts (inputs status)
    from diagnostic_msgs.msg import DiagnosticArray

    msgs: list[Any] = []
    r.client.create_subscription(DiagnosticArray, "/diagnostics", msgs.append, 10)
    name = f"{r.node.get_fully_qualified_name().lstrip('/')}: inputs"

    def tf_values() -> dict[str, str] | None:
        for m in list(msgs):
            for st in m.status:
                if st.name == name:
                    return {kv.key: kv.value for kv in st.values}
        return None

    values = wait_for(tf_values, what="the inputs status")
    assert int(values["transforms from the latest instead of the stamp"]) == 1
    assert int(values["transforms failed"]) >= 2


def test_service_poses_in_another_frame_are_transformed(rig) -> None:
    r = rig([Parameter("global_frame", value="map")], source=odom_source())
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    robot = r.pub(PoseStamped, "robot_pose")
    now = r.now()
    room.publish(room_to_polygon(ROOM, "map", now))
    robot.publish(xyyaw_to_pose_stamped(0.0, 0.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((PERSON,), "map", now))
    r.next_map(0, lambda m: any(m.data))  # a map of the scene, not the blank one at activation
    cli = r.client.create_client(srv.GetCompliance, "get_compliance")
    assert cli.wait_for_service(timeout_sec=WAIT)

    def call(poses: list[tuple[float, float, float]], frame: str) -> Any:
        req = srv.GetCompliance.Request()
        req.poses = [xyyaw_to_pose_stamped(*p, frame, 0) for p in poses]
        fut = cli.call_async(req)
        wait_for(fut.done, what="the response")
        return fut.result()

    in_odom = [(0.1, 0.2, 0.3), (-0.5, 0.4, 2.0)]
    in_map = [T_MAP_ODOM.apply_pose(*p) for p in in_odom]
    a, b = call(in_odom, "odom"), call(in_map, "map")
    assert a.success and b.success, (a.message, b.message)
    assert np.allclose(a.compliance, b.compliance, atol=1e-5)
    bad = call([(0.0, 0.0, 0.0)], "nowhere")
    assert not bad.success and "'nowhere'" in bad.message and "'map'" in bad.message


def test_without_tf2_a_single_frame_and_tf_configurations_are_startup_errors(rig, ros) -> None:
    # the default source: tf2_ros is not importable here
    pytest.importorskip("sngnn_ros.ros.tf_source")
    from sngnn_ros.ros.tf_source import tf2_available

    if tf2_available():
        pytest.skip("tf2_ros is installed here")
    r = rig([Parameter("global_frame", value="map")])
    assert r.node.transformer is not None and r.node.transformer.source is None
    people = r.pub(PoseArray, "people")
    people.publish(entities_to_pose_array((PERSON,), "odom", r.now()))
    wait_for(lambda: r.node.rejected[("people", "frame_unavailable")] == 1,
             what="an unavailable-transform rejection")
    for params in ([Parameter("robot_pose_source", value="tf"),
                    Parameter("global_frame", value="map")],
                   [Parameter("people_type", value="hri"),
                    Parameter("global_frame", value="map")]):
        with pytest.raises(StartupError, match="tf2"):
            SocialCostmapNode(context=ros, namespace="/robot_no_tf2",
                              parameter_overrides=SMALL + params)
    with pytest.raises(StartupError, match="global_frame"):
        SocialCostmapNode(context=ros, namespace="/robot_no_frame", transform_source=odom_source(),
                          parameter_overrides=SMALL + [Parameter("robot_pose_source",
                                                                 value="tf")])
    with pytest.raises(StartupError, match="frame_id"):
        SocialCostmapNode(context=ros, namespace="/robot_two_frames",
                          parameter_overrides=SMALL + [Parameter("global_frame", value="map"),
                                                       Parameter("frame_id", value="odom")])


def test_frame_id_is_the_older_name_of_global_frame(rig) -> None:
    r = rig([Parameter("frame_id", value="/map")])
    assert r.node.config.target_frame == "map" and r.node.transformer is not None
    r.next_map(0)  # the placeholder at activation, in the known frame
    assert r.maps[0].header.frame_id == "map"


# ------------------------------------------------------- robot pose sources


@pytest.mark.parametrize("source,topic", [("pose_with_covariance", "amcl_pose"),
                                          ("odometry", "odom")])
def test_robot_pose_sources_over_dds(rig, source, topic) -> None:
    r = rig([Parameter("robot_pose_source", value=source),
             Parameter("global_frame", value="map")], source=odom_source())
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    msg_type = PoseWithCovarianceStamped if source == "pose_with_covariance" else Odometry
    pose = r.pub(msg_type, topic)
    now = r.now()
    msg = msg_type()
    msg.header = Header(frame_id="odom", stamp=ns_to_stamp(now))
    msg.pose.pose.position = Point(x=1.0, y=0.0, z=0.0)
    msg.pose.pose.orientation = yaw_to_quaternion(0.5)
    room.publish(room_to_polygon(ROOM, "map", now))
    people.publish(entities_to_pose_array((PERSON,), "map", now))
    pose.publish(msg)
    got = wait_for(lambda: r.node.inputs.latest(ROBOT), what="the robot pose")
    assert got == pytest.approx(T_MAP_ODOM.apply_pose(1.0, 0.0, 0.5), abs=1e-6)
    grid, _ = occupancy_grid_to_cost(r.next_map(0, lambda m: any(m.data)))  # not the blank one
    assert grid.origin_x + 2.0 == pytest.approx(got[0], abs=0.11)  # centred on the robot
    assert grid.origin_y + 2.0 == pytest.approx(got[1], abs=0.11)


def test_robot_pose_from_tf(rig) -> None:
    src = odom_source()
    src.set_transform("odom", "base_link", Transform2D(1.0, 0.5, 0.25), static=True)
    r = rig([Parameter("robot_pose_source", value="tf"),
             Parameter("global_frame", value="map")], source=src)
    want = (T_MAP_ODOM @ Transform2D(1.0, 0.5, 0.25))
    got = wait_for(lambda: r.node.inputs.latest(ROBOT), what="the robot pose from tf")
    assert got == pytest.approx((want.x, want.y, want.yaw), abs=1e-6)
    src2 = InMemoryTransformSource()  # no base_link: counted as frame errors
    r2 = rig([Parameter("robot_pose_source", value="tf"),
              Parameter("global_frame", value="map"),
              Parameter("robot_base_frame", value="base_footprint")], source=src2)
    src2.set_transform("map", "odom", T_MAP_ODOM, static=True)
    wait_for(lambda: r2.node.rejected[(ROBOT, "frame_lookup")] > 0, what="tf lookup errors")


# ----------------------------------------------------------- grid_mode map


def test_grid_mode_map_takes_the_geometry_of_the_map_topic(rig) -> None:
    r = rig([Parameter("grid_mode", value="map"), Parameter("heading_mode", value="min"),
             Parameter("n_headings", value=2), Parameter("global_frame", value="map")],
            source=odom_source())
    from sngnn_ros.ros.qos import LATCHED_INPUT_QOS

    static = OccupancyGrid()
    static.header = Header(frame_id="map", stamp=ns_to_stamp(r.now()))
    static.info.resolution = 0.25
    static.info.width, static.info.height = 14, 10
    static.info.origin.position.x, static.info.origin.position.y = -2.0, -1.5
    static.info.origin.orientation.w = 1.0
    static.data = [0] * (14 * 10)
    latched = r.client.create_publisher(OccupancyGrid, "map", LATCHED_INPUT_QOS)
    latched.publish(static)  # before the node subscribed: latched
    first = r.next_map(0)  # the placeholder, with the map's geometry, before any people
    grid, cost = occupancy_grid_to_cost(first)
    assert (grid.width, grid.height, grid.origin_x, grid.origin_y) == (14, 10, -2.0, -1.5)
    assert grid.resolution == pytest.approx(0.25) and (cost == 0).all()
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    now = r.now()
    room.publish(room_to_polygon(ROOM, "map", now))
    people.publish(entities_to_pose_array((PERSON,), "map", now))
    grid, cost = occupancy_grid_to_cost(r.next_map(1))
    assert (grid.width, grid.height, grid.origin_x, grid.origin_y) == (14, 10, -2.0, -1.5)
    assert cost.max() > 0
    wrong = OccupancyGrid()
    wrong.header = Header(frame_id="odom")
    wrong.info = static.info
    wrong.data = static.data
    latched.publish(wrong)
    wait_for(lambda: r.node.rejected[("map", "frame_invalid")] >= 1,
             what="a map in another frame refused")


def test_grid_mode_room_covers_the_room_given_and_follows_it(rig) -> None:
    r = rig([Parameter("grid_mode", value="room"), Parameter("global_frame", value="map")],
            source=odom_source())
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    robot = r.pub(PoseStamped, "robot_pose")
    now = r.now()
    robot.publish(xyyaw_to_pose_stamped(0.0, 0.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((PERSON,), "map", now))
    room.publish(room_to_polygon(ROOM, "map", now))
    grid, cost = occupancy_grid_to_cost(r.next_map(0, lambda m: any(m.data)))
    # the room's box at 0.2 m (not the 4 m window around the robot)
    assert (grid.width, grid.height) == (30, 30)
    assert (grid.origin_x, grid.origin_y) == pytest.approx((-3.0, -3.0), abs=1e-6)
    seen = len(r.maps)
    room.publish(room_to_polygon(ROOM + (1.0, 0.0), "map", r.now()))  # another room
    grid, _ = occupancy_grid_to_cost(
        r.next_map(seen, lambda m: abs(m.info.origin.position.x + 2.0) < 1e-6))
    assert (grid.width, grid.height, grid.origin_y) == pytest.approx((30, 30, -3.0))


# ------------------------------------------------------------------ markers


def test_markers_are_published_with_each_map_when_enabled(rig) -> None:
    r = rig([Parameter("markers", value=True), Parameter("global_frame", value="map")],
            source=odom_source())
    people, room = r.pub(PoseArray, "people"), r.pub(PolygonStamped, "room")
    robot = r.pub(PoseStamped, "robot_pose")
    now = r.now()
    room.publish(room_to_polygon(ROOM, "map", now))
    robot.publish(xyyaw_to_pose_stamped(0.0, 0.0, 0.0, "map", now))
    people.publish(entities_to_pose_array((PERSON, Entity(0, -1.0, 0.4, 0.0)), "odom", now))
    r.next_map(0, lambda m: m.info.width == 20 and any(m.data))
    arr = wait_for(lambda: r.markers[-1] if r.markers else None, what="markers")
    assert arr.markers[0].action == Marker.DELETEALL
    assert {m.header.frame_id for m in arr.markers} == {"map"}
    cyl = [m for m in arr.markers if m.ns == "people"]
    want = T_MAP_ODOM.apply_point(PERSON.x, PERSON.y)
    assert len(cyl) == 2 and (cyl[0].pose.position.x, cyl[0].pose.position.y) == \
        pytest.approx(want, abs=1e-5)
    quiet = rig([Parameter("global_frame", value="map")], source=odom_source())
    p2, room2 = quiet.pub(PoseArray, "people"), quiet.pub(PolygonStamped, "room")
    robot2 = quiet.pub(PoseStamped, "robot_pose")
    room2.publish(room_to_polygon(ROOM, "map", now))
    robot2.publish(xyyaw_to_pose_stamped(0.0, 0.0, 0.0, "map", now))
    p2.publish(entities_to_pose_array((PERSON,), "map", now))
    quiet.next_map(0, lambda m: any(m.data))
    time.sleep(0.3)
    assert quiet.markers == []


# ------------------------------------------- tracker types (stand-ins, no DDS)


@pytest.fixture
def standin_subscriptions(monkeypatch: pytest.MonkeyPatch) -> None:
    """Stand-in message classes cannot go on DDS: subscribe them on a harmless topic.

    The node's own callback (`InputSubscriptions.callbacks[topic]`) is what the
    tests call with stand-in messages.
    """
    real = SocialCostmapNode.create_subscription

    def create(self: Any, msg_type: Any, topic: str, callback: Any, qos: Any,
               **kwargs: Any) -> Any:
        if getattr(msg_type, "__module__", "") == standins.__name__:
            return real(self, Empty, "standin_" + topic.strip("/").replace("/", "_"),
                        lambda _m: None, qos, **kwargs)
        return real(self, msg_type, topic, callback, qos, **kwargs)

    monkeypatch.setattr(SocialCostmapNode, "create_subscription", create)


def header(frame: str, stamp_ns: int) -> Header:
    return Header(frame_id=frame, stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9))


def test_people_msgs_through_the_tracker_with_timeout(rig, monkeypatch,
                                                      standin_subscriptions) -> None:
    standins.install_people_msgs(monkeypatch)
    r = rig([Parameter("people_type", value="people_msgs"),
             Parameter("global_frame", value="map"),
             Parameter("track_timeout_s", value=2.0)], source=odom_source())
    cb = r.node._subs.callbacks["/people"]
    now = r.now()
    walker = standins.Person(name="a", position=Point(x=1.0, y=0.0),
                             velocity=Point(x=0.0, y=1.0), reliability=1.0)
    still = standins.Person(name="b", position=Point(x=-1.0, y=0.0), reliability=1.0)
    cb(standins.People(header=header("odom", now), people=[walker, still]))
    ents = r.node.inputs.latest(PEOPLE)
    assert len(ents) == 2
    x, y = T_MAP_ODOM.apply_point(1.0, 0.0)
    assert (ents[0].x, ents[0].y) == pytest.approx((x, y))
    # velocity (0, 1) in odom is rotated (not translated) into map: heading pi
    assert abs(math.remainder(ents[0].yaw - math.pi, 2 * math.pi)) < 1e-6
    # only "a" is updated; "b" times out, seen by the 1 Hz check without new messages
    time.sleep(1.2)
    cb(standins.People(header=header("odom", r.now()), people=[walker]))
    assert len(r.node.inputs.latest(PEOPLE)) == 2
    time.sleep(1.2)  # b is 2.4 s old, a 1.2 s
    r.node._publish_diagnostics()  # what the 1 Hz timer does (it may have done it already)
    assert len(r.node.inputs.latest(PEOPLE)) == 1
    wait_for(lambda: len(r.node.inputs.latest(PEOPLE)) == 0, timeout=5.0,
             what="every track to time out")


def test_hri_persons_from_tf_frames_and_groups_as_interactions(rig, monkeypatch,
                                                               standin_subscriptions) -> None:
    standins.install_hri_msgs(monkeypatch)
    src = odom_source()
    src.set_transform("odom", "person_p1", Transform2D(1.0, 0.0, math.pi), static=True)
    src.set_transform("map", "person_p2", Transform2D(-1.0, 1.0, 0.0), static=True)
    r = rig([Parameter("people_type", value="hri"), Parameter("global_frame", value="map")],
            source=src)
    ids = r.node._subs.callbacks["/humans/persons/tracked"]
    groups = r.node._subs.callbacks["/humans/interactions/groups"]
    now = r.now()
    ids(standins.IdsList(header=header("", now), ids=["p1", "p2", "p3"]))  # p3: no frame
    ents = r.node.inputs.latest(PEOPLE)
    t = T_MAP_ODOM @ Transform2D(1.0, 0.0, math.pi)
    assert [(e.x, e.y) for e in ents] == [pytest.approx((t.x, t.y)), pytest.approx((-1.0, 1.0))]
    assert r.node.rejected[(PEOPLE, "frame_lookup")] == 1  # person_p3
    assert r.node.inputs.latest(INTERACTIONS) is None  # no group yet: inferred
    groups(standins.Group(header=header("", now), group_id="g", members=["p2", "p1"]))
    assert set(r.node.inputs.latest(INTERACTIONS)) == {InteractionRef(0, 1, False),
                                                       InteractionRef(1, 0, False)}
    ids(standins.IdsList(header=header("", r.now()), ids=["p2"]))  # complete list: p1 gone
    assert len(r.node.inputs.latest(PEOPLE)) == 1
    assert r.node.inputs.latest(INTERACTIONS) == ()


HRI_PEOPLE = {"p1": Transform2D(1.0, 0.5, math.pi), "p2": Transform2D(-1.0, 1.0, 0.0),
              "p3": Transform2D(0.5, -1.2, 1.0)}  # person_<id> in odom
HRI_OBJECTS = (Entity(0, 0.8, 1.6, 0.0), Entity(0, -1.5, -1.0, 0.0))  # in map


@pytest.mark.parametrize("pattern", ["late", "stale", "partial"])
def test_hri_persons_whose_tf_comes_after_the_ids_keep_their_pose_in_every_map(
        rig, monkeypatch, standin_subscriptions, oracle, pattern) -> None:
    """Issue 25: a ROS4HRI IdsList arrives before the person_<id> transforms of its stamp
    (tf behind the ids on a busy CPU). Each person keeps the last pose the node had, so
    every map and score of the unchanged scene is the same, and is the core's.

    late: each stamp's transforms come right after its ids (the lookup at the stamp
    fails, the latest is 50 ms old: a fall-back); stale: none for 0.6 s, twice
    (further than transform_tolerance from the ids' stamps: the lookups fail); partial:
    one person's transforms stop for 0.6 s while the others keep coming.
    """
    standins.install_hri_msgs(monkeypatch)
    src = odom_source()
    src.set_transform("odom", "base_link", Transform2D(0.3, -0.2, 0.4), static=True)
    r = rig([Parameter("people_type", value="hri"), Parameter("global_frame", value="map"),
             Parameter("robot_pose_source", value="tf"),
             Parameter("infer_interactions", value=False),
             Parameter("track_timeout_s", value=5.0)], source=src)  # far above the gaps
    scores: list[float] = []
    r.client.create_subscription(Float32, "compliance", lambda m: scores.append(m.data),
                                 COMPLIANCE_QOS)
    cbs = r.node._subs.callbacks
    cbs["room"](room_to_polygon(ROOM, "map", 0))
    cbs["objects"](entities_to_pose_array(HRI_OBJECTS, "map", 0))
    ids = cbs["/humans/persons/tracked"]

    def deliver(stamp: int, who: tuple[str, ...] = tuple(HRI_PEOPLE)) -> None:
        for pid in who:
            src.set_transform("odom", f"person_{pid}", HRI_PEOPLE[pid], stamp_ns=stamp)

    t0 = r.now()
    deliver(t0)
    ids(standins.IdsList(header=header("", t0), ids=list(HRI_PEOPLE)))
    wait_for(lambda: r.node.inputs.latest(ROBOT), what="the robot pose from tf")
    first = r.next_map(0, lambda m: max(m.data) > 0)  # a map with people (not the blank one)
    wait_for(lambda: scores, what="a compliance score")
    n_maps, n_scores = r.maps.index(first), len(scores)
    # by the clock, not by rounds: a round can take much longer than its 50 ms sleep (the
    # node's warnings look their caller's file up on a slow file system), and what the
    # test is about is how long the transforms stay away (0.6 s, twice)
    start, rounds = time.monotonic(), 0
    while (elapsed := time.monotonic() - start) < 2.0 or rounds < 40:  # 40 as before, at least
        rounds += 1
        stamp = r.now()
        ids(standins.IdsList(header=header("", stamp), ids=list(HRI_PEOPLE)))
        gap = pattern in ("stale", "partial") and elapsed % 1.0 >= 0.4
        if not gap:
            deliver(stamp)  # after the ids, as tf does when it is behind
        elif pattern == "partial":
            deliver(stamp, ("p1", "p3"))
        time.sleep(0.05)
    time.sleep(0.3)
    if pattern != "late":  # the lookups did fail: the persons were kept, not dropped
        assert r.node.rejected[(PEOPLE, "frame_stale")] > 0
    maps = r.maps[n_maps:]
    assert len(maps) >= 10 and len(scores) - n_scores >= 10
    assert all(m.data.tolist() == first.data.tolist() for m in maps)
    assert len(set(scores[n_scores - 1:])) == 1, sorted(set(scores))
    # ... and it is the core's score of the scene
    humans = tuple(Entity(1 + k, *(T_MAP_ODOM @ t).apply_pose(0.0, 0.0, 0.0))
                   for k, t in enumerate(HRI_PEOPLE.values()))
    objects = tuple(Entity(4 + k, o.x, o.y, o.yaw) for k, o in enumerate(HRI_OBJECTS))
    scene = Scene(humans, objects, (), np.asarray(ROOM, np.float32).astype(np.float64))
    robot = T_MAP_ODOM @ Transform2D(0.3, -0.2, 0.4)
    want = oracle.score(scene, np.array([[robot.x, robot.y, robot.yaw]]))[0]
    assert scores[-1] == pytest.approx(want, abs=1e-4)


def test_detection3d_people_and_objects_with_class_filters(rig, monkeypatch,
                                                            standin_subscriptions) -> None:
    standins.install_vision_msgs(monkeypatch)
    r = rig([Parameter("people_type", value="detection3d"),
             Parameter("objects_type", value="detection3d"),
             Parameter("objects_classes", value="chair, table"),
             Parameter("global_frame", value="map")], source=odom_source())
    people_cb = r.node._subs.callbacks["detections"]
    objects_cb = r.node._subs.callbacks["object_detections"]

    def det(did: str, cls: str, score: float, x: float, y: float) -> Any:
        hyp = standins.ObjectHypothesisWithPose(
            hypothesis=standins.ObjectHypothesis(class_id=cls, score=score))
        hyp.pose.pose.position = Point(x=x, y=y)
        hyp.pose.pose.orientation.w = 1.0
        d = standins.Detection3D(results=[hyp], id=did)
        d.bbox.center.position = Point(x=x, y=y)
        d.bbox.center.orientation = yaw_to_quaternion(0.7)
        return d

    now = r.now()
    msg = standins.Detection3DArray(header=header("odom", now), detections=[
        det("1", "person", 0.9, 1.0, 0.0), det("2", "person", 0.3, 0.0, 1.0),
        det("3", "chair", 0.8, 2.0, 0.0), det("4", "dog", 0.9, 0.0, 2.0)])
    people_cb(msg)
    objects_cb(msg)
    people = r.node.inputs.latest(PEOPLE)
    objects = r.node.inputs.latest("objects")
    assert len(people) == 1  # class 'person' and score >= 0.5
    assert (people[0].x, people[0].y) == pytest.approx(T_MAP_ODOM.apply_point(1.0, 0.0))
    assert len(objects) == 1 and (objects[0].x, objects[0].y) == pytest.approx(
        T_MAP_ODOM.apply_point(2.0, 0.0))
    assert objects[0].yaw == pytest.approx(T_MAP_ODOM.apply_yaw(0.7))  # yaw from the box
    # the same id 0.5 s later 0.5 m further along odom x: velocity -> heading (map: +pi/2)
    later = now + 500_000_000
    people_cb(standins.Detection3DArray(header=header("odom", later), detections=[
        det("1", "person", 0.9, 1.5, 0.0)]))
    assert r.node.inputs.latest(PEOPLE)[0].yaw == pytest.approx(math.pi / 2, abs=1e-6)


def test_a_missing_message_package_is_a_startup_error_naming_it(ros, monkeypatch) -> None:
    for param, value, package in [("people_type", "people_msgs", "people_msgs"),
                                  ("people_type", "detection3d", "vision_msgs"),
                                  ("objects_type", "detection3d", "vision_msgs")]:
        standins.hide_module(monkeypatch, package)
        with pytest.raises(StartupError, match=package):
            SocialCostmapNode(context=ros, namespace="/robot_missing", transform_source=None,
                              parameter_overrides=SMALL + [Parameter(param, value=value)])
