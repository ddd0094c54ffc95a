"""The sngnn_estimator node over a real DDS graph (Fast DDS on localhost).

One rclpy context per module (the test process's ROS_DOMAIN_ID, test/harness.py),
a MultiThreadedExecutor spinning in a thread; each test gets a fresh node in its own
namespace, so a latched map of one test never reaches another. Publishers in other processes
check the QoS promises across processes. Small grids (4 m at 0.2 m) keep it fast.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped  # noqa: E402
from harness import ros_domain, wait_for  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sngnn_ros.msg_adapters import (  # noqa: E402
    entities_to_pose_array,
    interactions_to_msg,
    occupancy_grid_to_cost,
    room_to_polygon,
    xyyaw_to_pose_stamped,
)
from std_msgs.msg import Float32, Int32MultiArray  # noqa: E402

from sngnn_ros.core.costmap import HeadingPolicy, compute_costmap, cost_fraction  # noqa: E402
from sngnn_ros.core.engine import ComplianceEstimator  # noqa: E402
from sngnn_ros.core.interactions import infer_interactions  # noqa: E402
from sngnn_ros.core.scene import Entity, Interaction, Scene  # noqa: E402
from sngnn_ros.estimator.estimation import published  # noqa: E402
from sngnn_ros.estimator.node_config import EstimatorConfig  # noqa: E402
from sngnn_ros.estimator.pipeline import InputError, InteractionRef  # noqa: E402
from sngnn_ros.ros.node import MAP_QOS, SocialCostmapNode, StartupError  # noqa: E402

DEFAULTS = EstimatorConfig()  # the node's defaults: the cost_shape and max_cost it publishes with

srv = pytest.importorskip("sngnn_interfaces.srv")

pytestmark = pytest.mark.ros

ROOM = np.array([(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])
PERSON = Entity(0, 1.0, 0.4, math.pi)  # 1 m ahead of the robot, facing it
ROBOT = (0.0, 0.0, 0.0)
SMALL = [Parameter("grid_mode", value="robot"),  # the window (the default: the room)
         Parameter("grid_width_m", value=4.0), Parameter("grid_height_m", value=4.0),
         Parameter("resolution", value=0.2), Parameter("rate_hz", value=20.0),
         Parameter("max_input_age_s", value=0.0),
         Parameter("evaluation", value="exact"),  # compared cell by cell with the core
         # the network in this process: most tests here are about topics, the service and
         # parameters, and a spawned inference process costs each seconds of CPU; the tests
         # of the default layout ask for it with `WORKER_PROCESS`
         Parameter("inference_process", value=False)]
WORKER_PROCESS = Parameter("inference_process", value=True)  # the node's default
WAIT = 20.0  # generous: two cores, someone may be training


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def domain() -> int:
    dom = ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(dom)  # for the publisher subprocesses
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return dom


@dataclass
class Ros:
    """The module's rclpy context; each test spins its nodes in its own executor thread."""

    context: Context
    count: int = 0


@pytest.fixture(scope="module")
def ros(domain: int) -> Iterator[Ros]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    yield Ros(ctx)
    rclpy.shutdown(context=ctx)


class Spinner:
    """A MultiThreadedExecutor in a thread; nodes are destroyed only after it stopped
    (destroying a node under a spinning executor races in rclpy)."""

    def __init__(self, ros: Ros) -> None:
        self.executor = MultiThreadedExecutor(num_threads=4, context=ros.context)
        self.nodes: list[Any] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop.is_set() and self.executor.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def add(self, node: Any) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def close(self) -> bool:
        """Stop and destroy everything; True when the executor thread was still alive."""
        alive = self.thread.is_alive()
        self.stop.set()
        self.thread.join(timeout=10)
        # callbacks still running in the pool must finish before the executor goes
        for task in list(getattr(self.executor, "_futures", [])):
            wait_for(task.done, what="running callbacks to finish")
        self.executor.shutdown(timeout_sec=10)
        for n in reversed(self.nodes):
            n.destroy_node()
        return alive


@pytest.fixture(scope="module")
def oracle() -> ComplianceEstimator:
    """An independent estimator on the same model file as the node's."""
    return ComplianceEstimator.load()


