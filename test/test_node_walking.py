"""The estimator node with walking people (issue 24): the cost goes ahead of a walker.

Real rclpy nodes: the room and the robot pose arrive over DDS, the map and the markers
and /diagnostics are received over DDS. people_msgs and vision_msgs are not on PyPI:
their stand-ins (test/standins.py) are fed to the node's own subscription callbacks.
The walker stands at the origin and walks along +x; "ahead" is 1.4 m in front of them,
"behind" as far behind, each the mean over 4 headings of the published cost.
"""

from __future__ import annotations

import os
import random
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

import standins  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Point, PolygonStamped, PoseStamped  # noqa: E402
from harness import ros_domain, wait_for  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sngnn_ros.msg_adapters import (  # noqa: E402
    occupancy_grid_to_cost,
    room_to_polygon,
    xyyaw_to_pose_stamped,
)
from std_msgs.msg import Empty, Header  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from sngnn_ros.estimator.frames import InMemoryTransformSource  # noqa: E402
from sngnn_ros.ros.node import MAP_QOS, SocialCostmapNode  # noqa: E402

pytestmark = pytest.mark.ros

ROOM = np.array([(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)])
PARAMS = [Parameter("grid_mode", value="fixed"), Parameter("fixed_origin_x", value=-2.5),
          Parameter("fixed_origin_y", value=-2.5), Parameter("grid_width_m", value=5.0),
          Parameter("grid_height_m", value=5.0), Parameter("resolution", value=0.25),
          Parameter("heading_mode", value="mean"), Parameter("n_headings", value=4),
          Parameter("evaluation", value="exact"), Parameter("rate_hz", value=20.0),
          Parameter("max_input_age_s", value=0.0), Parameter("global_frame", value="map"),
          Parameter("markers", value=True), Parameter("inference_process", value=False)]
AHEAD, BEHIND = (1.4, 0.0), (-1.4, 0.0)
WAIT = 20.0


@pytest.fixture(scope="module")
def ros() -> Iterator[Context]:
    dom = ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = Context()
    rclpy.init(context=ctx, domain_id=dom)
    yield ctx
    rclpy.shutdown(context=ctx)


class Rig:
    """An estimator node (people from stand-in callbacks) and a client node, spun in a thread."""

    def __init__(self, ros: Context, params: list[Parameter], monkeypatch: Any) -> None:
        real = SocialCostmapNode.create_subscription

        def create(node: Any, msg_type: Any, topic: str, callback: Any, qos: Any,
                   **kwargs: Any) -> Any:  # a stand-in type gets an Empty subscription
            if getattr(msg_type, "__module__", "") == standins.__name__:
                return real(node, Empty, "standin_" + topic.strip("/").replace("/", "_"),
                            lambda _m: None, qos, **kwargs)
            return real(node, msg_type, topic, callback, qos, **kwargs)

        monkeypatch.setattr(SocialCostmapNode, "create_subscription", create)
        ns = f"/w{os.getpid()}_{random.randint(0, 1 << 30)}"
        src = InMemoryTransformSource()
        self.node = SocialCostmapNode(context=ros, namespace=ns, parameter_overrides=params,
                                      transform_source=src)
        self.client = rclpy.create_node("walking_test_client", namespace=ns, context=ros)
        self.maps: list[OccupancyGrid] = []
        self.markers: list[MarkerArray] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.client.create_subscription(OccupancyGrid, "social_costmap", self.maps.append,
                                        MAP_QOS)
        self.client.create_subscription(MarkerArray, "social_markers", self.markers.append,
                                        MAP_QOS)
        self.client.create_subscription(DiagnosticArray, "/diagnostics",
                                        self.diagnostics.append, 10)
        self.executor = MultiThreadedExecutor(num_threads=3, context=ros)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.executor.shutdown(timeout_sec=10)
        self.node.destroy_node()
        self.client.destroy_node()

    def now(self) -> int:
        return self.client.get_clock().now().nanoseconds

    def scene_over_dds(self) -> None:
        room = self.client.create_publisher(PolygonStamped, "room", 1)
        robot = self.client.create_publisher(PoseStamped, "robot_pose", 1)
        for p in (room, robot):
            wait_for(lambda p=p: p.get_subscription_count() > 0, what="the node's subscriptions")
        room.publish(room_to_polygon(ROOM, "map", self.now()))
        robot.publish(xyyaw_to_pose_stamped(-2.0, -2.0, 0.0, "map", self.now()))

    def cost_after(self, count: int, feed: Callable[[], None]) -> tuple[float, float]:
        """Feed people, then the mean cost over the cells around AHEAD and BEHIND of the
        first map made after them (a map made from the fed people: the node's own count)."""
        done = self.node.stats.maps
        feed()
        msg = wait_for(lambda: self.maps[count:] and self.node.stats.maps > done
                       and self.maps[-1], what="a costmap of the new people")
        # the map of the latest inputs: one may have been in the making when they came, so
        # wait until no new map comes (the inputs no longer change: the node makes none)
        seen, quiet_until = len(self.maps), time.monotonic() + 0.4
        give_up = time.monotonic() + 10.0
        while time.monotonic() < min(quiet_until, give_up):
            time.sleep(0.05)
            if len(self.maps) != seen:
                seen, quiet_until = len(self.maps), time.monotonic() + 0.4
        grid, cost = occupancy_grid_to_cost(self.maps[-1] if self.maps else msg)

        def at(p: tuple[float, float]) -> float:
            cell = grid.cell_of(*p)
            assert cell is not None
            return float(cost[cell])

        return at(AHEAD), at(BEHIND)


