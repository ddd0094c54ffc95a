"""The estimator under simulated time (issue 37), as `ros2 bag play --clock --loop` drives it.

A real rclpy node with ``use_sim_time``; a client node publishes ``/clock`` over DDS
and receives the costmaps and ``/diagnostics`` over DDS. The "bag" is three people
walking at 0.6 m/s in frames 0.1 s apart, fed frame by frame in lock step (clock,
people, robot pose) to the node's own subscription callbacks, for each people type
(people_msgs, hri_msgs and vision_msgs are not on PyPI: their stand-ins, test/standins.py;
ROS4HRI persons are tf frames, here in the node's in-memory transform source).
The maps are compared by their stamps, which come from the bag.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

import standins  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Pose, PoseArray  # noqa: E402
from harness import wait_for  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sngnn_ros.msg_adapters import (  # noqa: E402
    occupancy_grid_to_cost,
    room_to_polygon,
    xyyaw_to_pose_stamped,
    yaw_to_quaternion,
)
from test_node_walking import ROOM, Rig, header, ros  # noqa: E402, F401  (ros: a fixture)

from sngnn_ros.estimator.frames import Transform2D  # noqa: E402

pytestmark = pytest.mark.ros

SEC = 10**9
T0 = 1_700_000_000 * SEC  # the bag's first stamp (2023)
DT = SEC // 10  # 10 Hz frames
FRAMES = 16
WALKERS = ((-1.8, -0.9), (-1.4, 0.0), (-2.0, 0.9))  # start (x, y) [m], walking along +x
SPEED = 0.6  # [m/s]
MAX_AGE_S = 2.0
OK, WARN, ERROR = (bytes([n]) for n in range(3))  # DiagnosticStatus levels (a byte)
PARAMS = [Parameter("use_sim_time", value=True), Parameter("grid_mode", value="fixed"),
          Parameter("fixed_origin_x", value=-2.5), Parameter("fixed_origin_y", value=-2.5),
          Parameter("grid_width_m", value=5.0), Parameter("grid_height_m", value=5.0),
          Parameter("resolution", value=0.25), Parameter("heading_mode", value="mean"),
          Parameter("n_headings", value=4), Parameter("evaluation", value="exact"),
          Parameter("rate_hz", value=20.0), Parameter("max_input_age_s", value=MAX_AGE_S),
          Parameter("global_frame", value="map"), Parameter("inference_process", value=False)]
TOPICS = {"pose_array": "people", "people_msgs": "/people", "detection3d": "detections",
          "hri": "/humans/persons/tracked"}
INSTALL = {"people_msgs": standins.install_people_msgs, "hri": standins.install_hri_msgs,
           "detection3d": standins.install_vision_msgs}


def stamp_of(msg: Any) -> int:
    return msg.header.stamp.sec * SEC + msg.header.stamp.nanosec


def positions(t_ns: int) -> list[tuple[float, float]]:
    """Where the walkers are at `t_ns`: back at their start every 2.5 s (in the room)."""
    s = ((t_ns - T0) % (25 * DT)) * 1e-9
    return [(x + SPEED * s, y) for x, y in WALKERS]


def people_message(kind: str, t_ns: int, rig: Rig) -> Any:
    """The people of the bag at `t_ns`, as a tracker of `kind` publishes them."""
    pts = positions(t_ns)
    if kind == "pose_array":
        return PoseArray(header=header(t_ns), poses=[
            Pose(position=Point(x=x, y=y), orientation=yaw_to_quaternion(0.0)) for x, y in pts])
    if kind == "people_msgs":
        return standins.People(header=header(t_ns), people=[standins.Person(
            name=f"p{i}", position=Point(x=x, y=y), velocity=Point(x=SPEED, y=0.0),
            reliability=1.0) for i, (x, y) in enumerate(pts)])
    if kind == "detection3d":
        dets = []
        for i, (x, y) in enumerate(pts):
            hyp = standins.ObjectHypothesisWithPose(
                hypothesis=standins.ObjectHypothesis(class_id="person", score=0.9))
            hyp.pose.pose.position = Point(x=x, y=y)
            d = standins.Detection3D(results=[hyp], id=f"p{i}")
            d.bbox.center.position = Point(x=x, y=y)
            dets.append(d)
        return standins.Detection3DArray(header=header(t_ns), detections=dets)
    for i, (x, y) in enumerate(pts):  # hri: each person a tf frame, then the ids
        rig.source.set_transform("map", f"person_p{i}", Transform2D(x, y, 0.0), stamp_ns=t_ns)
    return standins.IdsList(header=header(t_ns, ""), ids=[f"p{i}" for i in range(len(pts))])


class SimRig:
    """A `Rig` on simulated time: the client publishes /clock; frames are fed in lock step."""

    def __init__(self, rig: Rig, kind: str, sim_time: bool) -> None:
        self.rig, self.kind, self.node = rig, kind, rig.node
        self.clock_pub = rig.client.create_publisher(Clock, "/clock", 10)
        if sim_time:
            wait_for(lambda: self.clock_pub.get_subscription_count() > 0,
                     what="the node's /clock subscription")
        self.cb = self.node._subs.callbacks

    def set_clock(self, t_ns: int) -> None:
        msg = Clock(clock=Time(sec=t_ns // SEC, nanosec=t_ns % SEC))
        self.clock_pub.publish(msg)
        wait_for(lambda: self.node.get_clock().now().nanoseconds == t_ns
                 or self.clock_pub.publish(msg), what=f"the node's clock at {t_ns}")

    def advance(self, t_ns: int) -> None:
        """The clock to `t_ns` in the steps a bag's /clock takes (never a jump)."""
        now = self.node.get_clock().now().nanoseconds
        for t in range(now + DT, t_ns, DT):
            self.set_clock(t)
        self.set_clock(t_ns)

    def frame(self, t_ns: int, robot: bool = True) -> None:
        """The bag's messages at `t_ns`: the clock, the people, the robot pose."""
        self.set_clock(t_ns)
        self.cb[TOPICS[self.kind]](people_message(self.kind, t_ns, self.rig))
        if robot:
            self.cb["robot_pose"](xyyaw_to_pose_stamped(-2.0, -2.0, 0.0, "map", t_ns))

    def play(self) -> dict[int, np.ndarray]:
        """One pass of the bag: the last map of each frame's stamp."""
        start, out = len(self.rig.maps), {}
        for k in range(FRAMES):
            t = T0 + k * DT
            self.frame(t)
            wait_for(lambda t=t: any(stamp_of(m) == t for m in self.rig.maps[start:]),
                     what=f"the map of frame {k}")
        time.sleep(0.2)  # a second map of the last frame (the robot's) may still come
        for m in self.rig.maps[start:]:
            out[stamp_of(m)] = occupancy_grid_to_cost(m)[1].astype(np.float64)
        return out

    def status(self, name: str) -> Any:
        """The node's latest `name` status, published now and received over DDS."""
        n = len(self.rig.diagnostics)
        self.node._publish_diagnostics()
        arr = wait_for(lambda: next((a for a in self.rig.diagnostics[n:] if any(
            s.name.endswith(": " + name) for s in a.status)), None), what="diagnostics")
        return next(s for s in arr.status if s.name.endswith(": " + name))