@dataclass
class Harness:
    """A fresh estimator node plus a client node in namespace `ns`."""

    ros: Ros
    ns: str
    node: SocialCostmapNode
    client: Any
    maps: list[OccupancyGrid] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        c = self.client
        self.pubs = {
            "people": c.create_publisher(PoseArray, "people", 1),
            "objects": c.create_publisher(PoseArray, "objects", 1),
            "room": c.create_publisher(PolygonStamped, "room", 1),
            "robot_pose": c.create_publisher(PoseStamped, "robot_pose", 1),
            "interactions": c.create_publisher(Int32MultiArray, "interactions", 1),
        }
        c.create_subscription(OccupancyGrid, "social_costmap", self.maps.append, MAP_QOS)
        c.create_subscription(Float32, "compliance", lambda m: self.scores.append(m.data), 10)
        self.cli = c.create_client(srv.GetCompliance, "get_compliance")
        assert self.cli.wait_for_service(timeout_sec=WAIT)
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()),
                 what="the node's subscriptions")

    def now(self) -> int:
        return self.client.get_clock().now().nanoseconds

    def publish(self, people: tuple[Entity, ...] | None = (PERSON,), room: Any = ROOM,
                robot: tuple[float, float, float] | None = ROBOT, objects: tuple | None = (),
                frame: str = "map", stamp: int | None = None) -> None:
        stamp = self.now() if stamp is None else stamp
        if room is not None:
            self.pubs["room"].publish(room_to_polygon(room, frame, stamp))
        if objects is not None:
            self.pubs["objects"].publish(entities_to_pose_array(objects, frame, stamp))
        if people is not None:
            self.pubs["people"].publish(entities_to_pose_array(people, frame, stamp))
        if robot is not None:
            self.pubs["robot_pose"].publish(xyyaw_to_pose_stamped(*robot, frame, stamp))

    def next_map(self, after: int | None = None,
                 where: Callable[[OccupancyGrid], bool] | None = None) -> OccupancyGrid:
        """The first map received after the first `after` maps (that satisfies `where`)."""
        n = len(self.maps) if after is None else after

        def found() -> OccupancyGrid | None:
            return next((m for m in self.maps[n:] if where is None or where(m)), None)

        return wait_for(found, what="a costmap")

    def call(self, poses: list[tuple[float, float, float]], frame: str = "map") -> Any:
        req = srv.GetCompliance.Request()
        req.poses = [xyyaw_to_pose_stamped(*p, frame, 0) for p in poses]
        fut = self.cli.call_async(req)
        wait_for(fut.done, what="the get_compliance response")
        return fut.result()

    def rejected(self, kind: str, reason: str) -> int:
        return self.node.rejected[(kind, reason)]


@pytest.fixture
def spinner(ros: Ros) -> Iterator[Spinner]:
    sp = Spinner(ros)
    yield sp
    assert sp.close(), "a callback raised: the executor thread died"


@pytest.fixture
def make(ros: Ros, spinner: Spinner) -> Callable[..., Harness]:
    def factory(params: list[Parameter] | None = None) -> Harness:
        ros.count += 1
        ns = f"/t{os.getpid()}_{ros.count}"
        overrides = {p.name: p for p in SMALL} | {p.name: p for p in (params or [])}
        node = spinner.add(SocialCostmapNode(context=ros.context, namespace=ns,
                                             parameter_overrides=list(overrides.values())))
        client = spinner.add(rclpy.create_node("sngnn_test_client", namespace=ns,
                                               context=ros.context))
        return Harness(ros, ns, node, client)

    return factory


def core_scene(people: tuple[Entity, ...] = (PERSON,), objects: tuple[Entity, ...] = (),
               room: Any = ROOM) -> Scene:
    """The scene the node builds: ids 1.. in order, float32 room (Point32), inferred links."""
    humans = tuple(Entity(1 + k, e.x, e.y, e.yaw) for k, e in enumerate(people))
    objs = tuple(Entity(1 + len(humans) + k, e.x, e.y, e.yaw) for k, e in enumerate(objects))
    room32 = np.asarray(room, dtype=np.float32).astype(np.float64)
    return Scene(humans, objs, infer_interactions(humans, objs), room32)


# ------------------------------------------------------------------ tests


def test_costmap_geometry_values_and_equality_with_the_core(make, oracle) -> None:
    h = make()
    h.publish()
    msg = h.next_map()
    grid, cost = occupancy_grid_to_cost(msg)
    assert msg.header.frame_id == "map"
    assert (grid.width, grid.height, grid.resolution) == (20, 20, pytest.approx(0.2))
    assert (grid.origin_x, grid.origin_y) == (pytest.approx(-2.0), pytest.approx(-2.0))
    near = cost[grid.cell_of(PERSON.x - 0.3, PERSON.y)]
    far = cost[grid.cell_of(-1.7, -1.7)]
    assert near > far + 10, (near, far)
    expected = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.fixed(ROBOT[2]))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)  # max_cost 99: never lethal
    # the compliance topic: the score at the robot pose with the robot's yaw
    wait_for(lambda: h.scores, what="a compliance message")
    assert h.scores[-1] == pytest.approx(
        float(oracle.score(core_scene(), np.array([ROBOT]))[0]), abs=1e-5)


