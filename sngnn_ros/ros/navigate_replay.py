"""`sngnn navigate --ros`: the benchmark's episodes replayed through the installed estimator
over DDS (issue 34; docs/navigation.md, "Through ROS").

The same episodes, robot and planner as the in-process run (`EpisodeRun`), but the map
comes from the `estimator` executable, started as a process of its own (the soak's
`estimator_process`) with the parameters of the layer's in-process map
(`node_params`: `layer_config`'s grid, evaluation and motion horizon, ``rate_hz`` the
replay's rate, people as people_msgs, frame ``map``), in a namespace and a random ROS
domain of this process's own. In real time, every period of ``1 / rate_hz``:

1. the replayed people (the walker left out) are published as people_msgs/People, named
   tracks with their recorded velocities, and the robot's pose as a PoseStamped, both
   stamped with the wall clock of publication (the node's clock);
2. the robot plans on the **latest map received** on ``social_costmap`` (a thread of this
   process receives them as they are published), so the map's age is in the loop;
3. the robot drives one period; the next period starts on the period's deadline.

Real time, not simulated time: the node then runs as it does on a robot (its scheduler,
its inference process, DDS), and the latency measured is the one a planner would see.

Between runs (an episode at a factor) the node is reset by what a tracker does: the new
run's people have new names, the room is published again (latched), and the run starts
only once a map arrives stamped after the previous run's tracks have timed out
(``track_timeout_s``): during that pre-roll the run's first instant is published every
period, so the robot starts, as in the in-process run, with a map of its start (one made
from those messages: the node's placeholder map of its activation, all free, is not).

Per run, besides the benchmark's metrics: the maps received, their latency (receipt
minus ``header.stamp``, the stamp of the newest input they were made from: mean and p95,
ms), the age of the map each period planned on (ms, and in periods), and the share of
periods that started more than half a period late (an overloaded replay).

Room tasks (`sngnn navigate --scenes --ros`, issue 44) go the same way with the inputs
a room has: the people standing as rated as a geometry_msgs/PoseArray (so no tracks to
time out between runs, and the links index them as the messages list them), the objects
as a PoseArray on ``objects``, the room as a PolygonStamped (latched) and, for a layer
with ``links=given``, the scene's links on ``interactions`` (std_msgs/Int32MultiArray),
every period with one stamp; the node infers links for ``links=inferred`` and has
``infer_interactions`` off for ``links=none``.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..offline.navigate.episodes import Crowd, Episode
from ..offline.navigate.layers import Layer, layer_config
from ..offline.navigate.metrics import episode_metrics
from ..offline.navigate.planner import PlannerSettings
from ..offline.navigate.run import BenchSettings, select
from ..offline.navigate.simulate import Drive, EpisodeRun, SimSettings
from .spinning import spin_in_thread

__all__ = ["LATENCY_METRICS", "ROS_SUFFIX", "ReplaySettings", "main", "node_params",
           "run_replay"]

FRAME = "map"
ROS_SUFFIX = " (ros)"  # the replay's records are the layer's name with this
#: the estimator parameters taken from the layer's in-process configuration
CONFIG_PARAMS = ("threads", "grid_mode", "room_grid_max_cells", "grid_width_m", "grid_height_m",
                 "resolution", "heading_mode", "n_headings", "evaluation", "adaptive_tolerance",
                 "max_cost", "cost_exponent", "cost_shape", "outside_room_cost",
                 "infer_interactions", "relevance_radius_m", "max_people", "nearest_people",
                 "motion_horizon_s", "motion_steps", "motion_min_speed")
#: what a run through ROS adds to `episode_metrics` (module docstring)
LATENCY_METRICS = ("maps", "map_latency_ms", "map_latency_p95_ms", "map_age_ms",
                   "map_age_periods", "late_periods")
NS = 10**9
#: the rate the replay is compared at (issue 34: rate_hz 10)
AT_10_HZ = BenchSettings(sim=SimSettings(rate_hz=10.0))


@dataclass(frozen=True)
class ReplaySettings:
    track_timeout_s: float = 0.3  # [s] the node's: a person gone from the messages leaves
    start_timeout_s: float = 90.0  # [s] the node's start-up and its first map at most
    map_timeout_s: float = 15.0  # [s] a run's first map after the reset at most
    verbose: bool = False  # the estimator's log on stderr


def _value(v: Any) -> str:
    """A parameter value as `--ros-args -p` reads it with the declared type."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def node_params(layer: Layer, rate_hz: float, track_timeout_s: float,
                people_type: str = "people_msgs") -> list[str]:
    """'name:=value' of the estimator that makes `layer`'s maps as `SocialMap` does."""
    if layer.model in ("none", "proxemics"):
        raise ValueError(f"--ros: layer {layer.name!r} is not the estimator's network: "
                         "through ROS only gat or a checkpoint .pt (each with +motion or not)")
    cfg = asdict(layer_config(layer))
    names = CONFIG_PARAMS + tuple(k for k, _ in layer.params if k not in CONFIG_PARAMS)
    params = [f"{k}:={_value(cfg[k])}" for k in names]
    if layer.model != "gat":
        params.append(f"model_path:={layer.model}")
    return params + [f"rate_hz:={_value(float(rate_hz))}", f"people_type:={people_type}",
                     f"global_frame:={FRAME}", f"track_timeout_s:={_value(track_timeout_s)}"]


