"""`sngnn soak`: the estimator under sustained input load, measured from outside.

Three processes, so that none of the load generator's work is charged to the
node and none of the node's to the measurement:

- the **estimator** under test: the installed `estimator` executable started
  with the given parameters (or an already running one, ``--attach``);
- a **publisher** (its own process): the room and two objects latched
  (RELIABLE + TRANSIENT_LOCAL), then ``--people`` people walking in a 12 m
  room on ``people`` and the robot's pose on ``robot_pose``, each at its rate,
  stamped with the time of publication; optionally one oversized ``people``
  message (``--burst N``) halfway through;
- this **observer**: receives `social_costmap`, calls `get_compliance` with
  one pose at ``--service-hz`` and reads the CPU time and RSS of the
  estimator and its inference process from /proc.

Reported over the measured window (after ``--warmup``): maps per second,
input-to-costmap latency (observer clock at receipt minus the map's
``header.stamp``, which is the stamp of the newest input it was made from)
p50/p95/p99/max, service round-trip p50/p95, the estimator's CPU (% of one
core) and its RSS at the start and end of the window. ``--idle`` publishes
nothing (the cost of an idle node). With ``--burst``: the time from the first
normal message after the oversized one to the first map made from it. With
``--still`` nobody moves (the inputs are still stamped and sent at ``--rate``):
the steadiness, the share of maps whose cells equal the previous map's, must
be 100 % (issue #25).

All processes use one ROS domain: a random one in 0..101 unless --attach
(then the environment's), with discovery limited to localhost, and, unless
--attach, a namespace of their own (``/sngnn_soak_<pid>``): a domain drawn
at random can be one that other ROS nodes on the machine use (the test
suite's workers, another soak), and the soak must not see their people or
maps, nor they its.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import hashlib
import json
import math
import multiprocessing as mp
import os
import random
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .spinning import spin_in_thread

ROOM_HALF = 6.0  # the room is a 12 m x 12 m square centred on the origin [m]
BURST_AT = 0.5  # the burst is sent this far into the measured window
RSS_SAMPLE_S = 30.0  # the estimator's RSS per process is sampled this often in the window [s]


@dataclass
class SoakResult:
    """What one soak run measured (times in ms, CPU in % of one core, memory in MiB)."""

    config: dict[str, Any]
    window_s: float
    maps: int
    maps_per_s: float
    latency_ms: dict[str, float] = field(default_factory=dict)  # p50, p95, p99, max
    service_calls: int = 0
    service_failed: int = 0
    service_ms: dict[str, float] = field(default_factory=dict)  # p50, p95, max
    service_errors: dict[str, int] = field(default_factory=dict)  # message -> count
    cpu_percent: float = math.nan
    cpu_percent_node: float = math.nan  # the node process alone
    cpu_percent_inference: float = math.nan  # its inference process
    rss_start_mib: float = math.nan
    rss_end_mib: float = math.nan
    rss_peak_mib: float = math.nan  # sum of the processes' peaks (VmHWM) at the end
    # RSS [MiB] of (node, inference process) every RSS_SAMPLE_S of the window: [t s, node, inf]
    rss_trace: list[list[float]] = field(default_factory=list)
    rss_growth_mib: dict[str, float] = field(default_factory=dict)  # highest minus first
    steady_percent: float | None = None  # --still: maps equal to the previous one [%]
    big_request_ms: float | None = None
    big_request_result: str | None = None
    published: dict[str, int] = field(default_factory=dict)
    burst_recovery_ms: float | None = None


# ------------------------------------------------------------------ /proc
def _tree(pid: int) -> list[int]:
    """`pid` and its descendants (the estimator and its inference process)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo.extend(int(c) for c in f.read().split())
        except OSError:
            continue
    return out


def _cpu_split(pid: int) -> tuple[float, float]:
    """CPU time [s] used so far by `pid` itself and by its descendants (the inference process)."""
    own = children = 0.0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        t = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        if p == pid:
            own += t
        else:
            children += t
    return own, children


def _rss_mib(pid: int, field: str = "VmRSS") -> float:
    """Resident memory [MiB] of `pid` and its descendants (`field` VmHWM: their peaks)."""
    return sum(_rss_split(pid, field))


def _rss_split(pid: int, field: str = "VmRSS") -> tuple[float, float]:
    """Resident memory [MiB] of `pid` itself and of its descendants (the inference process)."""
    own = children = 0.0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/status") as f:
                mib = next((int(line.split()[1]) / 1024.0 for line in f
                            if line.startswith(field + ":")), 0.0)
        except OSError:
            continue
        if p == pid:
            own += mib
        else:
            children += mib
    return own, children


