"""`sngnn bag` against the node itself (issue 46): the same bag played into the estimator
over DDS with ``use_sim_time`` gives the same maps, matched by stamp.

The bag (test_bag.py's: a fixture scene's people walking, their room, the robot on
``/tf``) is played as ``ros2 bag play --clock`` would, in lock step and at its own
pace: for every message in receive order a client node publishes ``/clock`` at
its receive time, waits until the node's clock reads it, then publishes the
message over DDS and waits until the node has taken it (never faster than the
node follows). ``/tf`` and ``/tf_static`` go into the node's in-memory transform
source instead, as a tf2 listener fills its buffer (tf2_msgs and tf2_ros are not
on PyPI). The node is the installed package's, in this process; its maps come
back over DDS. At ``rate_hz`` 100 both make a map of (nearly) every state of the
inputs, whatever the timing of the node's wall-clock rate limit, so that many
stamps are common to both.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PolygonStamped, PoseArray  # noqa: E402
from harness import wait_for  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sngnn_ros.msg_adapters import occupancy_grid_to_cost  # noqa: E402
from sngnn_ros.msg_adapters.transforms import transform_stamped_to_2d  # noqa: E402
from test_bag import FIXTURE, costmaps  # noqa: E402
from test_node_walking import ros  # noqa: E402, F401  (a fixture)

from sngnn_ros.cli import main  # noqa: E402
from sngnn_ros.core.scene import read_socnav1  # noqa: E402
from sngnn_ros.estimator.frames import InMemoryTransformSource  # noqa: E402
from sngnn_ros.offline.bag.synth import Recording, write_bag  # noqa: E402
from sngnn_ros.offline.bag.types import bag_typestore  # noqa: E402
from sngnn_ros.ros.node import MAP_QOS, SocialCostmapNode  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEC = 10**9
PARAMS = {"global_frame": "map", "robot_pose_source": "tf", "grid_mode": "robot",
          "grid_width_m": 4.0,
          "grid_height_m": 4.0, "resolution": 0.2, "rate_hz": 100.0, "markers": False}
INPUTS = {"/people": PoseArray, "/room": PolygonStamped}  # over DDS


class Player:
    """The client node and the estimator, spun in a thread (see the module doc)."""

    def __init__(self, ctx) -> None:
        self.tf = InMemoryTransformSource()
        self.store = bag_typestore()
        params = [Parameter(k, value=v) for k, v in PARAMS.items()] + [
            Parameter("use_sim_time", value=True), Parameter("inference_process", value=False)]
        self.node = SocialCostmapNode(context=ctx, parameter_overrides=params,
                                      transform_source=self.tf)
        self.client = rclpy.create_node("bag_player", context=ctx)
        self.maps: list[OccupancyGrid] = []
        self.client.create_subscription(OccupancyGrid, "social_costmap", self.maps.append,
                                        MAP_QOS)
        self.clock = self.client.create_publisher(Clock, "/clock", 10)
        self.pubs = {t: self.client.create_publisher(m, t.lstrip("/"), 10)
                     for t, m in INPUTS.items()}
        self.executor = MultiThreadedExecutor(num_threads=3, context=ctx)
        for n in (self.node, self.client):
            self.executor.add_node(n)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        for p in (self.clock, *self.pubs.values()):
            wait_for(lambda p=p: p.get_subscription_count() > 0, what="the node's subscriptions")

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=10)
        self.executor.shutdown(timeout_sec=10)
        self.node.destroy_node()
        self.client.destroy_node()

    def set_clock(self, t_ns: int) -> None:
        msg = Clock(clock=Time(sec=t_ns // SEC, nanosec=t_ns % SEC))
        self.clock.publish(msg)
        wait_for(lambda: self.node.get_clock().now().nanoseconds == t_ns
                 or self.clock.publish(msg), what=f"the node's clock at {t_ns}")

    def taken(self) -> int:
        tally = self.node._subs.counts()
        return sum(tally.accepted.values()) + sum(tally.rejected.values())

    def play(self, bag: Path) -> None:
        """Every message of `bag` at its receive time, never faster than real time: the
        clock at the bag's start first, then each time's messages and the clock at it (a
        player's /clock passes a message's time after the message)."""
        with Reader(bag) as reader:
            rows = [(t, conn.topic, conn.msgtype, bytes(raw))
                    for conn, t, raw in reader.messages()]
        start, wall0 = rows[0][0], time.monotonic()
        self.set_clock(start)
        for k, (t, topic, msgtype, raw) in enumerate(rows):
            time.sleep(max(0.0, (t - start) * 1e-9 - (time.monotonic() - wall0)))
            self.deliver(topic, msgtype, raw)
            if k + 1 == len(rows) or rows[k + 1][0] != t:
                self.set_clock(t)
        time.sleep(0.5)  # the map of the last inputs

    def deliver(self, topic: str, msgtype: str, raw: bytes) -> None:
        if topic in ("/tf", "/tf_static"):
            for tr in self.store.deserialize_cdr(raw, msgtype).transforms:
                self.tf.set_transform(tr.header.frame_id, tr.child_frame_id,
                                      transform_stamped_to_2d(tr), static=topic == "/tf_static")
        elif topic in self.pubs:
            n = self.taken()
            self.pubs[topic].publish(deserialize_message(raw, INPUTS[topic]))
            wait_for(lambda: self.taken() > n, what=f"the node taking {topic}")


def test_the_bag_tool_makes_the_maps_the_node_publishes(ros, tmp_path):  # noqa: F811
    scene = next(s.scene for s in read_socnav1(FIXTURE) if len(s.scene.humans) >= 3)
    bag = write_bag(tmp_path / "bag", Recording.of_scene(scene, duration_s=3.0), "mcap")
    out = tmp_path / "out.mcap"
    flags = [a for k, v in PARAMS.items() for a in ("-p", f"{k}:={v}".replace("True", "true")
                                                     .replace("False", "false"))]
    assert main(["bag", str(bag), "-o", str(out), *flags, "--jobs", "1", "--quiet"]) == 0
    offline = {stamp: grid.astype(np.float64) for stamp, grid in costmaps(out)}

    player = Player(ros)
    try:
        player.play(bag)
        online: dict[int, np.ndarray] = {}
        for m in player.maps:
            grid, cost = occupancy_grid_to_cost(m)
            online[m.header.stamp.sec * SEC + m.header.stamp.nanosec] = cost.astype(np.float64)
    finally:
        player.close()
    both = sorted(set(offline) & set(online))
    assert len(both) >= 20, (len(offline), len(online), len(both))
    diffs = [np.abs(offline[t] - online[t]).mean() for t in both
             if offline[t].shape == online[t].shape]
    assert len(diffs) == len(both)
    assert np.mean(diffs) <= 1.0, (len(both), np.mean(diffs), max(diffs))
    assert max(g.max() for g in online.values()) > 30  # people cost: not empty maps