@dataclass(frozen=True)
class Received:
    """A costmap as this process received it."""

    stamp_ns: int  # its header.stamp: the newest input it was made from
    received_ns: int  # wall clock at receipt
    made: tuple[Any, Any]  # (GridGeometry, int8 costs) as SocialMap.costs returns them


class Link:
    """The replay's node: publishes people (people_msgs tracks, or with `rooms` a PoseArray
    beside the objects and the links), the robot's pose and the room; receives the
    costmaps in a thread of its own (`latest`, `received`)."""

    def __init__(self, namespace: str, rooms: bool = False) -> None:
        import rclpy
        from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from std_msgs.msg import Int32MultiArray

        from .qos import LATCHED_QOS, MAP_QOS, STREAM_QOS

        self.node = rclpy.create_node("sngnn_navigate_replay", namespace=namespace)
        if rooms:
            self._people = self.node.create_publisher(PoseArray, "people", STREAM_QOS)
            # latched, as the node also takes them (a volatile one warns of its other half)
            self._objects = self.node.create_publisher(PoseArray, "objects", LATCHED_QOS)
            self._links = self.node.create_publisher(Int32MultiArray, "interactions",
                                                     STREAM_QOS)
        else:
            from ..msg_adapters.people import people_message_maker

            self.People, self._message = people_message_maker(  # noqa: N815
                "sngnn navigate --ros")
            self._people = self.node.create_publisher(self.People, "people", STREAM_QOS)
        self._robot = self.node.create_publisher(PoseStamped, "robot_pose", STREAM_QOS)
        self._room = self.node.create_publisher(PolygonStamped, "room", LATCHED_QOS)
        self._lock = threading.Lock()
        self.received: list[Received] = []
        self.node.create_subscription(OccupancyGrid, "social_costmap", self._on_map, MAP_QOS)
        self._executor = spin_in_thread(self.node)

    def _on_map(self, msg: Any) -> None:
        from ..msg_adapters import occupancy_grid_to_cost

        now = time.time_ns()
        stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        got = Received(stamp, now, occupancy_grid_to_cost(msg))
        with self._lock:
            self.received.append(got)

    def latest(self) -> Received | None:
        with self._lock:
            return self.received[-1] if self.received else None

    def send_room(self, room: np.ndarray) -> None:
        from ..msg_adapters import room_to_polygon

        self._room.publish(room_to_polygon(room, FRAME, time.time_ns()))

    def send(self, names: Sequence[str], people: np.ndarray,
             pose: tuple[float, float, float]) -> int:
        """People (M, 5: x, y, vx, vy, yaw) and the robot's pose, one stamp (returned)."""
        from ..msg_adapters import xyyaw_to_pose_stamped

        stamp = time.time_ns()
        self._people.publish(self._message(names, people, FRAME, stamp))
        self._robot.publish(xyyaw_to_pose_stamped(*pose, FRAME, stamp))
        return stamp

    def send_room_scene(self, world: Any, pose: tuple[float, float, float],
                        links: bool) -> int:
        """A room task's people (PoseArray), objects, links (with `links`) and the robot's
        pose, one stamp (returned)."""
        from ..msg_adapters import (
            entities_to_pose_array,
            interactions_to_msg,
            xyyaw_to_pose_stamped,
        )

        stamp = time.time_ns()
        scene = world.scene
        self._people.publish(entities_to_pose_array(scene.humans, FRAME, stamp))
        self._objects.publish(entities_to_pose_array(scene.objects, FRAME, stamp))
        if links:
            self._links.publish(interactions_to_msg(world.links()))
        self._robot.publish(xyyaw_to_pose_stamped(*pose, FRAME, stamp))
        return stamp

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def _publish_now(link: Link, run: EpisodeRun, tag: str) -> tuple[int, np.ndarray]:
    """The crowd and the robot now, published; (their stamp, the people's state)."""
    rows, people = run.present()
    names = [f"{tag}/{int(run.crowd.ids[r])}" for r in rows]
    return link.send(names, people, run.state.pose), people