def steadiness(digests: Sequence[bytes]) -> float:
    """Share [%] of maps equal to the one before (of an unchanged scene: must be 100)."""
    pairs = list(zip(digests, digests[1:], strict=False))
    return 100.0 * sum(a == b for a, b in pairs) / len(pairs) if pairs else math.nan


def _percentiles(values: Sequence[float], qs: Sequence[int]) -> dict[str, float]:
    if not values:
        return {f"p{q}": math.nan for q in qs} | {"max": math.nan}
    a = np.asarray(values, dtype=np.float64)
    out = {f"p{q}": float(np.percentile(a, q)) for q in qs}
    out["max"] = float(a.max())
    return out


# ------------------------------------------------------------- publisher
@dataclass(frozen=True)
class PublisherPlan:
    people: int
    people_hz: float
    robot_hz: float
    frame: str
    seconds: float  # publish for this long, then exit
    burst_people: int = 0
    burst_after_s: float = 0.0  # from the publisher's start
    seed: int = 0
    objects: int = 2
    room_vertices: int = 4  # the room is a square, or a regular polygon of this many corners
    still: bool = False  # nobody moves (the robot neither): the same scene, freshly stamped
    # --walking (issue 24): people as people_msgs/People (named tracks with velocities),
    # walking (`moving`) or standing still where they start (velocity 0)
    people_msgs: bool = False
    moving: bool = True
    namespace: str = ""  # of the publisher's topics ('': the root, as for --attach)


def room_polygon(vertices: int = 4) -> np.ndarray:
    """The soak room: a 12 m square, or a regular polygon of `vertices` corners around it."""
    h = ROOM_HALF
    if vertices == 4:
        return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    t = np.linspace(0.0, 2 * math.pi, vertices, endpoint=False)
    return np.column_stack([h * math.sqrt(2) * np.cos(t), h * math.sqrt(2) * np.sin(t)])


def object_poses(n: int, seed: int) -> list[tuple[float, float, float]]:
    """(x, y, yaw) of the soak's n objects: two fixed ones, then random (from `seed`)."""
    fixed = [(-4.0, 4.0, 0.0), (4.0, -4.0, math.pi)]
    extra = [tuple(p) for p in walkers(max(0, n - 2), seed + 2)[:, :3].tolist()]
    return (fixed + extra)[:n]


def robot_pose(t: float) -> tuple[float, float, float]:
    """The robot t seconds into the soak: a slow circle of 1 m radius, facing along it."""
    a = 0.2 * t
    return math.cos(a), math.sin(a), a + math.pi / 2


def walkers(n: int, seed: int) -> np.ndarray:
    """(n, 5): x, y, heading, speed [m/s], turn rate [rad/s] of n walkers."""
    rng = np.random.default_rng(seed)
    w = np.empty((n, 5))
    w[:, 0:2] = rng.uniform(-ROOM_HALF + 1, ROOM_HALF - 1, (n, 2))
    w[:, 2] = rng.uniform(-math.pi, math.pi, n)
    w[:, 3] = rng.uniform(0.3, 1.2, n)
    w[:, 4] = rng.uniform(-0.5, 0.5, n)
    return w


def step(w: np.ndarray, dt: float) -> None:
    w[:, 2] += w[:, 4] * dt
    w[:, 0] += w[:, 3] * np.cos(w[:, 2]) * dt
    w[:, 1] += w[:, 3] * np.sin(w[:, 2]) * dt
    lim = ROOM_HALF - 0.5
    for axis, flip in ((0, math.pi), (1, 0.0)):
        out = np.abs(w[:, axis]) > lim
        w[out, axis] = np.clip(w[out, axis], -lim, lim)
        w[out, 2] = flip - w[out, 2]  # bounce off the wall