def test_by_default_the_map_is_the_whole_room_wherever_the_robot_is(make, oracle) -> None:
    """grid_mode auto (the default): the room's grid, the same cells however the robot
    moves; past room_grid_max_cells the robot's window again."""
    h = make([Parameter("grid_mode", value="auto")])
    h.publish(robot=(0.55, -0.35, 1.0))
    grid, cost = occupancy_grid_to_cost(h.next_map())
    assert (grid.width, grid.height) == (30, 30)  # the 6 m room at 0.2 m, not the 4 m window
    assert (grid.origin_x, grid.origin_y) == (pytest.approx(-3.0), pytest.approx(-3.0))
    expected = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.fixed(1.0))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    n = len(h.maps)
    h.publish(robot=(-2.0, 2.1, 0.0))
    again, _ = occupancy_grid_to_cost(h.next_map(n))
    assert again == grid
    n = len(h.maps)
    res = h.node.set_parameters_atomically([Parameter("room_grid_max_cells", value=899)])
    assert res.successful, res.reason
    h.publish(robot=(-2.0, 2.1, 0.0))
    window, _ = occupancy_grid_to_cost(h.next_map(n, lambda m: m.info.width == 20))
    assert abs(window.origin_x + 2.0 + 2.0) <= 0.2 and abs(window.origin_y + 2.0 - 2.1) <= 0.2


def test_grid_follows_the_robot_and_fixed_mode(make, oracle) -> None:
    h = make()
    h.publish(robot=(0.55, -0.35, 1.0))
    grid, cost = occupancy_grid_to_cost(h.next_map())
    assert (grid.origin_x, grid.origin_y) == (pytest.approx(-1.4), pytest.approx(-2.4))
    expected = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.fixed(1.0))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    n = len(h.maps)
    res = h.node.set_parameters_atomically([Parameter("grid_mode", value="fixed"),
                                            Parameter("fixed_origin_x", value=-3.4),
                                            Parameter("fixed_origin_y", value=-1.0),
                                            Parameter("heading_mode", value="min"),
                                            Parameter("n_headings", value=2),
                                            Parameter("outside_room_cost", value=100)])
    assert res.successful, res.reason
    grid, cost = occupancy_grid_to_cost(h.next_map(n, lambda m: m.info.origin.position.x < -3))
    assert (grid.origin_x, grid.origin_y, grid.width) == (-3.4, -1.0, 20)
    expected = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.around(2, "min"),
                               outside=100)
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    assert (cost[:, :2] == 100).all()  # cell centres at x = -3.3, -3.1: outside the room


def test_bad_parameter_values_are_rejected_with_a_reason(make) -> None:
    h = make()
    for p, words in [(Parameter("resolution", value=-1.0), "range"),
                     (Parameter("grid_mode", value="sideways"), "grid_mode"),
                     (Parameter("model_path", value="/x.pt"), "read-only")]:
        res = h.node.set_parameters([p])[0]
        assert not res.successful and words in res.reason, res.reason
    res = h.node.set_parameters_atomically([Parameter("grid_width_m", value=500.0),
                                            Parameter("grid_height_m", value=500.0)])
    assert not res.successful and "cells" in res.reason, res.reason
    assert h.node.config.resolution == pytest.approx(0.2)


def test_service_one_and_many_poses_equal_the_core(make, oracle) -> None:
    h = make()
    resp = h.call([(0.0, 0.0, 0.0)])
    assert not resp.success and "no scene yet" in resp.message and "people" in resp.message
    resp = h.call([])
    assert resp.success and len(resp.compliance) == 0 and len(resp.costs) == 0
    h.publish()
    h.next_map()
    one = h.call([(0.3, -0.2, 0.5)])
    assert one.success, one.message
    want = oracle.score(core_scene(), np.array([(0.3, -0.2, 0.5)]))
    assert list(one.compliance) == pytest.approx(want.tolist(), abs=1e-5)
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-2.5, 2.5, (300, 2)), rng.uniform(-3, 3, 300)])
    many = h.call([tuple(p) for p in poses])
    want = oracle.score(core_scene(), poses)
    assert many.success and len(many.compliance) == 300
    assert np.allclose(many.compliance, want, atol=1e-5)
    # the costs as the map shapes them (the default cost_shape, disturbing), not rounded
    assert np.allclose(many.costs, 100 * cost_fraction(want, 1.0, "disturbing"), atol=1e-2)