Publish = Callable[[], tuple[int, np.ndarray]]  # the inputs now, sent: (stamp, the people)


def _preroll(link: Link, room: np.ndarray, publish: Publish, dt: float, tag: str,
             after_ns: int, timeout_s: float) -> None:
    """Publish the run's first instant every period until a map made from it arrives:
    stamped with one of those messages' stamps (not the node's placeholder map, stamped
    with its own clock) and after `after_ns` (the previous run's tracks gone)."""
    link.send_room(room)
    sent: set[int] = set()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sent.add(publish()[0])
        got = link.latest()
        if got is not None and got.stamp_ns in sent and got.stamp_ns > after_ns:
            return
        time.sleep(dt)
    raise RuntimeError(f"sngnn navigate --ros: no costmap from the estimator within "
                       f"{timeout_s:g} s (run {tag}); is it running? (--verbose shows its log)")


def _drive(link: Link, run: Drive, publish: Publish) -> dict[str, float]:
    """The run's periods in real time on the latest received map; the latency metrics."""
    dt_ns = int(round(run.dt * NS))
    first = len(link.received)
    ages, late, last = [], 0, 0
    start = time.monotonic()
    for k in range(run.periods):
        wait = start + k * run.dt - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        late += wait < -0.5 * run.dt
        last, people = publish()
        used = link.latest()
        assert used is not None  # the pre-roll received one
        ages.append(time.time_ns() - used.stamp_ns)
        if run.step(used.made, people):
            break
    maps = link.received[first:]
    lat = np.array([(m.received_ns - m.stamp_ns) * 1e-6 for m in maps]) if maps else None
    return {"maps": float(len(maps)),
            "map_latency_ms": float(lat.mean()) if lat is not None else math.nan,
            "map_latency_p95_ms": float(np.percentile(lat, 95)) if lat is not None else math.nan,
            "map_age_ms": float(np.mean(ages)) * 1e-6,
            "map_age_periods": float(np.mean(ages)) / dt_ns,
            "late_periods": late / len(ages), "_last_ns": float(last)}


def _episode(link: Link, ep: Episode, crowd: Crowd, layer: Layer, factors: Sequence[float],
             settings: BenchSettings, replay: ReplaySettings, state: dict[str, Any]
             ) -> list[dict[str, Any]]:
    """The records of one episode through ROS, a run per factor."""
    records = []
    for w in factors:
        run = EpisodeRun(ep, crowd, replace(settings.planner, factor=w), settings.sim)
        tag = f"r{state['runs']}"
        state["runs"] += 1
        after = state["last_ns"] + int(replay.track_timeout_s * NS) + int(run.dt * NS)

        def publish(run: EpisodeRun = run, tag: str = tag) -> tuple[int, np.ndarray]:
            return _publish_now(link, run, tag)

        _preroll(link, run.room, publish, run.dt, tag, after,
                 replay.map_timeout_s if state["runs"] > 1 else replay.start_timeout_s)
        latency = _drive(link, run, publish)
        state["last_ns"] = int(latency.pop("_last_ns"))
        records.append(ep.key() | {"layer": layer.name + ROS_SUFFIX, "factor": w}
                       | episode_metrics(run.trajectory(), ep, crowd) | latency)
    return records


