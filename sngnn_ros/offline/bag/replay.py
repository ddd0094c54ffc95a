"""The node's work on a bag's clock, without ROS and without threads.

`Replay.run(messages)` takes the bag's messages in receive order and yields what
the node publishes when the bag is played into it (``ros2 bag play --clock``,
``use_sim_time: true``) and nothing is late:

- **the clock** is the bag's receive (log) time. Its first value is the node's
  first ``/clock``: a jump ahead from 0 (`ClockJumps`: for ``max_input_age_s`` the
  last map is not emptied by stale inputs); with ``global_frame`` set, the
  placeholder map of activation (no social cost) is published then;
- **inputs** go through the node's own per-message code: `RobotInputs` (adapters,
  transforms into ``global_frame``, trackers, the stamp rules of issue 37) and
  `InputIntake` (stored in `SceneInputs`, judged on this clock, counted by reason);
  ``/tf`` and ``/tf_static`` fill the node's in-memory transform source;
- **timers**, as the node's on its ROS clock: the robot pose from tf every 50 ms
  (``robot_pose_source: tf``), and every second the stale-input check, the tracks
  that timed out and ``/diagnostics``. Both fire at the first ``/clock``, before
  the first message; after that a timer due at a time runs after the messages
  received at that time (a player publishes ``/clock`` past a message's time only
  after the message);
- **maps**: whenever an input changed, at most ``rate_hz`` times per second of
  this clock (the node's `MapScheduler`, on its clock instead of the wall's),
  made by `Estimation.prepare_map` and scored by a `MapPool` (`MapItem` holds the
  future); stale or missing rooms replace the last map by one with no social cost
  once, as the node does.

Times [ns] on the bag's clock; ``now`` of the map statistics [s] on it too.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from ...core.costmap import FREE, Costmap
from ...core.map_room import DerivedRoom, RoomError
from ...core.scene import SceneError
from ...estimator.clock import ClockJumps
from ...estimator.estimation import Estimation, PreparedMap, published
from ...estimator.frames import FrameTransformer, InMemoryTransformSource, normalize_frame
from ...estimator.health import MapStats
from ...estimator.intake import InputIntake
from ...estimator.map_rooms import MapRooms
from ...estimator.node_config import EstimatorConfig
from ...estimator.pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InputError,
    SceneInputs,
    Stamped,
    grid_for,
)
from ...estimator.publishing import LastMap, node_statuses
from ...estimator.scorer import MapResult
from ...msg_adapters import AdapterError, interactions_from_msg
from ...msg_adapters.diagnostics import statuses_to_diagnostic_array
from ...msg_adapters.markers import scene_markers
from ...msg_adapters.occupancy_grid import (
    costmap_to_occupancy_grid,
    grid_of_map_info,
    occupancy_grid_to_map,
)
from ...msg_adapters.transforms import transform_stamped_to_2d
from ...ros.wiring import RobotInputs
from .maps import MapPool, PoolScorer
from .source import GROUPS, MAP, TopicPlan, topics_for

__all__ = ["NODE_NAME", "Copy", "MapItem", "Message", "Replay", "Report"]

NODE_NAME = "sngnn_estimator"
ROBOT_TF_PERIOD_NS = 50_000_000  # the node's ROBOT_TF_PERIOD_S
DIAGNOSTICS_PERIOD_NS = 1_000_000_000  # the node's DIAGNOSTICS_PERIOD_S


@dataclass(frozen=True)
class Copy:
    """A message of the bag, copied into the output as it was."""

    conn: Any  # rosbags Connection
    log_ns: int
    raw: bytes


@dataclass(frozen=True)
class Message:
    """A message the node publishes, built."""

    topic: str  # the node's name: social_costmap, /diagnostics, ...
    log_ns: int
    msg: Any


@dataclass
class MapItem:
    """A map being scored: published at `log_ns`, stamped `stamp_ns` (the newest input)."""

    log_ns: int
    stamp_ns: int
    ready: PreparedMap
    future: Any  # concurrent.futures.Future[MapResult]


class Report:
    """Warnings by key: the first of each is shown (``show``), all are counted."""

    def __init__(self, show: Callable[[str], None]) -> None:
        self._show = show
        self.counts: Counter[str] = Counter()
        self.first: dict[str, str] = {}

    def __call__(self, key: str, message: str, level: str = "warning") -> None:
        self.counts[key] += 1
        if key not in self.first:
            self.first[key] = message
            if level != "info":
                self._show(message)


class Replay:
    """See the module docstring.

    Args:
        cfg: the node's configuration (`options.bag_config`).
        pool: scores the maps.
        classes: builds the published messages (`types.RosbagsClasses`).
        report: where warnings go (counted by key).
    """

    def __init__(self, cfg: EstimatorConfig, pool: MapPool, classes: Any, report: Report,
                 model_path: str) -> None:
        self.cfg = cfg
        self.pool = pool
        self.classes = classes
        self.report = report
        self.clock_ns = 0
        self.inputs = SceneInputs(cfg.target_frame)
        self.stats = MapStats()
        self.jumps = ClockJumps()
        self.tf = InMemoryTransformSource(latest_common_time=True)  # tf2's latest
        self.transformer = FrameTransformer(self.tf, cfg.target_frame, cfg.transform_tolerance) \
            if cfg.target_frame else None
        self.wired = RobotInputs(cfg, self.transformer, self.inputs, self.now_ns, lambda: cfg,
                                 import_types=False)
        self.wired.person_errors = self._person_errors
        self.intake = InputIntake(self.inputs, lambda: cfg, self._changed, report, self.now_ns)
        self.est = Estimation(model_path, self.inputs, self.stats, lambda: cfg, self.now_ns,
                              report, lambda msg: report("scorer", msg),
                              scorer_factory=lambda _cfg: PoolScorer(pool))
        if cfg.room_source == "map":  # derived at once, on this thread: the same every run
            self.est.rooms = MapRooms(self.inputs, cfg.room_settings, self.now_ns,
                                      self._room_derived, name=cfg.map_topic, inline=True)
        self._handlers: dict[str, Callable[[Any], None]] = {}
        self._pending_since: int | None = None  # clock when inputs changed since the last map
        self._last_start = -(1 << 62)
        self._period_ns = round(1e9 / cfg.rate_hz)
        self._last_map = LastMap()
        self._next_tf = self._next_diag = 0
        self.late = 0  # messages received earlier than the clock (a bag out of order)

    def now_ns(self) -> int:
        return self.clock_ns

    def _room_derived(self, seconds: float, error: RoomError | None,
                      fallback: DerivedRoom | None) -> None:
        """room_source map: a derivation that found no room is reported, as the node logs it."""
        if error is not None:
            self.report("room/map", f"no room from the map '{self.cfg.map_topic}': {error}" + (
                f"; the room is the fallback, a {self.cfg.room_settings.fallback_m:g} m square "
                "around the robot cut by the map's walls" if fallback else ""))

    # ------------------------------------------------------------------- topics
    def plan(self, remaps: dict[str, str]) -> TopicPlan:
        """The topics read (`source.topics_for`), each given its handler."""
        plan = topics_for(self.cfg, self.wired, remaps)
        feed, w = self.intake.feed, self.wired
        by_kind: dict[str, Callable[[Any], None]] = {
            PEOPLE: lambda m: feed(PEOPLE, m, w.people),
            OBJECTS: lambda m: feed(OBJECTS, m, w.objects),
            ROOM: lambda m: feed(ROOM, m, w.room),
            ROBOT: lambda m: feed(ROBOT, m, w.robot),
            INTERACTIONS: lambda m: feed(INTERACTIONS, m,
                                         lambda x: Stamped(interactions_from_msg(x), "", 0)),
            GROUPS: lambda m: feed(INTERACTIONS, m, w.group),
            MAP: lambda m: feed(MAP, m, self._on_map),
            "tf": lambda m: self._on_tf(m, False),
            "tf_static": lambda m: self._on_tf(m, True),
        }
        self._handlers = {topic: by_kind[read.kind] for topic, read in plan.reads.items()}
        return plan

    def _person_errors(self, errors: list[Any]) -> None:
        for err in errors:
            self.intake.reject(PEOPLE, f"frame_{err.reason}", str(err))

    def _on_tf(self, msg: Any, static: bool) -> None:
        for t in msg.transforms:
            try:
                self.tf.set_transform(t.header.frame_id, t.child_frame_id,
                                      transform_stamped_to_2d(t), static=static)
            except (AdapterError, ValueError) as exc:
                self.report("tf", f"a transform of /tf{'_static' if static else ''} was not "
                            f"used: {exc}")

    def _on_map(self, msg: Any) -> None:
        """The building map (the node's `_on_map`): the rooms' map; grid_mode map's grid."""
        frame = normalize_frame(msg.header.frame_id)
        scene_frame = self.cfg.target_frame or self.inputs.frame_id
        if scene_frame and frame != scene_frame:
            raise InputError("frame_invalid", f"the map is in '{frame}', the scene in "
                             f"'{scene_frame}': grid_mode 'map' and room_source 'map' need "
                             "the map in global_frame")
        if self.est.rooms is not None:
            self.est.rooms.set_map(occupancy_grid_to_map(msg), frame)
        if self.cfg.grid_mode == "map":
            self.est.map_grid = grid_of_map_info(msg.info)
        self.inputs.touch()

    def _changed(self, kind: str) -> None:
        """An input changed (the node's `_on_input`): a map is due."""
        self.stats.input_changed(self.clock_ns * 1e-9)
        if self._pending_since is None:
            self._pending_since = self.clock_ns

    # --------------------------------------------------------------------- time
    def run(self, messages: Iterable[tuple[Any, int, bytes, Any]]) -> Iterator[Any]:
        """`Copy`, `Message` and `MapItem` items in the order of their times (module doc)."""
        started = False
        for conn, log_ns, raw, msg in messages:
            if not started:
                yield from self._start(log_ns)
                started = True
            if log_ns < self.clock_ns:
                self.late += 1
                log_ns = self.clock_ns
            yield from self._advance(log_ns)
            self.clock_ns = log_ns
            yield Copy(conn, log_ns, raw)
            handler = self._handlers.get(conn.topic)
            if handler is not None and msg is not None:
                handler(msg)
        due = self._map_due()
        if started and due is not None:  # the map of the last inputs (the node makes it)
            yield from self._advance(due + 1)

    def _start(self, t0: int) -> Iterator[Any]:
        """The first /clock: a jump ahead from 0; the placeholder of activation."""
        self.clock_ns = t0
        self.jumps.jumped(t0, t0, self.cfg.max_input_age_s, t0 * 1e-9)
        room = self.cfg.room_points
        if room is not None:  # the configured room, until a `room` message replaces it
            self.inputs.put(ROOM, Stamped(room, self.cfg.target_frame, 0), t0)
            self.intake.given(ROOM, t0)
        if self.cfg.target_frame:
            try:  # as the node: none for grid_mode 'map' (no map yet) or 'room' without one
                grid = grid_for(self.cfg, (0.0, 0.0, 0.0), None, room)
            except InputError:
                grid = None
            if grid is not None:
                yield self._placeholder(grid, self.cfg.target_frame)
        # the timers were created at clock 0: both are due at the first /clock, which the
        # player publishes before its first message; then on their grid
        self._next_tf = self._next_diag = t0
        yield from self._advance(t0 + 1)

    def _map_due(self) -> int | None:
        if self._pending_since is None:
            return None
        return max(self._pending_since, self._last_start + self._period_ns)

    def _advance(self, until_ns: int) -> Iterator[Any]:
        """Every timer and map due before `until_ns`, in time order."""
        while True:
            events = [(self._next_diag, 1), (self._map_due(), 2)]
            if self.cfg.robot_pose_source == "tf":
                events.append((self._next_tf, 0))
            when, what = min((t, k) for t, k in events if t is not None)
            if when >= until_ns:
                return
            self.clock_ns = max(self.clock_ns, when)
            if what == 0:
                if self.tf.frames():  # before any /tf the node's lookup fails: not counted
                    self.intake.feed(ROBOT, None, self.wired.robot_from_tf)
                self._next_tf = _next_tick(when, ROBOT_TF_PERIOD_NS)
            elif what == 1:
                yield from self._diagnostics()
                self._next_diag = _next_tick(when, DIAGNOSTICS_PERIOD_NS)
            else:
                yield from self._map()

    # --------------------------------------------------------------------- maps
    def _map(self) -> Iterator[Any]:
        """One map cycle at the clock (the node's `_cycle`)."""
        self._pending_since = None
        self._last_start = self.clock_ns
        try:
            ready = self.est.prepare_map()
        except InputError as exc:
            yield from self._no_map(exc)
            return
        except (SceneError, ValueError) as exc:
            self.stats.map_failed(self.clock_ns * 1e-9, "scene", str(exc))
            self.report("map/scene", f"costmap not updated, unusable scene: {exc}")
            return
        stamp = ready.snapshot.data_stamp_ns or self.clock_ns
        self._last_map.published(ready.grid, ready.snapshot.frame_id)
        yield MapItem(self.clock_ns, stamp, ready, self.pool.submit(ready.job))

    def _no_map(self, exc: InputError) -> Iterator[Any]:
        """No map from the inputs (the node's `_no_map`): the last one is emptied once."""
        now = self.clock_ns
        self.stats.map_failed(now * 1e-9, exc.kind, str(exc))
        if exc.kind == "missing":
            self.report(f"map/{exc.kind}", f"no costmap yet: {exc}", level="info")
        elif exc.kind == "stale" and self.jumps.settling(now):
            return
        else:
            self.report(f"map/{exc.kind}", f"costmap not updated at {now * 1e-9:.3f} s: {exc}")
        empty = self._last_map.replace(exc.kind)
        if empty is not None:
            yield self._placeholder(*empty)

    def _placeholder(self, grid: Any, frame: str) -> Message:
        return Message("social_costmap", self.clock_ns, costmap_to_occupancy_grid(
            Costmap.uniform(grid, FREE), frame, self.clock_ns, self.classes))

    def map_messages(self, item: MapItem, result: MapResult) -> list[Message]:
        """What the node publishes for a made map: costmap, markers, compliance."""
        snap, c, at = item.ready.snapshot, self.classes, item.log_ns
        self.stats.map_done(at * 1e-9, result.compute_s, 0.0)
        out = [Message("social_costmap", at, costmap_to_occupancy_grid(
            published(result.costmap, self.cfg), snap.frame_id, item.stamp_ns, c))]
        if self.cfg.markers:
            out.append(Message("social_markers", at, scene_markers(
                item.ready.scene, snap.frame_id, item.stamp_ns, snap.interactions is not None,
                snap.robot, classes=c)))
        if result.robot_score is not None:
            out.append(Message("compliance", at,
                               c("std_msgs/msg/Float32")(data=float(result.robot_score))))
        return out

    # -------------------------------------------------------------- diagnostics
    def _diagnostics(self) -> Iterator[Any]:
        """The node's 1 Hz timer: stale inputs, timed-out tracks, /diagnostics."""
        cfg, now = self.cfg, self.clock_ns
        try:
            self.inputs.snapshot(now, cfg.max_input_age_s, cfg.needs_robot)
        except InputError as exc:
            yield from self._no_map(exc)
        if not self.jumps.settling(now):
            for kind, item in self.wired.expired():
                try:
                    self.inputs.put(kind, item, now, cfg.max_input_age_s)
                except InputError:
                    continue
                self._changed(kind)
        statuses = node_statuses(now * 1e-9, "active", cfg, self.stats, self.intake.counts(),
                                 now, self.pool.describe(), self.jumps, True, self.est.rooms,
                                 self.transformer)
        yield Message("/diagnostics", now, statuses_to_diagnostic_array(
            statuses, NODE_NAME, now, self.classes))


def _next_tick(now_ns: int, period_ns: int) -> int:
    """The next time after `now_ns` on a timer's grid (a timer created at clock 0)."""
    return (now_ns // period_ns + 1) * period_ns