def header(stamp_ns: int, frame: str = "map") -> Header:
    return Header(frame_id=frame, stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9))


@pytest.fixture
def rig(ros, monkeypatch) -> Iterator[Callable[..., Rig]]:
    made: list[Rig] = []

    def factory(*extra: Parameter) -> Rig:
        r = Rig(ros, PARAMS + list(extra), monkeypatch)
        made.append(r)
        return r

    yield factory
    for r in made:
        r.close()


def moving_count(r: Rig) -> str | None:
    for arr in reversed(r.diagnostics):
        for st in arr.status:
            if st.name.endswith("costmap"):
                values = {kv.key: kv.value for kv in st.values}
                return values.get("people moving (latest map)")
    return None


def test_people_msgs_walker_costs_ahead_not_behind(rig, monkeypatch) -> None:
    standins.install_people_msgs(monkeypatch)
    # a long track timeout: each phase feeds the walker once, and the map read after it must
    # not be the one the node makes when the track has timed out (1 s by default)
    r = rig(Parameter("people_type", value="people_msgs"),
            Parameter("track_timeout_s", value=30.0))
    r.scene_over_dds()
    cb = r.node._subs.callbacks["/people"]

    def person(vx: float) -> Any:
        return standins.People(header=header(r.now()), people=[standins.Person(
            name="w", position=Point(x=0.0, y=0.0), velocity=Point(x=vx, y=0.0),
            reliability=1.0)])

    # facing +x as given by a slow velocity (heading rule: >= 0.2 m/s), but not moving
    # by the motion rule either: motion_min_speed raised for this first map
    r.node.set_parameters([Parameter("motion_min_speed", value=1.0)])
    still_ahead, still_behind = r.cost_after(len(r.maps), lambda: cb(person(0.3)))
    r.node.set_parameters([Parameter("motion_min_speed", value=0.2)])
    walk_ahead, walk_behind = r.cost_after(len(r.maps), lambda: cb(person(1.25)))
    assert walk_ahead > still_ahead + 20, (still_ahead, walk_ahead)
    assert abs(walk_behind - still_behind) <= 10, (still_behind, walk_behind)
    assert walk_ahead > walk_behind + 20
    # markers: the walker's velocity; diagnostics: one person moving
    arrows = wait_for(lambda: [m for m in r.markers[-1].markers if m.ns == "people_velocity"]
                      if r.markers else None, what="a velocity marker")
    assert len(arrows) == 1 and arrows[0].scale.x == pytest.approx(1.25)
    r.node._publish_diagnostics()
    assert wait_for(lambda: moving_count(r) == "1", what="diagnostics: 1 moving")


def test_detection3d_person_moving_between_messages(rig, monkeypatch) -> None:
    standins.install_vision_msgs(monkeypatch)
    # a long track timeout: the stamps below are t0-based, and on a loaded machine the
    # waits between them can pass the default 1 s, after which the node drops the track
    # (its 1 Hz expiry check stores the people again, without it: an empty list)
    r = rig(Parameter("people_type", value="detection3d"),
            Parameter("track_timeout_s", value=30.0))
    r.scene_over_dds()
    cb = r.node._subs.callbacks["detections"]

    def det(x: float, stamp_ns: int) -> Any:
        hyp = standins.ObjectHypothesisWithPose(
            hypothesis=standins.ObjectHypothesis(class_id="person", score=0.9))
        hyp.pose.pose.position = Point(x=x, y=0.0)
        d = standins.Detection3D(results=[hyp], id="7")
        d.bbox.center.position = Point(x=x, y=0.0)
        return standins.Detection3DArray(header=header(stamp_ns), detections=[d])

    t0 = r.now()
    _, _ = r.cost_after(len(r.maps), lambda: cb(det(-0.6, t0)))  # first sight: no velocity
    assert moving_count(r) in (None, "0")
    ahead, behind = r.cost_after(len(r.maps), lambda: cb(det(0.0, t0 + 500_000_000)))
    assert r.node.inputs.latest("people")[0].vx == pytest.approx(1.2)
    assert ahead > behind + 20, (ahead, behind)
    r.node._publish_diagnostics()
    assert wait_for(lambda: moving_count(r) == "1", what="diagnostics: 1 moving")


@pytest.mark.slow
def test_sngnn_soak_walking_runs_standing_then_walking() -> None:
    """`sngnn soak --walking` end to end: both runs make maps; the ratio is reported (no
    timing asserted). people_msgs from tools/build_people_msgs's prefix, on the paths of the
    soak's processes only (the venv lacks it: the node's own tests check that path)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from harness import people_msgs_prefix

    from sngnn_ros.commands.navigate_ros import overlay_env

    sngnn = Path(sys.executable).parent / "sngnn"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(AMENT_PREFIX_PATH=sys.prefix, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env = overlay_env(people_msgs_prefix(), env)
    proc = subprocess.run(
        [str(sngnn), "soak", "--walking", "--rate", "20", "--duration", "2", "--warmup", "1",
         "--json", "-p", "grid_width_m:=4.0", "-p", "grid_height_m:=4.0",
         "-p", "resolution:=0.2"], env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    for label in ("standing", "walking"):
        assert r[label]["maps"] > 0 and r[label]["published"]["people"] > 10
        assert "people_type:=people_msgs" in r[label]["config"]["param"]
    assert r["latency_p95_ratio"] > 0