def _people_msgs_or_why() -> None:
    """people_msgs imports here, or a RuntimeError saying how to get it."""
    from ..msg_adapters.registry import MessagePackageMissing, people_input

    try:
        people_input("people_msgs").message_type("sngnn navigate --ros")
    except MessagePackageMissing as exc:
        raise RuntimeError(f"{exc}; or give --people-msgs PREFIX, an install prefix of it "
                           "(bash tools/build_people_msgs builds one and prints it)") from None


def _through_node(params: list[str], rooms: bool, verbose: bool, items: Sequence[Any],
                  run_one: Callable[[Link, Any, dict[str, Any]], list[dict[str, Any]]],
                  progress: Callable[[int, int, list[dict[str, Any]]], None] | None
                  ) -> list[dict[str, Any]]:
    """The records of `run_one(link, item, state)` for each item, through an installed
    estimator started with `params` in a namespace of its own; a run that got no map says
    why the estimator gave none (its status and the end of its log)."""
    import rclpy

    from .soak import estimator_process, isolation, log_tail

    namespace, env = isolation("sngnn_navigate")
    records: list[dict[str, Any]] = []
    state = {"runs": 0, "last_ns": 0}
    with estimator_process(params, namespace, env, verbose=verbose) as proc:
        rclpy.init(args=[])
        link = Link(namespace, rooms=rooms)
        try:
            for n, item in enumerate(items):
                try:
                    records += run_one(link, item, state)
                except RuntimeError as err:
                    raise RuntimeError(f"{err}\n{log_tail(proc)}") from None
                if progress is not None:
                    progress(n + 1, len(items), records)
        finally:
            link.close()
            rclpy.try_shutdown()
    return records


def run_replay(data: str, layer: Layer, factors: Sequence[float],
               settings: BenchSettings = AT_10_HZ,
               replay: ReplaySettings = ReplaySettings(),
               progress: Callable[[int, int, list[dict[str, Any]]], None] | None = None
               ) -> dict[str, Any]:
    """`run_benchmark`'s result for `layer` through the estimator over DDS (module
    docstring): the same episodes (`settings.episodes`, `settings.shard`), no walker rows."""
    params = node_params(layer, settings.sim.rate_hz, replay.track_timeout_s)
    _people_msgs_or_why()  # before the node starts
    crowds, all_eps, eps = select(data, settings)
    t0 = time.monotonic()
    records = _through_node(params, False, replay.verbose, eps, lambda link, ep, state: (
        _episode(link, ep, crowds[ep.folder], layer, factors, settings, replay, state)),
        progress)
    return {"data": str(data), "settings": asdict(settings), "replay": asdict(replay),
            "node_params": params, "episodes_available": len(all_eps), "episodes": len(eps),
            "layers": [layer.name + ROS_SUFFIX], "factors": list(factors),
            "shard": list(settings.shard), "seconds": time.monotonic() - t0,
            "records": records, "kept": {}}


def _task(link: Link, task: Any, layer: Layer, factors: Sequence[float], bench: Any,
          replay: ReplaySettings, state: dict[str, Any]) -> list[dict[str, Any]]:
    """The records of one room task through ROS, a run per factor."""
    from ..offline.navigate.room_metrics import task_metrics
    from ..offline.navigate.room_run import task_run
    from ..offline.navigate.rooms import RoomWorld

    world = RoomWorld(task.scene, bench.world)
    records = []
    for w in factors:
        run = task_run(task, world, replace(bench.planner, factor=w), bench.sim)
        tag = f"r{state['runs']}"
        state["runs"] += 1

        def publish(run: Drive = run) -> tuple[int, np.ndarray]:
            stamp = link.send_room_scene(world, run.state.pose, layer.links == "given")
            return stamp, np.zeros((0, 5))  # the bodies are in world.blocked

        _preroll(link, task.scene.room, publish, run.dt, tag, state["last_ns"],
                 replay.map_timeout_s if state["runs"] > 1 else replay.start_timeout_s)
        latency = _drive(link, run, publish)
        state["last_ns"] = int(latency.pop("_last_ns"))
        records.append(task.key() | {"layer": layer.name + ROS_SUFFIX, "factor": w}
                       | task_metrics(run.trajectory(), task, world) | latency)
    return records