@pytest.fixture
def sim(ros, monkeypatch) -> Iterator[Callable[..., SimRig]]:  # noqa: F811
    made: list[Rig] = []

    def factory(kind: str, *extra: Parameter) -> SimRig:
        if kind in INSTALL:
            INSTALL[kind](monkeypatch)
        params = {p.name: p for p in PARAMS + [Parameter("people_type", value=kind), *extra]}
        r = Rig(ros, list(params.values()), monkeypatch)
        r.source = r.node.transformer.source
        made.append(r)
        sim = SimRig(r, kind, params["use_sim_time"].value)
        if params["use_sim_time"].value:
            sim.set_clock(T0 - DT)
        sim.cb["room"](room_to_polygon(ROOM, "map", T0 - DT))
        return sim

    yield factory
    for r in made:
        r.close()


KINDS = ["pose_array", "people_msgs", "detection3d", "hri"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_looping_bag_gives_the_first_pass_maps_again(sim, kind: str) -> None:
    """Twice back to the start: every map equals the first pass's map of its stamp (within
    1 cost unit on average); before, tracked people froze where the first pass ended."""
    s = sim(kind)
    first = s.play()
    assert set(first) >= {T0 + k * DT for k in range(FRAMES)}
    moved = np.abs(first[T0] - first[T0 + (FRAMES - 1) * DT]).mean()
    assert moved > 5, moved  # the walk changes the map: a frozen scene would show
    for loop in (1, 2):
        n_maps = len(s.rig.maps)
        s.set_clock(T0)  # back to the bag's start
        again = s.play()
        for t, cost in first.items():
            if t >= T0:
                diff = np.abs(again[t] - cost).mean()
                assert diff <= 1.0, (loop, (t - T0) / DT, diff)
        assert all(stamp_of(m) >= T0 for m in s.rig.maps[n_maps:])  # none of the pass before
        assert s.node.clock_jumps.back == loop
        clock = s.status("clock")
        assert clock.level == WARN and "jumped back by 1.50 s" in clock.message
        assert "cleared" in clock.message


@pytest.mark.parametrize("kind", KINDS)
def test_pause_and_jump_ahead_publish_no_empty_map_early(sim, kind: str) -> None:
    """A paused clock ages nothing (inputs stay OK); a jump ahead is given max_input_age_s
    for the new time's inputs before the map is replaced by one with no social cost."""
    s = sim(kind)
    first = s.play()
    last = T0 + (FRAMES - 1) * DT
    assert first[last].max() > 50
    n_maps = len(s.rig.maps)
    time.sleep(MAX_AGE_S + 0.5)  # paused: wall time passes, the clock does not
    inputs = s.status("inputs")
    assert inputs.level == OK and inputs.message == "receiving", inputs.message
    assert s.status("costmap").level == OK
    assert len(s.rig.maps) == n_maps  # nothing new, no placeholder
    # a jump ahead by 30 s: the old inputs are stale now, but the new ones are on their way
    ahead = last + 30 * SEC
    s.set_clock(ahead)
    s.node._publish_diagnostics()
    s.advance(ahead + int(0.5 * MAX_AGE_S * SEC))
    s.node._publish_diagnostics()
    time.sleep(0.3)
    assert len(s.rig.maps) == n_maps, "a map before the new time's inputs had time to come"
    clock = s.status("clock")
    assert clock.level == WARN and "jumped ahead by 30.00 s" in clock.message
    # the new time's inputs: a map with its people
    t_new = ahead + int(0.6 * MAX_AGE_S * SEC)
    s.advance(t_new)
    s.frame(t_new)
    new = wait_for(lambda: next((m for m in s.rig.maps[n_maps:] if stamp_of(m) == t_new), None),
                   what="the map of the new time")
    assert max(new.data) > 50
    # nothing more comes: once stale past the settling time, the map is emptied, as always
    n_maps = len(s.rig.maps)
    s.advance(t_new + int((MAX_AGE_S + 0.5) * SEC))
    s.node._publish_diagnostics()
    blank = wait_for(lambda: s.rig.maps[n_maps:] and s.rig.maps[-1], what="the stale placeholder")
    assert max(blank.data) == 0 and stamp_of(blank) > t_new + MAX_AGE_S * SEC


def test_activation_before_the_first_clock_publishes_no_map_stamped_zero(sim) -> None:
    """Under sim time the clock reads 0 until /clock: the activation's map waits for it."""
    s = sim("pose_array")  # set_clock(T0 - DT) after activation: the placeholder comes then
    m = wait_for(lambda: s.rig.maps and s.rig.maps[0], what="the activation's placeholder")
    assert stamp_of(m) == T0 - DT and max(m.data) == 0
    s.play()
    assert all(stamp_of(m) > 0 for m in s.rig.maps)


@pytest.mark.parametrize("kind", KINDS)
def test_bag_stamps_on_the_wall_clock_are_refused_and_the_diagnostics_say_why(
        sim, kind: str) -> None:
    """Without use_sim_time, a bag's stamps are 3 years old: rejected, never 'never received'."""
    s = sim(kind, Parameter("use_sim_time", value=False),
            Parameter("heading_mode", value="robot"))  # the robot pose is needed too
    for k in range(3):
        t = T0 + k * DT
        s.cb[TOPICS[kind]](people_message(kind, t, s.rig))
        s.cb["robot_pose"](xyyaw_to_pose_stamped(-2.0, -2.0, 0.0, "map", t))
    years = (s.node.get_clock().now().nanoseconds - T0) / SEC / (365.25 * 86400)
    inputs = s.status("inputs")
    assert inputs.level == WARN and inputs.message.startswith("rejected: ")
    assert "never received" not in inputs.message
    assert f"people is stale by {years:.0f} years" in inputs.message
    assert f"robot_pose is stale by {years:.0f} years" in inputs.message
    assert inputs.message.count("is use_sim_time set?") == 2
    values = {kv.key: kv.value for kv in inputs.values}
    assert values["people age [s]"] == "rejected"
    costmap = s.status("costmap")
    assert costmap.level == ERROR and "every message refused" in costmap.message
    assert "is use_sim_time set?" in costmap.message
    assert not [m for m in s.rig.maps if max(m.data) > 0]


def test_a_message_of_the_pass_before_after_the_jump_back_does_not_freeze_the_tracks(
        sim) -> None:
    """A tracked message stamped ahead of the clock (the pass before, still in a queue when
    the clock jumped back) is refused: in a tracker it would hold every track until the
    clock caught up with it."""
    s = sim("detection3d")
    first = s.play()
    s.set_clock(T0)
    late = T0 + int((MAX_AGE_S + 1.0) * SEC)  # a longer bag's last frame
    s.cb["detections"](people_message("detection3d", late, s.rig))
    assert s.node.rejected[("people", "future")] == 1
    again = s.play()
    assert all(np.abs(again[t] - first[t]).mean() <= 1.0 for t in first if t >= T0)
    end = positions(T0 + (FRAMES - 1) * DT)
    assert math.isclose(s.node.inputs.latest("people")[0].x, end[0][0])