def publisher_main(plan: PublisherPlan, counts: Any, started: Any, burst_stamp: Any,
                   stop: Any) -> None:
    """The load generator (runs in its own process; see the module docstring): counts[0],
    counts[1] the people and robot_pose messages sent, burst_stamp the stamp [ns] of the
    normal message sent right after the burst, until `stop` is set or plan.seconds pass."""
    import rclpy

    rclpy.init(args=[])  # not sys.argv: the soak's own options are no ROS arguments
    node = rclpy.create_node("sngnn_soak_publisher", namespace=plan.namespace or None)
    publisher = _Publisher(node, plan)
    started.set()
    try:
        publisher.run(counts, burst_stamp, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class _Publisher:
    """The load generator's topics: the room and the objects latched (stamp 0) at once, then
    people and the robot's pose, each at its rate, stamped with the time of publication."""

    def __init__(self, node: Any, plan: PublisherPlan) -> None:
        from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped

        from sngnn_ros.msg_adapters import make_header, room_to_polygon

        from .qos import LATCHED_QOS, STREAM_QOS

        self.plan, self.clock = plan, node.get_clock()
        room_pub = node.create_publisher(PolygonStamped, "room", LATCHED_QOS)
        objects_pub = node.create_publisher(PoseArray, "objects", LATCHED_QOS)
        self.people_pub = (None if plan.people_msgs  # --walking: people_msgs/People on "people"
                           else node.create_publisher(PoseArray, "people", STREAM_QOS))
        self.robot_pub = node.create_publisher(PoseStamped, "robot_pose", STREAM_QOS)
        # static map data: stamp 0 ("never ages", docs/node.md), as a latched map would be
        room_pub.publish(room_to_polygon(room_polygon(plan.room_vertices), plan.frame, 0))
        objects = PoseArray(header=make_header(plan.frame, 0))
        objects.poses = _poses(object_poses(plan.objects, plan.seed))
        objects_pub.publish(objects)
        self.people = walkers(plan.people, plan.seed)
        if not plan.moving:
            self.people[:, 3:5] = 0.0  # standing where they start, facing as they would walk
        self.tracked = _people_msgs_publisher(node, STREAM_QOS) if plan.people_msgs else None
        self.burst = walkers(plan.burst_people, plan.seed + 1) if plan.burst_people else None

    def run(self, counts: Any, burst_stamp: Any, stop: Any) -> None:
        """Publish each stream at its rate until `stop` is set or plan.seconds have passed."""
        plan = self.plan
        t0 = time.monotonic()
        periods = {"people": 1.0 / plan.people_hz if plan.people_hz > 0 else math.inf,
                   "robot": 1.0 / plan.robot_hz if plan.robot_hz > 0 else math.inf}
        due = {k: t0 for k in periods}
        self._last_step = t0
        while (now := time.monotonic()) - t0 <= plan.seconds and not stop.is_set():
            if due["people"] <= now:
                self._send_people(now, now - t0 >= plan.burst_after_s, burst_stamp)
                counts[0] += 1
                due["people"] += periods["people"]
            if due["robot"] <= now:
                pose = robot_pose(0.0 if plan.still else now - t0)
                self.robot_pub.publish(self._robot_message(pose))
                counts[1] += 1
                due["robot"] += periods["robot"]
            for k in due:  # never try to catch up a backlog: keep the rate, skip the slots
                if due[k] < now - periods[k]:
                    due[k] = now
            nxt = min(due.values())
            if math.isfinite(nxt):
                time.sleep(max(0.0, nxt - time.monotonic()))
            else:
                time.sleep(0.05)

    def _send_people(self, now: float, burst_due: bool, burst_stamp: Any) -> None:
        """The people, moved on since the last message (unless --still); the burst first when
        it is due (PoseArray people only)."""
        from geometry_msgs.msg import PoseArray

        from sngnn_ros.msg_adapters import make_header

        if not self.plan.still:
            step(self.people, now - self._last_step)
        self._last_step = now
        frame = self.plan.frame
        if self.tracked is not None:
            publisher, message = self.tracked
            publisher.publish(message(self.people, frame, self.clock.now().nanoseconds))
            return
        msg = PoseArray(header=make_header(frame, self.clock.now().nanoseconds))
        msg.poses = _poses(self.people)
        if self.burst is not None and burst_due:
            big = PoseArray(header=msg.header)
            big.poses = _poses(self.burst)
            self.people_pub.publish(big)
            self.burst = None
            time.sleep(0.005)  # let the oversized one arrive first
            msg.header = make_header(frame, self.clock.now().nanoseconds)
            burst_stamp.value = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        self.people_pub.publish(msg)

    def _robot_message(self, pose: tuple[float, float, float]) -> Any:
        from sngnn_ros.msg_adapters import xyyaw_to_pose_stamped

        return xyyaw_to_pose_stamped(*pose, self.plan.frame, self.clock.now().nanoseconds)


def _people_msgs_publisher(node: Any, qos: Any) -> tuple[Any, Any]:
    """A people_msgs/People publisher on ``people`` and a function walkers -> message (each
    walker a named track with its velocity [m/s], no orientation)."""
    from sngnn_ros.msg_adapters.people import people_message_maker

    # people_msgs is optional (not on PyPI): imported as the node imports it, by name
    People, make = people_message_maker("sngnn soak --walking")  # noqa: N806 (a class)

    def message(w: np.ndarray, frame: str, stamp_ns: int) -> Any:
        rows = [(x, y, v * math.cos(yaw), v * math.sin(yaw)) for x, y, yaw, v in w[:, :4]]
        return make([f"p{i}" for i in range(len(rows))], rows, frame, stamp_ns)

    return node.create_publisher(People, "people", qos), message


def _poses(rows: Any) -> list[Any]:
    """geometry_msgs/Pose of each (x, y, yaw, ...) of `rows` (walkers, object poses)."""
    from geometry_msgs.msg import Point, Pose

    from sngnn_ros.msg_adapters.geometry import yaw_to_quaternion

    return [Pose(position=Point(x=float(x), y=float(y), z=0.0),
                 orientation=yaw_to_quaternion(float(yaw))) for x, y, yaw, *_ in rows]


# -------------------------------------------------------------- observer
class _Observer:
    """Subscribes to the costmap and calls the service; runs its own executor thread."""

    def __init__(self, service_hz: float, namespace: str = "") -> None:
        import rclpy
        from nav_msgs.msg import OccupancyGrid
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from sngnn_interfaces.srv import GetCompliance

        self._rclpy = rclpy
        self.node = rclpy.create_node("sngnn_soak_observer", namespace=namespace or None)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.maps: list[tuple[float, int, int]] = []  # (monotonic s, stamp ns, wall ns) per map
        self.latencies: list[tuple[float, float]] = []  # (monotonic s, latency ms)
        self.digests: list[tuple[float, bytes]] = []  # (monotonic s, digest of the cells)
        self._lock = threading.Lock()
        self.node.create_subscription(OccupancyGrid, "social_costmap", self._on_map, qos)
        self.client = self.node.create_client(GetCompliance, "get_compliance")
        self._request_type = GetCompliance.Request
        self.service: list[tuple[float, float, bool]] = []  # (sent monotonic, ms, success)
        self.service_errors: Counter[str] = Counter()  # message of each failed call
        self.service_hz = service_hz
        self.executor = spin_in_thread(self.node)

    def _on_map(self, msg: Any) -> None:
        now_ns = time.time_ns()
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        t = time.monotonic()
        digest = hashlib.blake2b(msg.data.tobytes() if hasattr(msg.data, "tobytes")
                                 else bytes(msg.data), digest_size=16).digest()
        with self._lock:
            self.digests.append((t, digest))
            self.maps.append((t, stamp, now_ns))
            self.latencies.append((t, (now_ns - stamp) * 1e-6))

    def call_service(self, frame: str) -> None:
        """Send one single-pose request; its round trip is recorded when it completes."""
        from geometry_msgs.msg import PoseStamped

        req = self._request_type()
        p = PoseStamped()
        p.header.frame_id = frame
        p.pose.position.x, p.pose.position.y = 1.0, 0.5
        p.pose.orientation.w = 1.0
        req.poses = [p]
        sent = time.monotonic()
        fut = self.client.call_async(req)

        def done(f: Any) -> None:
            ms = (time.monotonic() - sent) * 1e3
            res = f.result()
            ok = res is not None and bool(res.success)
            with self._lock:
                self.service.append((sent, ms, ok))
                if not ok:
                    self.service_errors[res.message if res is not None else "no response"] += 1

        fut.add_done_callback(done)

    def call_big(self, frame: str, n: int, timeout_s: float) -> tuple[float, str]:
        """One request of `n` poses on a grid; (round trip [ms], 'ok' or the message)."""
        from geometry_msgs.msg import PoseStamped

        req = self._request_type()
        side = max(1, int(math.sqrt(n)))
        poses = []
        for k in range(n):
            p = PoseStamped()
            p.header.frame_id = frame
            p.pose.position.x = -4.0 + 8.0 * (k % side) / side
            p.pose.position.y = -4.0 + 8.0 * (k // side) / side
            p.pose.orientation.w = 1.0
            poses.append(p)
        req.poses = poses
        sent = time.monotonic()
        fut = self.client.call_async(req)
        while not fut.done() and time.monotonic() - sent < timeout_s:
            time.sleep(0.005)
        ms = (time.monotonic() - sent) * 1e3
        if not fut.done():
            return ms, "no answer"
        res = fut.result()
        return ms, "ok" if res.success else res.message

    def window(self, t0: float, t1: float) -> tuple[list, list, list, list]:
        """What was received or sent in [t0, t1] (monotonic s): the maps, their latencies
        [ms], the (round trip [ms], success) of the service calls, the maps' digests."""
        with self._lock:
            return ([m for m in self.maps if t0 <= m[0] <= t1],
                    [ms for t, ms in self.latencies if t0 <= t <= t1],
                    [(ms, ok) for sent, ms, ok in self.service if t0 <= sent <= t1],
                    [d for t, d in self.digests if t0 <= t <= t1])

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


# ------------------------------------------------------------- processes
def _find_estimator() -> str:
    from .demo import find_executable

    exe = find_executable("estimator")
    if exe is None:
        raise SystemExit("soak: the 'estimator' executable is not installed (run tools/bootstrap)")
    return str(exe)


def _isolation(args: argparse.Namespace) -> tuple[str, dict[str, str]]:
    """The soak's namespace and its processes' environment: unless --attach, a namespace of
    its own and a random ROS domain limited to localhost (set for this process too)."""
    if args.attach is not None:  # the running estimator's topics, in the root namespace
        return "", dict(os.environ)
    return isolation("sngnn_soak")


def isolation(name: str) -> tuple[str, dict[str, str]]:
    """A namespace of this process's own (``/NAME_<pid>``) and the environment for its child
    processes: a random ROS domain, discovery limited to localhost (set for this process too)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(random.Random().randrange(102))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    return f"/{name}_{os.getpid()}", env


@contextlib.contextmanager
def _estimator(args: argparse.Namespace, namespace: str, env: dict[str, str]) -> Iterator[int]:
    """The pid of the estimator under test: --attach's, or one started in `namespace` (and
    stopped with SIGINT at the end)."""
    if args.attach is not None:
        yield args.attach
        return
    with estimator_process(args.param, namespace, env, args.estimator,
                           verbose=args.verbose) as proc:
        yield proc.pid


@contextlib.contextmanager
def estimator_process(params: Sequence[str], namespace: str, env: dict[str, str],
                      executable: str | None = None, verbose: bool = False
                      ) -> Iterator[Any]:
    """The installed estimator (or `executable`) started in `namespace` with `params`
    ('name:=value' each) and `env`, its Popen; stopped with SIGINT when the block ends."""
    import signal
    import subprocess

    from sngnn_ros.msg_adapters.registry import people_input

    # people_msgs trackers publish on an absolute name (its default topic, /people):
    # moved into the namespace too, where --walking's publisher sends its people
    tracked = people_input("people_msgs").default_topic
    cmd = [executable or _find_estimator(), "--ros-args", "--log-level", "warn", "-r",
           f"__ns:={namespace}", "-r", f"{tracked}:={namespace}{tracked}"]
    for p in params:
        cmd += ["-p", p]
    log = None if verbose else tempfile.TemporaryFile("w+")  # its warnings, for log_tail
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=log,
                            start_new_session=True)
    proc.log = log  # type: ignore[attr-defined]
    try:
        yield proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        if log is not None:
            log.close()


def log_tail(proc: Any, lines: int = 15) -> str:
    """Why an estimator of `estimator_process` gave no maps: its exit status if it has
    stopped, and the last `lines` of its log (warnings and errors), for an error message."""
    status = proc.poll()
    head = f"the estimator exited with status {status}" if status is not None \
        else "the estimator is still running"
    log = getattr(proc, "log", None)
    if log is None:  # verbose: its log went to the terminal
        return head
    log.flush()
    log.seek(0)
    tail = log.read().splitlines()[-lines:]
    return head + ("; the end of its log:\n  " + "\n  ".join(tail) if tail
                   else "; its log is empty")


@contextlib.contextmanager
def _observing(service_hz: float, namespace: str) -> Iterator[_Observer]:
    import rclpy

    rclpy.init(args=[])
    observer = _Observer(service_hz, namespace)
    try:
        yield observer
    finally:
        observer.close()
        rclpy.try_shutdown()


class _Load:
    """The publisher process (none with --idle) and what it shares with this one: the counts
    of people and robot_pose messages sent, the stamp of the first message after the burst."""

    def __init__(self, plan: PublisherPlan | None) -> None:
        ctx = mp.get_context("spawn")
        self.counts = ctx.Array("l", 2)
        self.burst_stamp = ctx.Value("q", 0)
        self._started, self._stop = ctx.Event(), ctx.Event()
        self._process = None if plan is None else ctx.Process(
            target=publisher_main,
            args=(plan, self.counts, self._started, self.burst_stamp, self._stop), daemon=True)
        self.running = False

    def start(self) -> None:
        if self._process is not None:
            self._process.start()
            self.running = True
            self._started.wait(timeout=30)

    def stop(self) -> None:
        if self.running:
            self._stop.set()  # the load ends with the window
            self._process.join(timeout=5)
            if self._process.is_alive():
                self._process.terminate()


def _plan(args: argparse.Namespace, namespace: str) -> PublisherPlan | None:
    """What the publisher sends (None: --idle, nothing)."""
    if args.idle:
        return None
    moving = getattr(args, "moving", None)  # set by --walking: people_msgs people
    return PublisherPlan(people=args.people, people_hz=args.rate,
                         robot_hz=args.robot_rate if args.robot_rate is not None else args.rate,
                         frame=args.frame,
                         seconds=args.warmup + args.duration + args.start_timeout + 5.0,
                         burst_people=args.burst,
                         burst_after_s=args.warmup + BURST_AT * args.duration,
                         objects=args.objects, room_vertices=args.room_vertices,
                         still=args.still, people_msgs=moving is not None,
                         moving=moving is not False, namespace=namespace)


def run_soak(args: argparse.Namespace) -> SoakResult:
    """Start (or attach to) the estimator, load it, measure; see the module docstring."""
    namespace, env = _isolation(args)
    load = _Load(_plan(args, namespace))
    with _estimator(args, namespace, env) as pid, \
            _observing(args.service_hz, namespace) as observer:
        try:
            if not observer.client.wait_for_service(timeout_sec=args.start_timeout):
                raise SystemExit("soak: the estimator's get_compliance service did not appear "
                                 f"within {args.start_timeout:g} s")
            load.start()
            if load.running:
                # the warm-up starts with the first map (start-up and discovery are not load)
                _wait_for_first_map(observer, args.start_timeout)
            window = _measure(args, observer, pid)
            return _report(args, window, observer, load)
        finally:
            load.stop()


def _wait_for_first_map(observer: _Observer, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not observer.maps and time.monotonic() < deadline:
        time.sleep(0.01)
    if not observer.maps:
        raise SystemExit(f"soak: no costmap within {timeout_s:g} s of the first inputs")


# ----------------------------------------------------------- measurement
@dataclass(frozen=True)
class _Usage:
    """The estimator's CPU time so far [s] (node, inference process) and RSS [MiB] at `t`."""

    cpu: tuple[float, float]
    rss_mib: float
    t: float


def _usage(pid: int, t: float | None = None) -> _Usage:
    cpu, rss = _cpu_split(pid), _rss_mib(pid)
    return _Usage(cpu, rss, time.monotonic() if t is None else t)


class _ServiceLoad:
    """--service-hz: one single-pose get_compliance call every 1/hz s of the window."""

    def __init__(self, observer: _Observer, frame: str, hz: float, start: float) -> None:
        self.observer, self.frame, self.period, self.next = observer, frame, 1.0 / hz, start

    def __call__(self, now: float, end: float) -> None:
        if now >= self.next:
            self.observer.call_service(self.frame)
            self.next += self.period


class _BigRequest:
    """--big-request N: one request of N poses as the window starts (the loop waits for its
    answer); `result` is its round trip [ms] and 'ok' or the node's message."""

    def __init__(self, observer: _Observer, frame: str, n: int) -> None:
        self.observer, self.frame, self.n = observer, frame, n
        self.result: tuple[float, str] | None = None

    def __call__(self, now: float, end: float) -> None:
        if self.result is None:
            self.result = self.observer.call_big(self.frame, self.n, timeout_s=end - now + 30)


@dataclass(frozen=True)
class _Window:
    """What the measurement loop saw: the window [start, end] (monotonic s), the estimator's
    usage at both ends and its peak RSS, the big request's result."""

    start: float
    end: float
    before: _Usage
    after: _Usage
    peak_mib: float
    big: tuple[float, str] | None
    rss_trace: list[list[float]]  # [t since the window began s, node MiB, inference MiB]


def _measure(args: argparse.Namespace, observer: _Observer, pid: int) -> _Window:
    """Warm up, then for the window: the probes (service calls, the big request) at their
    times and the estimator's CPU and memory at both ends."""
    t_start = time.monotonic()
    warm_end, end = t_start + args.warmup, t_start + args.warmup + args.duration
    big = _BigRequest(observer, args.frame, args.big_request) if args.big_request > 0 else None
    probes: list[_BigRequest | _ServiceLoad] = [big] if big else []
    if args.service_hz > 0:
        probes.append(_ServiceLoad(observer, args.frame, args.service_hz, warm_end))
    before, trace = None, []
    while (now := time.monotonic()) < end:
        if now >= warm_end:
            before = before or _usage(pid, now)
            if now >= warm_end + RSS_SAMPLE_S * len(trace):
                trace.append([round(now - warm_end, 1), *map(_mib, _rss_split(pid))])
            for probe in probes:
                probe(now, end)
        time.sleep(min(0.01, max(0.0, end - now)))
    before = before or _usage(pid)
    trace.append([round(time.monotonic() - warm_end, 1), *map(_mib, _rss_split(pid))])
    return _Window(warm_end, end, before, _usage(pid), _rss_mib(pid, "VmHWM"),
                   big.result if big else None, trace)


def _mib(x: float) -> float:
    return round(x, 2)


# ---------------------------------------------------------------- report
def _report(args: argparse.Namespace, w: _Window, observer: _Observer,
            load: _Load) -> SoakResult:
    """The SoakResult of the window: what the observer received and the estimator used."""
    time.sleep(0.3)  # let the last service answers come back
    maps, lat, svc, digests = observer.window(w.start, w.end)
    dt = max(1e-9, w.after.t - w.before.t)
    cpu0, cpu1 = w.before.cpu, w.after.cpu
    return SoakResult(
        config={k: v for k, v in vars(args).items() if k not in ("json", "verbose")},
        window_s=args.duration,
        maps=len(maps),
        maps_per_s=len(maps) / args.duration,
        latency_ms=_percentiles(lat, (50, 95, 99)),
        service_calls=len(svc),
        service_failed=sum(1 for _, ok in svc if not ok),
        service_ms=_percentiles([ms for ms, _ in svc], (50, 95)),
        service_errors=dict(observer.service_errors),
        rss_peak_mib=w.peak_mib,
        big_request_ms=w.big[0] if w.big else None,
        big_request_result=w.big[1] if w.big else None,
        cpu_percent=100.0 * (sum(cpu1) - sum(cpu0)) / dt,
        cpu_percent_node=100.0 * (cpu1[0] - cpu0[0]) / dt,
        cpu_percent_inference=100.0 * (cpu1[1] - cpu0[1]) / dt,
        rss_start_mib=w.before.rss_mib,
        rss_end_mib=w.after.rss_mib,
        rss_trace=w.rss_trace,
        rss_growth_mib={name: round(max(r[col] for r in w.rss_trace) - w.rss_trace[0][col], 2)
                        for col, name in ((1, "node"), (2, "inference"))},
        published={"people": int(load.counts[0]), "robot_pose": int(load.counts[1])},
        burst_recovery_ms=_burst_recovery(observer, load.burst_stamp.value) if args.burst
        else None,
        steady_percent=steadiness(digests) if args.still else None,
    )


def _burst_recovery(observer: _Observer, stamp: int) -> float | None:
    """[ms] from the normal message stamped right after the burst to the first map made from
    it (or a later one); None when no burst was sent."""
    if not stamp:
        return None
    after = [wall for _, map_stamp, wall in observer.maps if map_stamp >= stamp]
    return (after[0] - stamp) * 1e-6 if after else math.inf


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--rate", type=float, default=100.0,
                    help="people messages per second (default 100)")
    ap.add_argument("--robot-rate", type=float, default=None,
                    help="robot_pose messages per second (default: --rate)")
    ap.add_argument("--people", type=int, default=8, help="people in the scene (default 8)")
    ap.add_argument("--objects", type=int, default=2, help="objects in the scene (default 2)")
    ap.add_argument("--room-vertices", type=int, default=4,
                    help="corners of the room polygon (default 4: a 12 m square)")
    ap.add_argument("--big-request", type=int, default=0, metavar="N",
                    help="send one get_compliance request of N poses after the warm-up and "
                         "report its round trip")
    ap.add_argument("--duration", type=float, default=30.0,
                    help="measured window [s] (default 30)")
    ap.add_argument("--warmup", type=float, default=5.0,
                    help="load after the first map, before the window starts [s] (default 5)")
    ap.add_argument("--service-hz", type=float, default=0.0,
                    help="get_compliance calls (1 pose) per second (default 0: none)")
    ap.add_argument("--idle", action="store_true", help="publish nothing: an idle node's cost")
    ap.add_argument("--still", action="store_true",
                    help="nobody moves (the robot neither), inputs still stamped and sent at "
                         "--rate: report the share of maps equal to the previous one "
                         "(steadiness, issue 25: must be 100 %%)")
    ap.add_argument("--burst", type=int, default=0, metavar="N",
                    help="send one people message with N people halfway through the window "
                         "and report how long the next normal map took")
    ap.add_argument("--frame", default="map", help="frame of every input (default map)")
    ap.add_argument("--param", "-p", action="append", default=[], metavar="NAME:=VALUE",
                    help="estimator parameter, e.g. -p rate_hz:=10 (repeatable)")
    ap.add_argument("--estimator", default=None, help="estimator executable (default: installed)")
    ap.add_argument("--attach", type=int, default=None, metavar="PID",
                    help="measure a running estimator with this pid (same ROS domain) instead")
    ap.add_argument("--start-timeout", type=float, default=60.0,
                    help="wait this long for the estimator's service [s]")
    ap.add_argument("--verbose", action="store_true", help="show the estimator's log")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object")
    ap.add_argument("--walking", action="store_true",
                    help="issue 24: two runs side by side, the --people as people_msgs/People "
                         "(named tracks, people_type people_msgs) standing still, then walking "
                         "with their velocities; reports both and the latency p95 ratio (needs "
                         "people_msgs: a ROS workspace, or tools/build_people_msgs)")