def run_room_replay(scenes: str, layer: Layer, factors: Sequence[float], bench: Any,
                    replay: ReplaySettings = ReplaySettings(),
                    progress: Callable[[int, int, list[dict[str, Any]]], None] | None = None
                    ) -> dict[str, Any]:
    """`room_run.run_rooms`'s result for `layer` through the estimator over DDS (module
    docstring): the same tasks (`bench.tasks`, `bench.shard`)."""
    from ..offline.navigate.room_run import select_tasks

    params = node_params(layer, bench.sim.rate_hz, replay.track_timeout_s, "pose_array")
    every, tasks = select_tasks(scenes, bench)
    t0 = time.monotonic()
    records = _through_node(params, True, replay.verbose, tasks, lambda link, task, state: (
        _task(link, task, layer, factors, bench, replay, state)), progress)
    return {"scenes": str(scenes), "settings": asdict(bench), "replay": asdict(replay),
            "node_params": params, "tasks_available": len(every), "tasks": len(tasks),
            "episodes": len(tasks), "layers": [layer.name + ROS_SUFFIX],
            "factors": list(factors), "shard": list(bench.shard),
            "seconds": time.monotonic() - t0, "records": records, "kept": {}}


@dataclass(frozen=True)
class _Args:
    data: str | None
    layer: str
    factors: list[float] = field(default_factory=lambda: [3.0])
    episodes: int = 0
    shard: tuple[int, int] = (0, 1)
    rest: bool = False
    rate_hz: float = 10.0
    verbose: bool = False
    scenes: str | None = None  # room tasks instead of the crowd's episodes
    kinds: list[str] = field(default_factory=list)  # room tasks of these kinds only
    search: str = "dijkstra"  # the planner's search (PlannerSettings.search)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sngnn_ros.ros.navigate_replay ARGS_JSON OUT``: the process `sngnn navigate
    --ros` starts (with people_msgs on its paths); writes `run_replay`'s result to OUT."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 2:
        print("usage: python -m sngnn_ros.ros.navigate_replay ARGS_JSON OUT", file=sys.stderr)
        return 2
    a = _Args(**json.loads(argv[0]))

    def progress(done: int, total: int, records: list[dict[str, Any]]) -> None:
        print(f"ros: episode {done}/{total}", file=sys.stderr, flush=True)

    try:
        if a.scenes:
            from ..offline.navigate.room_run import RoomBench, TaskSettings

            bench = RoomBench(sim=TaskSettings(rate_hz=a.rate_hz), tasks=a.episodes,
                              shard=tuple(a.shard), rest=a.rest,  # type: ignore[arg-type]
                              kinds=tuple(a.kinds), planner=PlannerSettings(search=a.search))
            result = run_room_replay(a.scenes, Layer.parse(a.layer), a.factors, bench,
                                     ReplaySettings(verbose=a.verbose), progress=progress)
        else:
            settings = BenchSettings(sim=SimSettings(rate_hz=a.rate_hz), episodes=a.episodes,
                                     shard=tuple(a.shard), rest=a.rest,  # type: ignore[arg-type]
                                     planner=PlannerSettings(search=a.search))
            result = run_replay(a.data, Layer.parse(a.layer), a.factors, settings,
                                ReplaySettings(verbose=a.verbose), progress=progress)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn navigate --ros: {exc}", file=sys.stderr)
        return 2
    with open(argv[1], "w", encoding="utf-8") as f:
        f.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
