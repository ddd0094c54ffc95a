"""The `sngnn_estimator` node: scene topics in, a social costmap and compliance scores out.

A managed (lifecycle) node, as Nav2 expects, that composes small parts:

- `sngnn_ros.ros.params.NodeParameters`: the declared parameters and the
  current `EstimatorConfig`;
- `sngnn_ros.ros.inputs.InputSubscriptions`: messages -> `SceneInputs`
  (adapters in `sngnn_ros.msg_adapters`), rejections counted by reason;
- `sngnn_ros.ros.wiring.RobotInputs`: the configured people/objects types,
  robot pose source and tf2 transforms into ``global_frame`` (trackers for
  people_msgs, hri, detection3d);
- `sngnn_ros.estimator.scheduler.MapScheduler`: a thread that makes a map whenever the
  inputs changed, at most ``rate_hz`` times a second, and drops maps that
  newer inputs overtook;
- `sngnn_ros.estimator.estimation.Estimation`: bounded scenes from the latest inputs,
  and the network (`sngnn_ros.estimator.scorer`), in a worker process of its own by
  default, so that message handling can never starve inference;
- `sngnn_ros.estimator.health`: the statuses published on ``/diagnostics`` at 1 Hz.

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

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import ClockChange, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.executors import (
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Float32, Int32MultiArray
from visualization_msgs.msg import MarkerArray

from sngnn_interfaces.srv import GetCompliance
from sngnn_ros.msg_adapters import (
    AdapterError,
    Stamped,
    costmap_to_occupancy_grid,
    fill_response,
    interactions_from_msg,
    pose_stamps_from_request,
    poses_from_request,
)
from sngnn_ros.msg_adapters.diagnostics import statuses_to_diagnostic_array
from sngnn_ros.msg_adapters.markers import scene_markers
from sngnn_ros.msg_adapters.occupancy_grid import (
    grid_of_map_info,
    occupancy_grid_to_map,
    occupancy_grid_update_to_update,
)
from sngnn_ros.msg_adapters.registry import MessagePackageMissing, map_update_type

from ..core.costmap import FREE, Costmap, GridGeometry
from ..core.map_room import DerivedRoom, RoomError
from ..core.resources import ResourceError, default_model_path
from ..core.scene import SceneError
from ..estimator.clock import JUMP_AHEAD_S, JUMP_BACK_S, ClockJumps
from ..estimator.estimation import Estimation, published
from ..estimator.frames import FrameError, FrameTransformer, TransformSource, normalize_frame
from ..estimator.health import InputTally, MapStats
from ..estimator.map_patch import MapUpdateError
from ..estimator.map_rooms import MapRooms
from ..estimator.node_config import MAX_CELLS, EstimatorConfig
from ..estimator.pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InputError,
    SceneInputs,
    grid_for,
)
from ..estimator.publishing import LastMap, node_statuses
from ..estimator.scheduler import MapScheduler
from ..estimator.scorer import Cancelled, ScorerError
from .entry import init_ros, run_node
from .inputs import InputSubscriptions
from .params import NodeParameters, ParameterError
from .qos import COMPLIANCE_QOS, INPUT_QOS, LATCHED_INPUT_QOS, MAP_QOS, MAP_UPDATES_QOS
from .tf_source import Tf2Unavailable, open_transform_source
from .throttle import ThrottledLog
from .wiring import RobotInputs

__all__ = ["COMPLIANCE_QOS", "INPUT_QOS", "LATCHED_INPUT_QOS", "MAP_QOS", "NODE_NAME",
           "SocialCostmapNode", "StartupError", "main"]

NODE_NAME = "sngnn_estimator"
STATS_PERIOD_S = 10.0  # period of the timing summary in the log [s]
DIAGNOSTICS_PERIOD_S = 1.0
ROBOT_TF_PERIOD_S = 0.05  # robot_pose_source 'tf': how often the pose is looked up [s]
MAP_UPDATES = "map_updates"  # the input kind of <map_topic>_updates (map_subscribe_updates)
_OPEN_TF2 = object()  # default of `transform_source`: tf2_ros when it can be imported


class StartupError(RuntimeError):
    """The node cannot start (bad model file or configuration); the message says why."""


class SocialCostmapNode(LifecycleNode):
    """Publishes `social_costmap` and `compliance`, serves `get_compliance` (see module doc).

    Args:
        transform_source: where transforms come from: by default tf2_ros when it
            can be imported (else none: single-frame behaviour); tests pass a
            `sngnn_ros.estimator.frames.InMemoryTransformSource`, or None for "no tf2".
        kwargs: for rclpy's node (context, namespace, parameter_overrides, ...).

    Raises:
        StartupError: with ``autostart``, the model cannot be loaded, a parameter is
            invalid, a configured message package is missing, or the configuration
            needs tf2 and there is none.
    """

    def __init__(self, transform_source: Any = _OPEN_TF2, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._transform_source_arg = transform_source
        self._log = ThrottledLog(self.get_logger())
        try:
            self._params = NodeParameters(self, self._on_parameters)
        except ParameterError as exc:
            super().destroy_node()  # nothing of ours exists yet
            raise StartupError(str(exc)) from exc
        cfg = self.config
        self.inputs = SceneInputs(cfg.target_frame)
        self.stats = MapStats()
        self._state = "unconfigured"
        self._last_version = -1  # inputs version the latest map started from
        self._stats_at, self._stats_count = time.monotonic(), 0
        self._configure_error = ""
        self._estimation: Estimation | None = None
        self._last_map = LastMap()  # its grid and frame; replaced by a placeholder?
        self._scheduler: MapScheduler | None = None
        self._subs: InputSubscriptions | None = None
        self.robot_inputs: RobotInputs | None = None
        self.transformer: FrameTransformer | None = None
        self._robot_timer: Any = None
        self._map_update_msg: Any = None  # map_msgs/OccupancyGridUpdate when configured
        self._publishers_made: list[Any] = []  # made by configure
        self._service: Any = None
        self.model_path = ""
        self.clock_jumps = ClockJumps()
        self._rewinds = 0  # jumps back handled so far: a map begun before one is not published
        self._placeholder_due = False  # activated at clock 0 (sim time before /clock)
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(seconds=JUMP_AHEAD_S),
                          min_backward=Duration(seconds=-JUMP_BACK_S)),
            post_callback=self._on_clock_jump)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        if cfg.autostart:
            try:
                if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                    raise StartupError(self._configure_error or "configure failed")
                if not self.context.ok():  # SIGTERM during configure: no exception by itself
                    raise StartupError("shut down during start-up")
                self.trigger_activate()
            except BaseException:  # Ctrl-C included: stop the inference process, then raise
                self.destroy_node()
                raise

    @property
    def config(self) -> EstimatorConfig:
        return self._params.config

    @property
    def rejected(self) -> Counter[tuple[str, str]]:
        """(input kind, reason) -> messages rejected so far."""
        return Counter(self._subs.counts().rejected) if self._subs else Counter()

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
                lambda: self.get_clock().now().nanoseconds, self._log, self.get_logger().error,
                abort=lambda: not self.context.ok())
        except ScorerError as exc:
            return self._fail_configure(str(exc))
        try:
            tf_note = self._open_frames(cfg)
            self.robot_inputs = RobotInputs(cfg, self.transformer, self.inputs,
                                            lambda: self.get_clock().now().nanoseconds,
                                            lambda: self.config)
            # map_msgs is imported only when updates are asked for (an optional package)
            self._map_update_msg = map_update_type() \
                if cfg.room_source == "map" and cfg.map_subscribe_updates else None
        except (Tf2Unavailable, MessagePackageMissing, ValueError) as exc:
            return self._fail_configure(str(exc), model=False)
        map_pub = self.create_lifecycle_publisher(OccupancyGrid, "social_costmap", MAP_QOS)
        score_pub = self.create_lifecycle_publisher(Float32, "compliance", COMPLIANCE_QOS)
        self._map_pub, self._compliance_pub = map_pub, score_pub
        # its own group: with executor multi_threaded a large request does not hold up inputs
        self._service = self.create_service(GetCompliance, "get_compliance",
                                            self._on_get_compliance,
                                            callback_group=MutuallyExclusiveCallbackGroup())
        self._markers_pub = self.create_lifecycle_publisher(MarkerArray, "social_markers",
                                                            MAP_QOS)
        self._publishers_made = [map_pub, score_pub, self._markers_pub]
        if cfg.room_source == "map":  # the room the robot is in, from the building map
            self._estimation.rooms = MapRooms(self.inputs, cfg.room_settings,
                                              lambda: self.get_clock().now().nanoseconds,
                                              self._room_derived, name=cfg.map_topic)
        self._subs = self._subscribe()
        room = cfg.room_points
        if room is not None:  # the configured room, until a `room` message replaces it
            now_ns = self.get_clock().now().nanoseconds
            self.inputs.put(ROOM, Stamped(room, cfg.target_frame, 0), now_ns)
            self._subs.given(ROOM, now_ns)
        self._scheduler = MapScheduler(self._cycle, lambda: self.inputs.version,
                                       1.0 / cfg.rate_hz)
        w, h = cfg.grid_cells
        info = self._estimation.describe()
        mode = (f"auto (the room's grid up to {cfg.room_grid_max_cells} cells, else the window)"
                if cfg.grid_mode == "auto" else cfg.grid_mode)
        self.get_logger().info(
            f"{NODE_NAME} configured: model '{self.model_path}' ({info.get('backend')} kernel, "
            f"{info.get('process')}), grid {mode} {w * cfg.resolution:g} x "
            f"{h * cfg.resolution:g} m at {cfg.resolution:g} m/cell ({w} x {h} cells), heading "
            f"{cfg.heading_mode}, up to {cfg.rate_hz:g} Hz, frame "
            f"{repr(cfg.target_frame) if cfg.target_frame else 'from the first input'}, "
            f"interactions "
            f"{'inferred unless given' if cfg.infer_interactions else 'only when given'}; "
            f"people {cfg.people_type}, objects {cfg.objects_type}, robot pose "
            f"{cfg.robot_pose_source}; {tf_note}")
        self._state = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def _open_frames(self, cfg: EstimatorConfig) -> str:
        """Open the transform source and the transformer; what the start-up log says of tf2.

        Raises:
            Tf2Unavailable: the configuration needs transforms and there is no tf2.
            ValueError: it needs transforms and there is no global_frame.
        """
        if cfg.needs_tf and not cfg.target_frame:
            what = " and ".join(w for w, needs in (
                (f"robot_pose_source '{cfg.robot_pose_source}'", cfg.robot_pose_source == "tf"),
                (f"people_type '{cfg.people_type}'", cfg.people_type == "hri")) if needs)
            raise ValueError(f"{what} needs tf2 transforms into global_frame: set global_frame")
        source: TransformSource | None
        if self._transform_source_arg is _OPEN_TF2:
            source = open_transform_source(self, required=cfg.needs_tf)
        else:
            source = self._transform_source_arg
            if source is None and cfg.needs_tf:
                raise Tf2Unavailable("this configuration needs tf2 transforms (robot_pose_source "
                                     "'tf' or people_type 'hri') but there is no tf2")
        self.transformer = FrameTransformer(source, cfg.target_frame, cfg.transform_tolerance) \
            if cfg.target_frame else None
        if source is None:
            return ("no tf2 (tf2_ros cannot be imported): inputs are not transformed, every "
                    "input must be in the scene's frame")
        if not cfg.target_frame:
            return ("tf2 available but global_frame is '': inputs are not transformed, every "
                    "input must be in the first input's frame")
        return (f"tf2 available: inputs are transformed into '{cfg.target_frame}' "
                f"(transform_tolerance {cfg.transform_tolerance:g} s)")

    def _fail_configure(self, reason: str, model: bool = True) -> TransitionCallbackReturn:
        self._configure_error = f"cannot load the model: {reason}" \
            if model and "model" not in reason else reason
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
        """Undo configure (safe to call in any state, and more than once); bounded in time."""
        if self._scheduler is not None:
            self._scheduler.stop(timeout_s=2.0)  # abandons the map in progress
            self._scheduler = None
        if self._robot_timer is not None:
            self.destroy_timer(self._robot_timer)
            self._robot_timer = None
        if self._subs is not None:
            self._subs.destroy()
            self._subs = None
        self.robot_inputs = None
        self.transformer = None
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
        self._jump_handle.unregister()
        super().destroy_node()

    # ----------------------------------------------------------------- inputs
    def _subscribe(self) -> InputSubscriptions:
        subs = InputSubscriptions(self, self.inputs, lambda: self.config, self._on_input,
                                  self._log)
        wired = self.robot_inputs
        assert wired is not None
        wired.person_errors = self._person_errors
        subs.add(wired.people_msg, wired.people_topic, PEOPLE, wired.people)
        subs.add(wired.objects_msg, wired.objects_topic, OBJECTS, wired.objects,
                 latched_too=True)
        if self.config.room_source == "topic":
            subs.add(PolygonStamped, "room", ROOM, wired.room, latched_too=True)
        if wired.robot_msg is not None:
            subs.add(wired.robot_msg, wired.robot_topic, ROBOT, wired.robot)
        else:  # robot_pose_source tf: the latest global_frame -> robot_base_frame
            self._robot_timer = self.create_timer(
                ROBOT_TF_PERIOD_S, lambda: subs.feed(ROBOT, None, wired.robot_from_tf))
        subs.add(Int32MultiArray, "interactions", INTERACTIONS,
                 lambda m: Stamped(interactions_from_msg(m), "", 0))
        if wired.groups_msg is not None:
            subs.add(wired.groups_msg, wired.groups_topic, INTERACTIONS, wired.group)
        if self.config.grid_mode == "map" or self.config.room_source == "map":
            subs.add(OccupancyGrid, self.config.map_topic, "map", self._on_map, latched_too=True)
        if self._map_update_msg is not None:  # Nav2 StaticLayer's topic for them
            subs.add(self._map_update_msg, self.config.map_topic + "_updates", MAP_UPDATES,
                     self._on_map_update, qos=MAP_UPDATES_QOS)
        return subs

    def _person_errors(self, errors: list[FrameError]) -> None:
        """ROS4HRI persons whose person_<id> frame cannot be looked up (left out)."""
        for err in errors:
            if self._subs is not None:
                self._subs.reject(PEOPLE, f"frame_{err.reason}", str(err))

    def _on_map(self, msg: OccupancyGrid) -> None:
        """The building map: its rooms (room_source map), and for grid_mode map its geometry
        becomes the grid (the map's frame only)."""
        frame = normalize_frame(msg.header.frame_id)
        scene_frame = self.config.target_frame or self.inputs.frame_id
        if scene_frame and frame != scene_frame:
            raise FrameError(scene_frame, frame, "invalid",
                             "grid_mode 'map' and room_source 'map' need the map in "
                             "global_frame (a StaticLayer applies no tf)")
        rooms = self._estimation.rooms if self._estimation is not None else None
        if rooms is not None:
            rooms.set_map(occupancy_grid_to_map(msg), frame)  # derived on the rooms' thread
        if self.config.grid_mode != "map":
            self.inputs.touch()
            return
        grid = grid_of_map_info(msg.info)
        if grid.width * grid.height > MAX_CELLS:
            raise InputError("invalid", f"map of {grid.width} x {grid.height} cells is more than "
                                        f"{MAX_CELLS} cells")
        est = self._estimation
        if est is not None:
            est.map_grid = grid
        self.inputs.touch()
        if self._last_map.where is None and frame and self._state == "active":
            self._publish_placeholder(grid, frame)  # Nav2 need not wait for people
            self._last_map.published(grid, frame, placeholder=True)

    def _on_map_update(self, msg: Any) -> None:
        """A partial map update (map_subscribe_updates): patches the rooms' map, which
        derives the robot's room again when the update is near it (`MapRooms.update`).

        Raises:
            AdapterError: an unreadable message; InputError: refused (kind: why).
        """
        rooms = self._estimation.rooms if self._estimation is not None else None
        if rooms is None:
            return
        try:
            update = occupancy_grid_update_to_update(msg)
        except AdapterError as exc:
            rooms.refused(str(exc))
            raise
        try:
            rooms.update(update)
        except MapUpdateError as exc:  # counted as rejected map_updates (kind)
            raise InputError(exc.kind, str(exc)) from exc

    def _room_derived(self, seconds: float, error: RoomError | None,
                      fallback: DerivedRoom | None) -> None:
        """room_source map: a derivation ended (its thread); the next map uses its room."""
        if error is not None:
            topic = self.config.map_topic
            self._log("room/map", f"no room from the map '{topic}': {error}" + (
                f"; the room is the fallback, a {self.config.room_settings.fallback_m:g} m "
                "square around the robot cut by the map's walls" if fallback else ""))
        if error is None or fallback is not None:
            self.get_logger().debug(f"room derived from the map in {1e3 * seconds:.1f} ms")
            if self._subs is not None:  # the room input, though no message brought it
                self._subs.given(ROOM, self.get_clock().now().nanoseconds)
        self._on_input(ROOM)

    def _on_input(self, kind: str) -> None:
        if kind == MAP_UPDATES:
            return  # no input of a map by itself: a re-derivation's room is (_room_derived)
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
        rewinds = self._rewinds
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
            if not self.context.ok():
                return True  # shutting down: the inference process is being stopped
            self.stats.map_failed(time.monotonic(), "error", f"{type(exc).__name__}: {exc}")
            self._log("map/error", f"costmap not updated: {type(exc).__name__}: {exc}",
                      level="error")
            return True
        if self._state != "active":
            return True  # deactivated while it was computed
        if rewinds != self._rewinds:  # made from inputs of before a jump back of the clock
            self.stats.map_abandoned()
            return True
        snap, result = made.snapshot, made.result
        stamp_ns = snap.data_stamp_ns or self.get_clock().now().nanoseconds
        if not stamp_ns:
            self._log("map/clock", "costmap not published: the clock is at 0 (use_sim_time and "
                      "no /clock yet) and no input is stamped", level="info")
            return True
        try:
            self._map_pub.publish(costmap_to_occupancy_grid(
                published(result.costmap, self.config), snap.frame_id, stamp_ns))
            if self.config.markers:
                self._markers_pub.publish(scene_markers(
                    made.scene, snap.frame_id, stamp_ns, snap.interactions is not None,
                    snap.robot))
            if result.robot_score is not None:
                self._compliance_pub.publish(Float32(data=result.robot_score))
        except Exception as exc:  # noqa: BLE001 - e.g. the context shut down under Ctrl-C
            if self.context.ok():
                self._log("map/publish", f"costmap not published: {type(exc).__name__}: {exc}",
                          level="error")
            return True
        self._last_map.published(made.grid, snap.frame_id)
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
        settling = self.clock_jumps.settling(self.get_clock().now().nanoseconds)
        if exc.kind == "missing":  # normal while publishers start: info, not warning
            self._log("map/missing", f"no costmap yet: {exc}", level="info")
        elif exc.kind == "stale" and settling:  # the clock jumped ahead: not the inputs' fault
            self._log("map/settling", f"costmap kept while the inputs of the new time arrive "
                      f"(the clock jumped ahead): {exc}", level="info")
            return
        else:
            self._log(f"map/{exc.kind}", f"costmap not updated: {exc}")
        empty = self._last_map.replace(exc.kind)
        if empty is not None:
            self._publish_placeholder(*empty)
            why = "no room" if exc.kind == "room" else "inputs are stale"
            self.get_logger().warning(f"{why} ({exc}): the last costmap was replaced by one "
                                      "with no social cost (all 0) until fresh inputs arrive")

    def _publish_placeholder(self, grid: GridGeometry, frame: str) -> None:
        stamp_ns = self.get_clock().now().nanoseconds
        if self._state != "active" or not frame or not stamp_ns:  # 0: sim time, no /clock yet
            return
        try:
            self._map_pub.publish(costmap_to_occupancy_grid(
                Costmap.uniform(grid, FREE), frame, stamp_ns))
        except Exception as exc:  # noqa: BLE001 - e.g. the context shut down under Ctrl-C
            if self.context.ok():
                self._log("map/publish", f"placeholder map not published: {exc}", level="error")

    def _first_placeholder(self) -> None:
        """At activation, before any map: one with no social cost, so Nav2 need not wait."""
        self._placeholder_due = False
        if self._last_map.where is not None:
            return
        if not self.get_clock().now().nanoseconds:
            self._placeholder_due = True  # published at the first /clock (`_on_clock_jump`)
            self.get_logger().info("no placeholder map at activation: the clock is at 0 "
                                   "(use_sim_time, no /clock yet); one is published at the "
                                   "first /clock message")
            return
        cfg = self.config
        frame = cfg.target_frame or (self.inputs.frame_id or "")
        if not frame:
            self.get_logger().info("no placeholder map at activation: the frame is not known "
                                   "until the first input (set global_frame to publish one at "
                                   "once)")
            return
        robot = None
        try:
            robot = self.inputs.snapshot(0, 0.0, need_robot=True).robot
        except InputError:
            pass
        est = self._estimation
        map_grid = est.map_grid if est is not None else None
        try:  # grid_mode 'map' without a map yet, 'room' without a room (or one too large)
            grid = grid_for(cfg, robot or (0.0, 0.0, 0.0), map_grid, self.inputs.latest(ROOM))
        except InputError as exc:
            self.get_logger().info(f"no placeholder map at activation: {exc}")
            return
        self._publish_placeholder(grid, frame)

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

    # ------------------------------------------------------------------ clock
    def _on_clock_jump(self, jump: TimeJump) -> None:
        """The node's clock jumped (a looping or skipped bag): see `sngnn_ros.estimator.clock`."""
        now_ns = self.get_clock().now().nanoseconds
        done = self.clock_jumps.jumped(jump.delta.nanoseconds, now_ns,
                                       self.config.max_input_age_s, time.monotonic())
        switched = {ClockChange.ROS_TIME_ACTIVATED: " (use_sim_time switched on)",
                    ClockChange.ROS_TIME_DEACTIVATED: " (use_sim_time switched off)"}.get(
                        jump.clock_change, "")
        if done.back:
            self._rewind(now_ns)
            self.get_logger().warning(
                f"the clock {done.describe()} to {now_ns * 1e-9:.3f} s{switched} (a looping "
                "bag?): tracks, inputs and the scene of before the jump were cleared; the "
                "next maps are made from the inputs of the new time")
        else:
            self.get_logger().info(
                f"the clock {done.describe()} to {now_ns * 1e-9:.3f} s{switched}: for "
                f"max_input_age_s ({self.config.max_input_age_s:g} s) the last map is not "
                "replaced by one with no social cost, while the new time's inputs arrive")
        if self._placeholder_due and self._state == "active":
            self._first_placeholder()

    def _rewind(self, now_ns: int) -> None:
        """Forget every input of before a jump back of the clock; drop the map in progress."""
        self._rewinds += 1
        wired = self.robot_inputs
        if wired is not None:
            keep = wired.rewind()
        else:
            keep = (ROOM,)
            self.inputs.rewind(now_ns, keep)
        if self._subs is not None:
            self._subs.rewind(now_ns, keep)
        if self._estimation is not None:
            self._estimation.reconfigured(chunk_changed=False)  # the cached scene
        self._on_input("clock")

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
        wired = self.robot_inputs
        if wired is not None and len(poses):
            try:
                frames, poses = wired.poses(frames, pose_stamps_from_request(request), poses)
            except FrameError as exc:
                return fill_response(response, False, f"cannot transform the poses: {exc}")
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
        return fill_response(response, True, "", scores, self.config.cost_exponent,
                             self.config.cost_shape)

    # ------------------------------------------------------------- parameters
    def _on_parameters(self, old: EstimatorConfig, new: EstimatorConfig,
                       names: set[str]) -> None:
        if self._estimation is not None:
            self._estimation.reconfigured(chunk_changed=new.chunk != old.chunk)
            if self._estimation.rooms is not None:
                self._estimation.rooms.set_settings(new.room_settings)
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
        wired, subs = self.robot_inputs, self._subs
        now_ns = self.get_clock().now().nanoseconds
        if wired is not None and subs is not None and self._state == "active" \
                and not self.clock_jumps.settling(now_ns):  # not timed out by a jump ahead
            for kind, item in wired.expired():  # tracks that timed out without new messages
                try:
                    self.inputs.put(kind, item, self.get_clock().now().nanoseconds,
                                    cfg.max_input_age_s)
                except InputError:
                    continue  # stale anyway: the snapshot says so
                self._on_input(kind)
        tally = self._subs.counts() if self._subs else InputTally()
        est = self._estimation
        statuses = node_statuses(now, self._state, cfg, self.stats, tally, now_ns,
                                 est.describe() if est is not None else {}, self.clock_jumps,
                                 self.get_clock().ros_time_is_active,
                                 est.rooms if est is not None else None, self.transformer)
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
    if not init_ros("estimator", args):
        return 2

    def spin(node: SocialCostmapNode) -> None:
        executor = make_executor(node.config.executor)
        executor.add_node(node)
        executor.spin()

    return run_node(NODE_NAME, SocialCostmapNode, spin, (StartupError,))


if __name__ == "__main__":
    raise SystemExit(main())