def test_service_rejects_a_frame_mismatch_and_bad_poses(make) -> None:
    h = make()
    h.publish()
    h.next_map()
    resp = h.call([(0.0, 0.0, 0.0)], frame="odom")
    assert not resp.success and "'odom'" in resp.message and "'map'" in resp.message
    req = srv.GetCompliance.Request()
    bad = xyyaw_to_pose_stamped(0.0, 0.0, 0.0, "map", 0)
    bad.pose.orientation.w = 0.0
    req.poses = [bad]
    fut = h.cli.call_async(req)
    wait_for(fut.done)
    assert not fut.result().success and "quaternion" in fut.result().message


def test_zero_people_is_a_valid_scene(make) -> None:
    h = make()
    h.publish(people=())
    grid, cost = occupancy_grid_to_cost(h.next_map())
    assert (cost >= 0).all()  # the grid lies inside the room
    assert np.median(cost) < 25  # nobody to disturb


def test_explicit_interactions_are_used(make, oracle) -> None:
    h = make()
    a, b = Entity(0, 1.0, 0.5, -math.pi / 2), Entity(1, 1.0, -1.5, math.pi)  # not facing
    h.pubs["interactions"].publish(interactions_to_msg([InteractionRef(0, 1, False)]))
    time.sleep(0.2)
    h.publish(people=(a, b))
    grid, cost = occupancy_grid_to_cost(h.next_map())
    humans = (Entity(1, a.x, a.y, a.yaw), Entity(2, b.x, b.y, b.yaw))
    room32 = ROOM.astype(np.float32).astype(np.float64)
    scene = Scene(humans, (), (Interaction(1, 2),), room32)
    expected = compute_costmap(oracle, scene, grid, HeadingPolicy.fixed(0.0))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)


def test_bad_inputs_are_skipped_and_the_node_keeps_serving(make) -> None:
    h = make([Parameter("max_input_age_s", value=2.0)])
    h.publish()
    h.next_map()
    n = len(h.maps)
    # NaN pose
    h.publish(people=(Entity(0, math.nan, 0.0, 0.0),), room=None, robot=None, objects=None)
    wait_for(lambda: h.rejected("people", "invalid"), what="NaN person rejected")
    # degenerate room (collinear)
    h.pubs["room"].publish(room_to_polygon(np.array([(0, 0), (1, 1), (2, 2)], float), "map",
                                           h.now()))
    wait_for(lambda: h.rejected("room", "invalid"), what="degenerate room rejected")
    # empty polygon
    h.pubs["room"].publish(room_to_polygon(np.zeros((0, 2)), "map", h.now()))
    wait_for(lambda: h.rejected("room", "invalid") >= 2, what="empty room rejected")
    # frame mismatch
    h.publish(frame="odom", room=None, objects=None)
    wait_for(lambda: h.rejected("people", "frame") and h.rejected("robot_pose", "frame"),
             what="frame mismatch rejected")
    # stale stamp
    h.publish(stamp=h.now() - 10 * 1_000_000_000, room=None, objects=None)
    wait_for(lambda: h.rejected("people", "stale"), what="stale person rejected")
    assert len(h.maps) == n  # none of it produced a map
    # still answering and mapping good inputs: all four fresh, since the first ones may
    # be past max_input_age_s by now on a loaded machine
    v = h.node.inputs.version
    h.publish()
    # ... and in before the call: a service request can overtake topic messages
    wait_for(lambda: h.node.inputs.version >= v + 4, what="the fresh inputs")
    resp = h.call([(0.0, 0.0, 0.0)])
    assert resp.success, resp.message
    h.next_map(n)
    # inputs that age past the limit stop the maps, and the service says why
    time.sleep(2.3)
    resp = h.call([(0.0, 0.0, 0.0)])
    assert not resp.success and "old" in resp.message


def test_latched_costmap_reaches_a_late_subscriber(make) -> None:
    h = make()
    h.publish()
    h.next_map()
    time.sleep(0.3)
    late: list[OccupancyGrid] = []
    h.client.create_subscription(OccupancyGrid, "social_costmap", late.append, MAP_QOS)
    wait_for(lambda: late, timeout=5.0, what="the latched map")
    assert late[0].info.width == 20


def test_service_answers_while_a_map_is_computed(make) -> None:
    """The timer and the service run in different callback groups and threads."""
    h = make([Parameter("resolution", value=0.04), Parameter("grid_width_m", value=6.0),
              Parameter("grid_height_m", value=6.0), WORKER_PROCESS])  # 22,500 cells: slow
    h.publish()
    h.next_map()
    n = len(h.maps)
    h.publish(people=None, room=None, objects=None, robot=(0.1, 0.0, 0.0))  # one new input
    wait_for(lambda: h.node.inputs.version == h.node._last_version, what="the map to start")
    resp = h.call([(0.0, 0.0, 0.0)])
    answered_during_map = len(h.maps) == n
    assert resp.success
    h.next_map(n)
    assert answered_during_map, "the service waited for the map"


