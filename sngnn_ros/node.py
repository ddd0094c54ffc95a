"""The `sngnn_estimator` node: scene topics in, a social costmap and compliance scores out.

A thin ROS shell around the core: messages are converted in
`sngnn_ros.msg_adapters`, inputs are kept and checked by
`sngnn_ros.pipeline.SceneInputs`, maps are made by
`sngnn_ros.costmap.compute_costmap`. Topics, QoS, parameters, the service,
frames and failure behaviour are documented in docs/node.md.

Threads: a MultiThreadedExecutor runs three callback groups, each mutually
exclusive within itself: the map timer; the input subscriptions; the
`get_compliance` service. The service therefore answers while a map is being
computed. Shared state lives in `SceneInputs` (its own lock) and in the
config / plan cache guarded by ``self._lock``; both are snapshotted before use.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import rclpy
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float32, Int32MultiArray

from sngnn_interfaces.srv import GetCompliance
from sngnn_ros.msg_adapters import (
    AdapterError,
    Stamped,
    costmap_to_occupancy_grid,
    fill_response,
    interactions_from_msg,
    polygon_to_room,
    pose_array_to_entities,
    pose_stamped_to_xyyaw,
    poses_from_request,
)

from .costmap import compute_costmap
from .engine import ComplianceEstimator, ScenePlan
from .model import CheckpointError
from .node_config import PARAMETERS, EstimatorConfig, ParamSpec, validate
from .pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InputError,
    LatencyStats,
    SceneInputs,
    Snapshot,
    build_scene,
    grid_for,
    headings_for,
)
from .resources import ResourceError, default_model_path
from .scene import Scene, SceneError

NODE_NAME = "sngnn_estimator"
POLL_PERIOD_S = 0.02  # how often the map timer looks for changed inputs [s]

#: Inputs: best effort matches both reliable (`ros2 topic pub`) and best-effort
#: (sensor) publishers, and latched (transient-local) ones; depth 1: latest wins.
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: A second subscription on `room` and `objects` that receives the last sample
#: of a latched (RELIABLE + TRANSIENT_LOCAL) publisher that started earlier.
LATCHED_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Map-like output, as map_server: late subscribers (RViz, Nav2) get the last map.
MAP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The score at the robot pose: a plain reliable stream.
COMPLIANCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)

WARN_PERIOD_S = 5.0  # throttle of repeated warnings, per reason
STATS_PERIOD_S = 10.0  # period of the latency summary in the log


class StartupError(RuntimeError):
    """The node cannot start (bad model file or configuration); the message says why."""


@dataclass(frozen=True)
class _Prepared:
    """A scene ready to score: the snapshot it came from, the scene and its plan."""

    snapshot: Snapshot
    scene: Scene
    plan: ScenePlan


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    kinds = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
    d = ParameterDescriptor(name=spec.name, type=kinds[type(spec.default)],
                            description=spec.description,
                            additional_constraints=spec.constraints, read_only=spec.read_only)
    if spec.range and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    elif spec.range and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        d.integer_range = [IntegerRange(
            from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    return d


class SocialCostmapNode(Node):
    """Publishes `social_costmap` and `compliance`, serves `get_compliance`.

    Raises:
        StartupError: the model cannot be loaded or a parameter is invalid.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._setup()
        except StartupError:
            self.destroy_node()
            raise

    def _setup(self) -> None:
        try:
            self.declare_parameters("", [(s.name, s.default, _descriptor(s)) for s in PARAMETERS])
        except ParameterException as exc:  # a wrong type or an out-of-range override
            raise StartupError(f"invalid parameter: {exc}") from exc
        values = {s.name: self.get_parameter(s.name).value for s in PARAMETERS}
        try:
            self._config = EstimatorConfig.from_values(values)
        except ValueError as exc:
            raise StartupError(f"invalid parameter: {exc}") from exc
        cfg = self._config

        self.model_path = str(cfg.model_path or self._default_model())
        try:
            self.estimator = ComplianceEstimator.load(
                self.model_path, chunk=cfg.chunk, workers=cfg.threads or None)
        except (CheckpointError, OSError, RuntimeError, ValueError) as exc:
            raise StartupError(f"cannot load the model '{self.model_path}': {exc}") from exc

        self.inputs = SceneInputs(cfg.frame_id)
        self.stats = LatencyStats()
        self.rejected: Counter[tuple[str, str]] = Counter()  # (input, reason kind) -> count
        self.maps_published = 0
        self._lock = threading.Lock()  # guards _config and _prepared
        self._prepared: _Prepared | None = None
        self._last_version = -1
        self._warned: dict[str, tuple[float, int]] = {}
        self._stats_at = time.monotonic()
        self._stats_count = 0

        self._timer_group = MutuallyExclusiveCallbackGroup()
        self._input_group = MutuallyExclusiveCallbackGroup()
        self._service_group = MutuallyExclusiveCallbackGroup()

        self._map_pub = self.create_publisher(OccupancyGrid, "social_costmap", MAP_QOS)
        self._compliance_pub = self.create_publisher(Float32, "compliance", COMPLIANCE_QOS)

        def poses(what: str) -> Any:
            return lambda m: pose_array_to_entities(m, what)

        self._subscribe(PoseArray, "people", PEOPLE, poses("people"))
        self._subscribe(PoseArray, "objects", OBJECTS, poses("objects"), latched_too=True)
        self._subscribe(PolygonStamped, "room", ROOM, lambda m: polygon_to_room(m, "room"),
                        latched_too=True)
        self._subscribe(PoseStamped, "robot_pose", ROBOT,
                        lambda m: pose_stamped_to_xyyaw(m, "robot_pose"))
        self._subscribe(Int32MultiArray, "interactions", INTERACTIONS,
                        lambda m: Stamped(interactions_from_msg(m), "", 0))
        self._service = self.create_service(GetCompliance, "get_compliance",
                                            self._on_get_compliance,
                                            callback_group=self._service_group)
        # The timer polls faster than rate_hz so a changed input is picked up within
        # POLL_PERIOD_S, while maps still start at most rate_hz times a second.
        self._timer = self.create_timer(min(POLL_PERIOD_S, 1.0 / cfg.rate_hz), self._on_timer,
                                        callback_group=self._timer_group)
        self._last_map_start = -math.inf
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        w, h = cfg.grid_cells
        self.get_logger().info(
            f"{NODE_NAME} ready: model '{self.model_path}', grid {cfg.grid_mode} "
            f"{w * cfg.resolution:g} x {h * cfg.resolution:g} m at {cfg.resolution:g} m/cell "
            f"({w} x {h} cells), heading {cfg.heading_mode}, up to {cfg.rate_hz:g} Hz, frame "
            f"{repr(cfg.frame_id) if cfg.frame_id else 'from the first input'}, interactions "
            f"{'inferred unless given' if cfg.infer_interactions else 'only when given'}"
        )

    @staticmethod
    def _default_model() -> str:
        try:
            return str(default_model_path())
        except (ResourceError, OSError) as exc:  # OSError: ament index without AMENT_PREFIX_PATH
            raise StartupError(f"no model file: {exc}") from exc

    @property
    def config(self) -> EstimatorConfig:
        with self._lock:
            return self._config

    # ------------------------------------------------------------------ inputs
    def _subscribe(self, msg_type: Any, topic: str, kind: str, adapt: Any,
                   latched_too: bool = False) -> None:
        def callback(msg: Any) -> None:
            self._accept(kind, msg, adapt)

        self.create_subscription(msg_type, topic, callback, INPUT_QOS,
                                 callback_group=self._input_group)
        if latched_too:  # silent about the (expected) mismatch with volatile publishers
            quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
            self.create_subscription(msg_type, topic, callback, LATCHED_INPUT_QOS,
                                     callback_group=self._input_group, event_callbacks=quiet)

    def _accept(self, kind: str, msg: Any, adapt: Any) -> None:
        try:
            item = adapt(msg)
            self.inputs.put(kind, item, self._now_ns(), self.config.max_input_age_s)
        except AdapterError as exc:
            self._reject(kind, "invalid", str(exc))
        except InputError as exc:
            self._reject(kind, exc.kind, str(exc))
        except Exception as exc:  # noqa: BLE001 - one bad message must never stop the node
            self._reject(kind, "error", f"{type(exc).__name__}: {exc}")

    def _reject(self, kind: str, reason: str, message: str) -> None:
        self.rejected[(kind, reason)] += 1
        self._warn(f"{kind}/{reason}", f"ignored a {kind} message: {message}")

    def _warn(self, key: str, message: str, level: str = "warning") -> None:
        """Log at most once per WARN_PERIOD_S per key, counting the messages held back."""
        now = time.monotonic()
        last, held = self._warned.get(key, (-math.inf, 0))
        if now - last >= WARN_PERIOD_S:
            more = f" ({held} more like it since the last report)" if held else ""
            # one call site per severity: rclpy refuses a call site that changes severity
            if level == "info":
                self.get_logger().info(message + more)
            else:
                self.get_logger().warning(message + more)
            self._warned[key] = (now, 0)
        else:
            self._warned[key] = (last, held + 1)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # --------------------------------------------------------------- the map
    def _prepare(self, need_robot: bool) -> _Prepared:
        """Snapshot the inputs and plan the scene (reusing the plan of the same inputs)."""
        cfg = self.config
        snap = self.inputs.snapshot(self._now_ns(), cfg.max_input_age_s, need_robot)
        with self._lock:
            cached = self._prepared
        if cached is not None and cached.snapshot.version == snap.version:
            return _Prepared(snap, cached.scene, cached.plan)  # same inputs: same scene
        scene, warnings = build_scene(snap, cfg)
        for w in warnings:
            self._warn("interactions/range", w)
        prepared = _Prepared(snap, scene, self.estimator.plan(scene))
        with self._lock:
            self._prepared = prepared
        return prepared

    def _on_timer(self) -> None:
        version = self.inputs.version
        if version == self._last_version:
            return
        now = time.monotonic()
        if now - self._last_map_start < 1.0 / self.config.rate_hz:
            return  # changed, but the last map started less than a period ago
        self._last_map_start = now
        self._last_version = version
        try:
            self._make_map()
        except InputError as exc:
            if exc.kind == "missing":  # normal while publishers start: info, not warning
                self._warn("map/missing", f"no costmap yet: {exc}", level="info")
            else:
                self._warn(f"map/{exc.kind}", f"costmap not updated: {exc}")
        except SceneError as exc:
            self._warn("map/scene", f"costmap not updated, unusable scene: {exc}")
        except Exception as exc:  # noqa: BLE001 - keep serving whatever goes wrong in a cycle
            self._warn("map/error", f"costmap not updated: {type(exc).__name__}: {exc}")

    def _make_map(self) -> None:
        cfg = self.config
        t0 = time.monotonic_ns()
        prep = self._prepare(cfg.needs_robot)
        snap = prep.snapshot
        grid = grid_for(cfg, snap.robot)
        costmap = compute_costmap(self.estimator, prep.scene, grid, headings_for(cfg, snap.robot),
                                  outside=cfg.outside_room_cost, plan=prep.plan)
        self._map_pub.publish(costmap_to_occupancy_grid(costmap, snap.frame_id,
                                                        snap.data_stamp_ns))
        if snap.robot is not None:
            score = self.estimator.score_plan(prep.plan, [snap.robot])
            self._compliance_pub.publish(Float32(data=float(score[0])))
        t1 = time.monotonic_ns()
        compute_s, latency_s = (t1 - t0) * 1e-9, (t1 - snap.latest_arrival_ns) * 1e-9
        self.stats.add(compute_s, latency_s)
        self.maps_published += 1
        self.get_logger().debug(
            f"costmap {grid.width}x{grid.height} in {1e3 * compute_s:.1f} ms, input-to-costmap "
            f"latency {1e3 * latency_s:.1f} ms ({len(prep.scene.humans)} people, "
            f"{len(prep.scene.objects)} objects, {len(prep.scene.unique_interactions())} "
            "interactions)"
        )
        self._log_stats()

    def _log_stats(self) -> None:
        now = time.monotonic()
        if now - self._stats_at < STATS_PERIOD_S:
            return
        s = self.stats.summary()
        n = int(s["maps"]) - self._stats_count
        self.get_logger().info(
            f"{n} costmaps in the last {now - self._stats_at:.0f} s; compute median "
            f"{s['compute_median_ms']:.0f} ms (p95 {s['compute_p95_ms']:.0f}); input-to-costmap "
            f"latency median {s['latency_median_ms']:.0f} ms (p95 {s['latency_p95_ms']:.0f})"
        )
        self._stats_at, self._stats_count = now, int(s["maps"])

    # ---------------------------------------------------------------- service
    def _on_get_compliance(self, request: Any, response: Any) -> Any:
        try:
            frames, poses = poses_from_request(request)
        except AdapterError as exc:
            return fill_response(response, False, f"bad request: {exc}")
        if len(poses) == 0:
            return fill_response(response, True, "no poses")
        try:
            prep = self._prepare(need_robot=False)
        except InputError as exc:
            return fill_response(response, False, f"no scene yet: {exc}")
        except SceneError as exc:
            return fill_response(response, False, f"the current scene is unusable: {exc}")
        scene_frame = prep.snapshot.frame_id
        for k, frame in enumerate(frames):
            if frame != scene_frame:
                return fill_response(response, False,
                                     f"poses[{k}] is in frame '{frame}' but the scene is in "
                                     f"frame '{scene_frame}' (no tf2: poses are not transformed)")
        try:
            scores = self.estimator.score_plan(prep.plan, poses)
        except Exception as exc:  # noqa: BLE001 - answer, do not crash the service thread
            return fill_response(response, False, f"scoring failed: {type(exc).__name__}: {exc}")
        return fill_response(response, True, "", scores)

    # ------------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        with self._lock:
            current = {s.name: getattr(self._config, s.name) for s in PARAMETERS}
        changes = {p.name: p.value for p in params if p.name in current}
        reason = validate(current | changes)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        values = {s.name: self.get_parameter(s.name).value for s in PARAMETERS}
        with self._lock:
            old = self._config
            self._config = EstimatorConfig.from_values(values)
            self._prepared = None
            new = self._config
        self.estimator.chunk = new.chunk
        if new.rate_hz != old.rate_hz:
            self._timer.timer_period_ns = int(1e9 * min(POLL_PERIOD_S, 1.0 / new.rate_hz))
        self.inputs.touch()  # recompute with the new settings
        self.get_logger().info("parameters changed: " + ", ".join(
            f"{n}={values[n]!r}" for n in sorted(names) if n in values))


def main(args: list[str] | None = None) -> int:
    """Entry point of the `estimator` executable; returns the exit status."""
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = SocialCostmapNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except StartupError as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {exc}")
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    raise SystemExit(main())
