"""The `sngnn_estimator` node: scene topics in, a social costmap and compliance scores out.

A managed (lifecycle) node, as Nav2 expects, that composes small parts:

- `sngnn_ros.ros.params.NodeParameters`: the declared parameters and the
  current `EstimatorConfig`;
- `sngnn_ros.ros.inputs.InputSubscriptions`: messages -> `SceneInputs`
  (adapters in `sngnn_ros.msg_adapters`), rejections counted by reason;
- `sngnn_ros.scheduler.MapScheduler`: a thread that makes a map whenever the
  inputs changed, at most ``rate_hz`` times a second, and drops maps that
  newer inputs overtook;
- `sngnn_ros.estimation.Estimation`: bounded scenes from the latest inputs,
  and the network (`sngnn_ros.scorer`), in a worker process of its own by
  default, so that message handling can never starve inference;
- `sngnn_ros.health`: the statuses published on ``/diagnostics`` at 1 Hz.

Lifecycle: ``configure`` loads the model (starts the worker process) and
creates the subscriptions, publishers and the `get_compliance` service;
``activate`` starts maps and scores; ``deactivate`` stops them (the service
answers ``success: false``); ``cleanup`` frees everything. With ``autostart``
(the default) the node configures and activates itself, so
``ros2 run sngnn_ros estimator`` works alone. Topics, parameters, timing and
failure behaviour: docs/node.md.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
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
from sngnn_ros.msg_adapters.diagnostics import statuses_to_diagnostic_array

from ..costmap import FREE, Costmap, GridGeometry
from ..estimation import Estimation
from ..health import MapStats, assess
from ..node_config import EstimatorConfig
from ..pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InputError,
    SceneInputs,
    grid_for,
)
from ..resources import ResourceError, default_model_path
from ..scene import SceneError
from ..scheduler import MapScheduler
from ..scorer import Cancelled, ScorerError
from .inputs import InputSubscriptions
from .params import NodeParameters, ParameterError
from .qos import COMPLIANCE_QOS, INPUT_QOS, LATCHED_INPUT_QOS, MAP_QOS
from .throttle import ThrottledLog

__all__ = ["COMPLIANCE_QOS", "INPUT_QOS", "LATCHED_INPUT_QOS", "MAP_QOS", "NODE_NAME",
           "SocialCostmapNode", "StartupError", "main"]

NODE_NAME = "sngnn_estimator"
STATS_PERIOD_S = 10.0  # period of the timing summary in the log [s]
DIAGNOSTICS_PERIOD_S = 1.0


class StartupError(RuntimeError):
    """The node cannot start (bad model file or configuration); the message says why."""


class SocialCostmapNode(LifecycleNode):
    """Publishes `social_costmap` and `compliance`, serves `get_compliance` (see module doc).

    Raises:
        StartupError: with ``autostart``, the model cannot be loaded or a parameter is invalid.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._log = ThrottledLog(self.get_logger())
        try:
            self._params = NodeParameters(self, self._on_parameters)
        except ParameterError as exc:
            self.destroy_node()
            raise StartupError(str(exc)) from exc
        cfg = self.config
        self.inputs = SceneInputs(cfg.frame_id)
        self.stats = MapStats()
        self._state = "unconfigured"
        self._last_version = -1  # inputs version the latest map started from
        self._stats_at, self._stats_count = time.monotonic(), 0
        self._configure_error = ""
        self._estimation: Estimation | None = None
        self._last_map: tuple[GridGeometry, str] | None = None  # grid and frame of the last map
        self._cleared = False  # the last map was replaced by a placeholder (stale inputs)
        self._scheduler: MapScheduler | None = None
        self._subs: InputSubscriptions | None = None
        self._publishers_made: list[Any] = []  # made by configure
        self._service: Any = None
        self.model_path = ""
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        if cfg.autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                reason = self._configure_error or "configure failed"
                self.destroy_node()
                raise StartupError(reason)
            self.trigger_activate()

    @property
    def config(self) -> EstimatorConfig:
        return self._params.config

    @property
    def rejected(self) -> Counter[tuple[str, str]]:
        """(input kind, reason) -> messages rejected so far."""
        return Counter(self._subs.counts()[1]) if self._subs else Counter()

    @property
    def maps_published(self) -> int:
        return self.stats.maps

    @property
    def lifecycle_state(self) -> str:
        return self._state

    # -------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        cfg = self.config
        try:
            self.model_path = str(cfg.model_path or default_model_path())
        except (ResourceError, OSError) as exc:  # OSError: ament index without AMENT_PREFIX_PATH
            return self._fail_configure(f"no model file: {exc}")
        try:
            self._estimation = Estimation(
                self.model_path, self.inputs, self.stats, lambda: self.config,
                lambda: self.get_clock().now().nanoseconds, self._log, self.get_logger().error)
        except ScorerError as exc:
            return self._fail_configure(str(exc))
        map_pub = self.create_lifecycle_publisher(OccupancyGrid, "social_costmap", MAP_QOS)
        score_pub = self.create_lifecycle_publisher(Float32, "compliance", COMPLIANCE_QOS)
        self._map_pub, self._compliance_pub = map_pub, score_pub
        # its own group: with executor multi_threaded a large request does not hold up inputs
        self._service = self.create_service(GetCompliance, "get_compliance",
                                            self._on_get_compliance,
                                            callback_group=MutuallyExclusiveCallbackGroup())
        self._publishers_made = [map_pub, score_pub]
        self._subs = self._subscribe()
        self._scheduler = MapScheduler(self._cycle, lambda: self.inputs.version,
                                       1.0 / cfg.rate_hz)
        w, h = cfg.grid_cells
        info = self._estimation.describe()
        self.get_logger().info(
            f"{NODE_NAME} configured: model '{self.model_path}' ({info.get('backend')} kernel, "
            f"{info.get('process')}), grid {cfg.grid_mode} {w * cfg.resolution:g} x "
            f"{h * cfg.resolution:g} m at {cfg.resolution:g} m/cell ({w} x {h} cells), heading "
            f"{cfg.heading_mode}, up to {cfg.rate_hz:g} Hz, frame "
            f"{repr(cfg.frame_id) if cfg.frame_id else 'from the first input'}, interactions "
            f"{'inferred unless given' if cfg.infer_interactions else 'only when given'}")
        self._state = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def _fail_configure(self, reason: str) -> TransitionCallbackReturn:
        self._configure_error = f"cannot load the model: {reason}" \
            if "model" not in reason else reason
        self.get_logger().error(f"configure failed: {self._configure_error}")
        self._teardown()
        return TransitionCallbackReturn.FAILURE

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)  # activates the lifecycle publishers
        self._state = "active"
        assert self._scheduler is not None
        self._first_placeholder()
        self._scheduler.activate()
        self.get_logger().info("active: publishing costmaps")
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._scheduler is not None:
            self._scheduler.deactivate()
        self._state = "inactive"
        self.get_logger().info("inactive: no costmaps, the service refuses requests")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        self._state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        """Undo configure (safe to call in any state, and more than once)."""
        if self._scheduler is not None:
            self._scheduler.stop()
            self._scheduler = None
        if self._subs is not None:
            self._subs.destroy()
            self._subs = None
        for pub in self._publishers_made:
            self.destroy_lifecycle_publisher(pub)
        self._publishers_made = []
        if self._service is not None:
            self.destroy_service(self._service)
            self._service = None
        if self._estimation is not None:
            self._estimation.close()
            self._estimation = None
        self._state = "unconfigured"

    def destroy_node(self) -> None:
        self._teardown()
        super().destroy_node()

    # ----------------------------------------------------------------- inputs
    def _subscribe(self) -> InputSubscriptions:
        subs = InputSubscriptions(self, self.inputs, lambda: self.config, self._on_input,
                                  self._log)

        def poses(what: str) -> Any:
            return lambda m: pose_array_to_entities(m, what)

        subs.add(PoseArray, "people", PEOPLE, poses("people"))
        subs.add(PoseArray, "objects", OBJECTS, poses("objects"), latched_too=True)
        subs.add(PolygonStamped, "room", ROOM, lambda m: polygon_to_room(m, "room"),
                 latched_too=True)
        subs.add(PoseStamped, "robot_pose", ROBOT,
                 lambda m: pose_stamped_to_xyyaw(m, "robot_pose"))
        subs.add(Int32MultiArray, "interactions", INTERACTIONS,
                 lambda m: Stamped(interactions_from_msg(m), "", 0))
        return subs

    def _on_input(self, kind: str) -> None:
        self.stats.input_changed(time.monotonic())
        scheduler = self._scheduler
        if scheduler is not None:
            scheduler.notify()

    # ---------------------------------------------------------------- the map
    def _cycle(self, should_stop: Any) -> bool:
        """Make and publish one map (the scheduler's thread); False when abandoned."""
        est = self._estimation
        if est is None:
            return True
        self._last_version = self.inputs.version
        try:
            made = est.make_map(should_stop)
        except Cancelled:
            self.stats.map_abandoned()
            return False
        except InputError as exc:
            self._no_map(exc)
            return True
        except SceneError as exc:
            self.stats.map_failed(time.monotonic(), "scene", str(exc))
            self._log("map/scene", f"costmap not updated, unusable scene: {exc}")
            return True
        except Exception as exc:  # noqa: BLE001 - keep serving whatever goes wrong in a cycle
            self.stats.map_failed(time.monotonic(), "error", f"{type(exc).__name__}: {exc}")
            self._log("map/error", f"costmap not updated: {type(exc).__name__}: {exc}",
                      level="error")
            return True
        if self._state != "active":
            return True  # deactivated while it was computed
        snap, result = made.snapshot, made.result
        self._map_pub.publish(costmap_to_occupancy_grid(
            result.costmap.capped(self.config.max_cost), snap.frame_id, snap.data_stamp_ns))
        self._last_map = (made.grid, snap.frame_id)
        self._cleared = False
        if result.robot_score is not None:
            self._compliance_pub.publish(Float32(data=result.robot_score))
        now = time.monotonic()
        latency_s = (time.monotonic_ns() - snap.latest_arrival_ns) * 1e-9
        self.stats.map_done(now, result.compute_s, latency_s)
        self.get_logger().debug(
            f"costmap {made.grid.width}x{made.grid.height} in {1e3 * result.compute_s:.1f} ms, "
            f"input-to-costmap latency {1e3 * latency_s:.1f} ms ({len(made.scene.humans)} "
            f"people, {len(made.scene.objects)} objects)")
        self._log_stats(now)
        return True

    def _no_map(self, exc: InputError) -> None:
        """No map can be made from the inputs: say why, and never leave a stale map latched."""
        self.stats.map_failed(time.monotonic(), exc.kind, str(exc))
        if exc.kind == "missing":  # normal while publishers start: info, not warning
            self._log("map/missing", f"no costmap yet: {exc}", level="info")
        else:
            self._log(f"map/{exc.kind}", f"costmap not updated: {exc}")
        if exc.kind == "stale" and self._last_map is not None and not self._cleared:
            grid, frame = self._last_map
            self._publish_placeholder(grid, frame)
            self._cleared = True
            self.get_logger().warning(f"inputs are stale ({exc}): the last costmap was replaced "
                                      "by one with no social cost (all 0) until fresh inputs "
                                      "arrive")

    def _publish_placeholder(self, grid: GridGeometry, frame: str) -> None:
        if self._state == "active" and frame:
            self._map_pub.publish(costmap_to_occupancy_grid(
                Costmap.uniform(grid, FREE), frame, self.get_clock().now().nanoseconds))

    def _first_placeholder(self) -> None:
        """At activation, before any map: one with no social cost, so Nav2 need not wait."""
        if self._last_map is not None:
            return
        cfg = self.config
        frame = cfg.frame_id or (self.inputs.frame_id or "")
        if not frame:
            self.get_logger().info("no placeholder map at activation: the frame is not known "
                                   "until the first input (set frame_id to publish one at once)")
            return
        robot = None
        try:
            robot = self.inputs.snapshot(0, 0.0, need_robot=True).robot
        except InputError:
            pass
        self._publish_placeholder(grid_for(cfg, robot or (0.0, 0.0, 0.0)), frame)

    def _log_stats(self, now: float) -> None:
        if now - self._stats_at < STATS_PERIOD_S:
            return
        s = self.stats.summary(now)
        n = int(s["maps"]) - self._stats_count
        self.get_logger().info(
            f"{n} costmaps in the last {now - self._stats_at:.0f} s; compute median "
            f"{s['compute_p50_ms']:.0f} ms (p95 {s['compute_p95_ms']:.0f}); input-to-costmap "
            f"latency median {s['latency_p50_ms']:.0f} ms (p95 {s['latency_p95_ms']:.0f}); "
            f"{self.stats.abandoned} maps abandoned so far (overtaken by newer inputs)")
        self._stats_at, self._stats_count = now, int(s["maps"])

    # ---------------------------------------------------------------- service
    def _on_get_compliance(self, request: Any, response: Any) -> Any:
        if self._state != "active":
            return fill_response(response, False, f"the estimator is {self._state} (lifecycle): "
                                                  "no scores until it is activated")
        cap = self.config.max_service_poses
        if len(request.poses) > cap:
            return fill_response(response, False, f"{len(request.poses)} poses asked for, more "
                                                  f"than max_service_poses ({cap}); split the "
                                                  "request")
        try:
            frames, poses = poses_from_request(request)
        except AdapterError as exc:
            return fill_response(response, False, f"bad request: {exc}")
        if len(poses) == 0:
            return fill_response(response, True, "no poses")
        est = self._estimation
        if est is None:
            return fill_response(response, False, "the estimator is not configured")
        try:
            scores = est.score(poses, frames)
        except InputError as exc:
            why = "no scene yet: " if exc.kind in ("missing", "stale") else ""
            return fill_response(response, False, f"{why}{exc}")
        except SceneError as exc:
            return fill_response(response, False, f"the current scene is unusable: {exc}")
        except Exception as exc:  # noqa: BLE001 - answer, do not crash the service thread
            return fill_response(response, False, f"scoring failed: {type(exc).__name__}: {exc}")
        return fill_response(response, True, "", scores)

    # ------------------------------------------------------------- parameters
    def _on_parameters(self, old: EstimatorConfig, new: EstimatorConfig,
                       names: set[str]) -> None:
        if self._estimation is not None:
            self._estimation.reconfigured(chunk_changed=new.chunk != old.chunk)
        if self._scheduler is not None:
            self._scheduler.set_period(1.0 / new.rate_hz)
        self.inputs.touch()  # recompute with the new settings
        self._on_input("parameters")
        self.get_logger().info("parameters changed: " + ", ".join(
            f"{n}={getattr(new, n)!r}" for n in sorted(names)))

    # ------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        cfg = self.config
        if self._state == "active":
            try:  # a stale or missing input stops maps without a cycle noticing: check here
                self.inputs.snapshot(self.get_clock().now().nanoseconds, cfg.max_input_age_s,
                                     cfg.needs_robot)
            except InputError as exc:
                self._no_map(exc)
        accepted, rejected, arrivals = self._subs.counts() if self._subs else ({}, {}, {})
        kinds = (PEOPLE, OBJECTS, ROOM, ROBOT, INTERACTIONS)
        ages = {k: (now - arrivals[k]) if k in arrivals else None for k in kinds}
        used = (PEOPLE, OBJECTS, ROOM) + ((ROBOT,) if cfg.needs_robot else ())
        model = self._estimation.describe() if self._estimation is not None else {}
        statuses = assess(now, self._state, cfg, self.stats, ages, rejected, model, used)
        self._diag_pub.publish(statuses_to_diagnostic_array(
            statuses, self.get_fully_qualified_name().lstrip("/"),
            self.get_clock().now().nanoseconds))


def make_executor(kind: str) -> Any:
    """The executor named by the ``executor`` parameter.

    Measured with `sngnn soak` at 100 Hz inputs (docs/node.md): the single-threaded
    executor costs the node process about a quarter of the CPU of a 2-thread
    MultiThreadedExecutor. rclpy's experimental EventsExecutor made no map at all
    and spun a core with this node, so it is not offered.
    """
    if kind == "multi_threaded":
        return MultiThreadedExecutor(num_threads=2)
    return SingleThreadedExecutor()


def main(args: list[str] | None = None) -> int:
    """Entry point of the `estimator` executable; returns the exit status."""
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = SocialCostmapNode()
        executor = make_executor(node.config.executor)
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