# ------------------------------------------------------------------ other processes

PUBLISHER = textwrap.dedent("""
    import sys, time, math
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy as R, DurabilityPolicy as D
    from geometry_msgs.msg import PoseArray, Pose, PolygonStamped, Point32, PoseStamped
    ns, people_rel = sys.argv[1], sys.argv[2]
    rclpy.init()
    n = rclpy.create_node("pub", namespace=ns)
    latched = QoSProfile(depth=1, reliability=R.RELIABLE, durability=D.TRANSIENT_LOCAL)
    rel = R.RELIABLE if people_rel == "reliable" else R.BEST_EFFORT
    room = n.create_publisher(PolygonStamped, "room", latched)
    people = n.create_publisher(PoseArray, "people", QoSProfile(depth=1, reliability=rel))
    robot = n.create_publisher(PoseStamped, "robot_pose",
                               QoSProfile(depth=1, reliability=R.BEST_EFFORT))
    m = PolygonStamped()
    m.header.frame_id = "map"
    m.polygon.points = [Point32(x=x, y=y) for x, y in ((-3., -3.), (3., -3.), (3., 3.), (-3., 3.))]
    room.publish(m)  # once, latched: the node starts later
    print("ready", flush=True)
    p = PoseArray()
    p.header.frame_id = "map"
    p.poses = [Pose()]
    p.poses[0].position.x = 1.0
    r = PoseStamped()
    r.header.frame_id = "map"
    end = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < end:
        people.publish(p)
        robot.publish(r)
        rclpy.spin_once(n, timeout_sec=0.1)
    rclpy.shutdown()
""")


@pytest.mark.parametrize("people_qos", ["reliable", "best_effort"])
def test_publishers_in_another_process_reliable_best_effort_and_latched(
        ros: Ros, spinner: Spinner, people_qos: str) -> None:
    ns = f"/x{os.getpid()}_{people_qos}"
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, ns, people_qos, "40"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ))
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "ready" in line, line + proc.stdout.read()
        time.sleep(1.0)  # the latched room is out before the node exists
        node = spinner.add(SocialCostmapNode(context=ros.context, namespace=ns,
                                             parameter_overrides=SMALL))
        wait_for(lambda: node.maps_published > 0, what=f"a map from {people_qos} people")
        snap = node.inputs.snapshot(0, need_robot=True)
        assert len(snap.people) == 1 and snap.frame_id == "map"
    finally:
        proc.kill()
        proc.wait()


def test_missing_or_corrupt_model_is_a_startup_error(ros: Ros, tmp_path) -> None:
    for path in (tmp_path / "missing.pt", tmp_path / "corrupt.pt"):
        if path.name == "corrupt.pt":
            path.write_bytes(b"not a checkpoint")
        with pytest.raises(StartupError, match=str(path)):
            # loaded in this process (the worker's refusal, through the installed
            # executable: test_executables.py)
            SocialCostmapNode(context=ros.context, namespace="/bad",
                              parameter_overrides=[Parameter("model_path", value=str(path)),
                                                   SMALL[-1]])


# ------------------------------------------------------------------ lifecycle, diagnostics


def _lifecycle_clients(client: Any, ns: str) -> tuple[Callable[[int], bool], Callable[[], str]]:
    from lifecycle_msgs.srv import ChangeState, GetState

    change = client.create_client(ChangeState, f"{ns}/sngnn_estimator/change_state")
    get = client.create_client(GetState, f"{ns}/sngnn_estimator/get_state")
    assert change.wait_for_service(timeout_sec=WAIT) and get.wait_for_service(timeout_sec=WAIT)

    def transition(tid: int) -> bool:
        req = ChangeState.Request()
        req.transition.id = tid
        fut = change.call_async(req)
        wait_for(fut.done, what=f"transition {tid}")
        return bool(fut.result().success)

    def state() -> str:
        fut = get.call_async(GetState.Request())
        wait_for(fut.done, what="get_state")
        return str(fut.result().current_state.label)

    return transition, state