def format_result(r: SoakResult) -> str:
    c = r.config
    lines = [
        f"soak: {c['people']} people at {c['rate']:g} Hz, robot_pose at "
        f"{c['robot_rate'] if c['robot_rate'] is not None else c['rate']:g} Hz"
        + (" (idle: no inputs)" if c["idle"] else "")
        + (f", service {c['service_hz']:g} Hz" if c["service_hz"] else "")
        + (f", estimator params {' '.join(c['param'])}" if c["param"] else "")
        + f"; {r.window_s:g} s after {c['warmup']:g} s warm-up",
        f"  maps/s        {r.maps_per_s:.2f} ({r.maps} maps)",
        "  latency ms    " + "  ".join(f"{k} {v:.0f}" for k, v in r.latency_ms.items()),
    ]
    if r.service_calls:
        svc = "  ".join(f"{k} {v:.1f}" for k, v in r.service_ms.items())
        lines.append(f"  service ms    {svc}  ({r.service_calls} calls, "
                     f"{r.service_failed} failed)")
    lines.append(f"  estimator     CPU {r.cpu_percent:.1f} % of a core (node process "
                 f"{r.cpu_percent_node:.1f}, inference process {r.cpu_percent_inference:.1f}), "
                 f"RSS {r.rss_start_mib:.1f} -> {r.rss_end_mib:.1f} MiB")
    lines.append(f"  peak RSS      {r.rss_peak_mib:.1f} MiB (node + inference process)")
    if r.rss_growth_mib:
        lines.append("  RSS growth    " + ", ".join(
            f"{k} +{v:.1f} MiB" for k, v in r.rss_growth_mib.items())
            + f" (highest of {len(r.rss_trace)} samples every {RSS_SAMPLE_S:g} s, minus the first)")
    if r.big_request_ms is not None:
        lines.append(f"  big request   {c['big_request']} poses: {r.big_request_ms:.0f} ms, "
                     f"{r.big_request_result}")
    if r.steady_percent is not None:
        lines.append(f"  steadiness    {r.steady_percent:.1f} % of maps equal to the previous one "
                     "(the scene does not move)")
    if r.burst_recovery_ms is not None:
        lines.append(f"  burst         next normal map {r.burst_recovery_ms:.0f} ms after it")
    lines.append(f"  published     {r.published}")
    return "\n".join(lines)