def test_lifecycle_transitions_over_dds(ros: Ros, spinner: Spinner) -> None:
    """What nav2_lifecycle_manager does: configure, activate, deactivate, cleanup, again."""
    from lifecycle_msgs.msg import Transition

    ros.count += 1
    ns = f"/lc{os.getpid()}_{ros.count}"
    node = spinner.add(SocialCostmapNode(
        context=ros.context, namespace=ns,
        parameter_overrides=SMALL + [Parameter("autostart", value=False), WORKER_PROCESS]))
    client = spinner.add(rclpy.create_node("sngnn_lc_client", namespace=ns, context=ros.context))
    transition, state = _lifecycle_clients(client, ns)
    assert state() == "unconfigured"
    assert node.maps_published == 0

    assert transition(Transition.TRANSITION_CONFIGURE) and state() == "inactive"
    h = Harness(ros, ns, node, client)  # the service and subscriptions exist once configured

    def received() -> bool:  # best effort: a message sent as discovery completes can be lost
        try:
            node.inputs.snapshot(0, 0.0, need_robot=True)
            return True
        except InputError:
            h.publish()
            return False

    wait_for(received, what="the inputs, received while inactive")
    resp = h.call([(0.0, 0.0, 0.0)])
    assert not resp.success and "inactive" in resp.message
    time.sleep(1.0)
    assert h.maps == [] and node.maps_published == 0, "an inactive node published a map"

    assert transition(Transition.TRANSITION_ACTIVATE) and state() == "active"
    # the inputs received while inactive are mapped at once (maps[0] may already be it)
    h.next_map(0, where=lambda m: (occupancy_grid_to_cost(m)[1] > 0).any())
    assert h.call([(0.0, 0.0, 0.0)]).success

    assert transition(Transition.TRANSITION_DEACTIVATE) and state() == "inactive"
    n = len(h.maps)
    h.publish(robot=(0.3, 0.0, 0.0))
    time.sleep(1.0)
    assert len(h.maps) == n, "a deactivated node published a map"

    assert transition(Transition.TRANSITION_CLEANUP) and state() == "unconfigured"
    assert transition(Transition.TRANSITION_CONFIGURE)
    assert transition(Transition.TRANSITION_ACTIVATE) and state() == "active"
    h.publish(robot=(0.2, 0.0, 0.0))
    h.next_map(n)


def _statuses(msgs: list[Any], prefix: str) -> dict[str, Any]:
    """The newest DiagnosticStatus of each concern whose name starts with `prefix`."""
    out: dict[str, Any] = {}
    for m in list(msgs):
        for s in m.status:
            if s.name.startswith(prefix):
                out[s.name[len(prefix):]] = s
    return out


def test_diagnostics_report_the_map_the_inputs_and_the_model(make) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    h = make([WORKER_PROCESS])
    msgs: list[Any] = []
    h.client.create_subscription(DiagnosticArray, "/diagnostics", msgs.append, 10)
    prefix = f"{h.ns.lstrip('/')}/sngnn_estimator: "

    def status(name: str, level: bytes, text: str = "") -> Any:
        s = _statuses(msgs, prefix).get(name)
        return s if s is not None and s.level == level and text in s.message else None

    # nothing received yet: no map is possible, and the inputs say what is missing
    wait_for(lambda: status("costmap", DiagnosticStatus.ERROR, "missing"),
             what="costmap ERROR before any input")
    inputs = wait_for(lambda: status("inputs", DiagnosticStatus.WARN, "never received"),
                      what="inputs WARN before any input")
    assert "people" in inputs.message and "room" in inputs.message
    model = wait_for(lambda: status("model", DiagnosticStatus.OK), what="model OK")
    values = {kv.key: kv.value for kv in model.values}
    assert values["model"].endswith(".pt") and values["process"] == "worker process"

    h.publish()
    h.next_map()
    ok = wait_for(lambda: status("costmap", DiagnosticStatus.OK), what="costmap OK after a map")
    values = {kv.key: kv.value for kv in ok.values}
    assert float(values["maps"]) >= 1 and values["state"] == "active"
    assert float(values["latency_p50_ms"]) > 0
    wait_for(lambda: status("inputs", DiagnosticStatus.OK), what="inputs OK")

    h.publish(frame="elsewhere")  # rejected: counted by reason
    wait_for(lambda: (s := status("inputs", DiagnosticStatus.OK)) and any(
        kv.key == "rejected people (frame)" and int(kv.value) >= 1 for kv in s.values),
        what="the rejected message in the inputs status")


def test_service_refuses_more_poses_than_the_cap_at_once(make) -> None:
    h = make([Parameter("max_service_poses", value=5)])
    h.publish()
    h.next_map()
    assert h.call([(0.0, 0.0, 0.0)] * 5).success
    t0 = time.monotonic()
    resp = h.call([(0.0, 0.0, 0.0)] * 6)
    assert not resp.success and "max_service_poses (5)" in resp.message
    assert time.monotonic() - t0 < WAIT


def test_a_huge_people_message_does_not_hold_up_the_next_normal_one(make) -> None:
    """20,000 people (a tracker glitch), then a normal message: its map comes promptly."""
    h = make([Parameter("max_people", value=50), WORKER_PROCESS])
    h.publish()
    h.next_map()
    rng = np.random.default_rng(1)
    crowd = tuple(Entity(0, float(x), float(y), 0.0) for x, y in rng.uniform(-2.9, 2.9, (20000, 2)))
    h.publish(people=crowd, room=None, objects=None, robot=None)
    stamp = h.now()
    h.publish(people=(PERSON,), room=None, objects=None, robot=None, stamp=stamp)
    t0 = time.monotonic()
    from sngnn_ros.msg_adapters import stamp_to_ns

    h.next_map(0, where=lambda m: stamp_to_ns(m.header.stamp) >= stamp)
    assert time.monotonic() - t0 < WAIT
    assert len(h.node.inputs.snapshot(0).people) == 1
    if h.node.stats.dropped_total:  # the crowd was mapped too: capped to the 50 nearest
        assert h.node.stats.dropped_total["people_over_cap"] >= 20000 - 50


def test_a_dead_inference_process_is_reported_and_replaced(make) -> None:
    import signal

    h = make([WORKER_PROCESS])
    h.publish()
    h.next_map()
    pid = h.node._estimation.describe()["pid"]
    assert pid != os.getpid()
    os.kill(pid, signal.SIGKILL)
    n = len(h.maps)
    h.publish(robot=(0.2, 0.0, 0.0))
    h.next_map(n)  # made by a new inference process
    assert h.node._estimation.describe()["pid"] != pid
    assert h.call([(0.0, 0.0, 0.0)]).success


def test_costs_are_capped_below_lethal_unless_asked(make, oracle) -> None:
    close = (Entity(0, 0.3, 0.0, math.pi),)  # a person 0.3 m in front of the robot, facing it
    for max_cost in (50, 100):
        h = make([Parameter("max_cost", value=max_cost)])
        h.publish(people=close)
        grid, cost = occupancy_grid_to_cost(h.next_map())
        core = compute_costmap(oracle, core_scene(close), grid, HeadingPolicy.fixed(0.0))
        expected = core.shaped(1.0, "disturbing")  # the default cost_shape, uncapped
        assert expected.cost.max() > 50, "the scene must have costs above the cap"
        assert cost.max() == min(max_cost, expected.cost.max())
        np.testing.assert_array_equal(cost, expected.capped(max_cost).cost)
        if max_cost == 100:
            np.testing.assert_array_equal(cost, expected.cost)


def test_the_cost_exponent_shapes_the_published_costs(make, oracle) -> None:
    near = (Entity(0, 0.6, 0.0, math.pi),)
    h = make([Parameter("cost_exponent", value=2.0), Parameter("cost_shape", value="power")])
    h.publish(people=near)
    grid, cost = occupancy_grid_to_cost(h.next_map())
    expected = compute_costmap(oracle, core_scene(near), grid, HeadingPolicy.fixed(0.0))
    linear = expected.capped(99).cost
    np.testing.assert_array_equal(cost, expected.shaped(2.0).capped(99).cost)
    mid = (linear > 10) & (linear < 90)
    assert mid.any() and (cost[mid] < linear[mid]).all()  # lower away from the person
    assert cost.max() >= linear.max() - 2  # and as high beside them


def test_a_placeholder_map_comes_before_inputs_and_replaces_a_stale_map(make) -> None:
    h = make([Parameter("frame_id", value="map"), Parameter("max_input_age_s", value=1.0)])
    first = h.next_map(0)  # published at activation, before any input
    grid, cost = occupancy_grid_to_cost(first)
    assert first.header.frame_id == "map" and (cost == 0).all()
    assert (grid.width, grid.height) == (20, 20)
    h.publish()
    live = h.next_map(where=lambda m: (occupancy_grid_to_cost(m)[1] > 0).any())
    n = len(h.maps)
    # the tracker dies: within max_input_age_s + a diagnostics period the map is replaced
    cleared = h.next_map(n)
    g2, c2 = occupancy_grid_to_cost(cleared)
    assert (c2 == 0).all() and (g2.origin_x, g2.origin_y) == (
        occupancy_grid_to_cost(live)[0].origin_x, occupancy_grid_to_cost(live)[0].origin_y)