def run_walking(args: argparse.Namespace) -> dict[str, SoakResult]:
    """--walking: the same soak twice, the people as people_msgs tracks standing, then
    walking with their velocities (issue 24)."""
    runs = {}
    for label, moving in (("standing", False), ("walking", True)):
        one = argparse.Namespace(**vars(args), moving=moving)
        one.param = [*args.param, "people_type:=people_msgs"]
        runs[label] = run_soak(one)
    return runs


def format_walking(runs: dict[str, SoakResult], as_json: bool = False) -> str:
    """Both runs of --walking and the ratio of their latency p95s."""
    ratio = runs["walking"].latency_ms["p95"] / runs["standing"].latency_ms["p95"]
    if as_json:
        return json.dumps({k: asdict(v) for k, v in runs.items()} | {"latency_p95_ratio": ratio})
    return "\n".join([*(f"{label}:\n{format_result(r)}" for label, r in runs.items()),
                      f"latency p95 walking / standing: {ratio:.2f}"])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sngnn soak", description=__doc__.split("\n\n")[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    # a benchmark must end: past this, print where every thread is and exit
    faulthandler.dump_traceback_later((2 if args.walking else 1) * (
        args.start_timeout + args.warmup + args.duration + 60), exit=True)
    if args.walking:
        print(format_walking(run_walking(args), args.json), flush=True)
    else:
        result = run_soak(args)
        print(json.dumps(asdict(result)) if args.json else format_result(result), flush=True)
    faulthandler.cancel_dump_traceback_later()
    return 0


if __name__ == "__main__":
    sys.exit(main())