def test_the_default_adaptive_map_equals_the_cores_adaptive_map(make, oracle) -> None:
    from sngnn_ros.core.adaptive import AdaptiveSettings

    h = make([Parameter("evaluation", value="adaptive"), Parameter("resolution", value=0.05),
              Parameter("adaptive_tolerance", value=2.0), WORKER_PROCESS])
    people = (PERSON, Entity(0, -1.0, 1.0, 0.5))
    h.publish(people=people)
    grid, cost = occupancy_grid_to_cost(h.next_map())
    assert (grid.width, grid.height) == (80, 80)
    kw = {"evaluation": "adaptive", "adaptive": AdaptiveSettings.for_tolerance(2.0)}
    expected = compute_costmap(oracle, core_scene(people), grid, HeadingPolicy.fixed(0.0), **kw)
    assert expected.n_poses is not None and expected.n_poses < expected.inside.sum()
    np.testing.assert_array_equal(cost, published(expected, DEFAULTS).cost)
    exact = compute_costmap(oracle, core_scene(people), grid, HeadingPolicy.fixed(0.0))
    assert np.abs(expected.capped(99).cost - exact.capped(99).cost).max() <= 5  # linear


def test_a_room_with_its_sides_cut_into_pieces_is_scored_as_its_corners(make, oracle) -> None:
    """A room polygon from a map: the 6 m room with each side cut into 40 pieces (160
    points, which the node refused before) gives the 4-corner room's map cell for cell;
    with `room_corners: 0` (the polygon as it is) the network sees 160 short walls and
    the map differs."""
    t = np.arange(40)[:, None] / 40.0
    cut = np.vstack([ROOM[i] + t * (ROOM[(i + 1) % 4] - ROOM[i]) for i in range(4)])
    h = make()
    h.publish(room=cut)
    grid, cost = occupancy_grid_to_cost(h.next_map())
    expected = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.fixed(ROBOT[2]))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    raw = make([Parameter("room_corners", value=0)])
    raw.publish(room=cut)
    _, cost_raw = occupancy_grid_to_cost(raw.next_map())
    assert np.abs(cost_raw.astype(int) - cost.astype(int)).max() >= 2


def test_a_room_from_the_parameters_until_the_topic_gives_one(make, oracle) -> None:
    """No room publisher: `room_polygon` (Nav2's footprint syntax, in global_frame) is the
    room, and the map is the core's for it; a `room` message then replaces it."""
    small = np.array([(-2.5, -2.0), (2.5, -2.0), (2.5, 2.0), (-2.5, 2.0)])
    h = make([Parameter("global_frame", value="map"),
              Parameter("room_polygon", value=json.dumps(small.tolist()))])
    h.publish(room=None)
    grid, cost = occupancy_grid_to_cost(h.next_map(where=lambda m: max(m.data) > 0))
    expected = compute_costmap(oracle, core_scene(room=small), grid,
                               HeadingPolicy.fixed(ROBOT[2]))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    n = len(h.maps)
    h.publish(robot=None, people=None)  # the room topic's 6 m room
    _, cost_topic = occupancy_grid_to_cost(h.next_map(after=n, where=lambda m: not np.array_equal(
        occupancy_grid_to_cost(m)[1], cost)))
    topic = compute_costmap(oracle, core_scene(), grid, HeadingPolicy.fixed(ROBOT[2]))
    assert np.array_equal(cost_topic, published(topic, DEFAULTS).cost)


def test_a_crowd_is_scored_with_each_cells_nearest_people(make, oracle) -> None:
    """40 people from a tracker (no links given: the node infers them) in the 6 m room:
    every cell equals the core's map, each cell scored with its nearest 20 people, so the
    cells beside a person are near-lethal; with `nearest_people: 0` (everyone in one
    graph, as before) the same cells read freer."""
    rng = np.random.default_rng(7)
    xy = rng.uniform(-2.6, 2.6, (40, 2))
    people = tuple(Entity(0, float(x), float(y), float(a))
                   for (x, y), a in zip(xy, rng.uniform(-math.pi, math.pi, 40), strict=True))
    h = make()
    h.publish(people=people)
    grid, cost = occupancy_grid_to_cost(h.next_map())
    expected = compute_costmap(oracle, core_scene(people), grid, HeadingPolicy.fixed(ROBOT[2]))
    assert np.array_equal(cost, published(expected, DEFAULTS).cost)
    beside = [grid.cell_of(p.x + 0.2, p.y) for p in people
              if abs(p.x + 0.2) < 1.9 and abs(p.y) < 1.9]
    assert len(beside) >= 5 and min(int(cost[c]) for c in beside) >= 80
    # compared in the linear cost (the default shape saturates both at the cap)
    everyone = make([Parameter("nearest_people", value=0), Parameter("cost_shape", value="power")])
    everyone.publish(people=people)
    _, cost_all = occupancy_grid_to_cost(everyone.next_map())
    linear = expected.capped(99).cost
    assert np.mean([int(cost_all[c]) for c in beside]) < np.mean([int(linear[c]) for c in beside])
