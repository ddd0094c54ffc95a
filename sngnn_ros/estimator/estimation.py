"""The estimator's work between its inputs and its outputs, without ROS.

`Estimation` owns the scorer (the network, in a worker process by default,
`sngnn_ros.estimator.scorer`) and turns the latest inputs (`SceneInputs`) into what the
node publishes or answers:

- `make_map(should_stop)`: snapshot the inputs, bound the scene to the grid
  (`sngnn_ros.estimator.bounds`), build it, add the predicted positions of the
  people who walk (`sngnn_ros.core.motion`, ``motion_horizon_s``), and have
  the scorer make the costmap and
  the score at the robot pose; `Cancelled` when ``should_stop`` turned True.
  `prepare_map` is its first half (everything up to the `MapJob`), for a caller
  that scores the job elsewhere (`sngnn bag --jobs`: in a pool of processes);
- `score(poses, frames)`: the same scene, bounded to the poses, scored at them.

Scenes are built once per (inputs version, configuration, region) and the
scorer plans each once per thread. A dead inference process is replaced
(at most every `RESTART_PERIOD_S`). Every failure is an exception with the
reason; the node decides what to log and publish.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.adaptive import AdaptiveSettings
from ..core.costmap import Costmap, GridGeometry
from ..core.motion import movers, with_predictions
from ..core.scene import Scene
from .bounds import Bounds, Region, bound_snapshot
from .health import MapStats
from .map_rooms import MapRooms
from .node_config import EstimatorConfig
from .pipeline import (
    ROBOT,
    InputError,
    SceneInputs,
    Snapshot,
    build_scene,
    grid_for,
    headings_for,
)
from .scorer import MapJob, MapResult, Scorer, ScorerError, make_scorer

__all__ = ["Estimation", "MadeMap", "PreparedMap", "RESTART_PERIOD_S", "map_job", "published"]

RESTART_PERIOD_S = 5.0  # a dead inference process is restarted at most this often [s]


@dataclass(frozen=True)
class _Prepared:
    """A scene ready to score and the key it was built for."""

    scene: Scene  # the people as given (with their velocities)
    key: tuple[int, int, Region]  # (inputs version, config generation, region)
    scored: Scene  # what the network scores: `scene` with its walkers' predicted positions
    moving: int  # people treated as moving (core.motion)
    outline: NDArray[np.float64] | None  # the room as given, when the scene's is cut


@dataclass(frozen=True)
class PreparedMap:
    """A map ready to be scored: its job, and the snapshot, scene and grid it is of."""

    job: MapJob
    snapshot: Snapshot
    scene: Scene
    grid: GridGeometry


@dataclass(frozen=True)
class MadeMap:
    """A finished map with the snapshot and the scene it was made from."""

    result: MapResult
    snapshot: Snapshot
    scene: Scene
    grid: GridGeometry


def published(costmap: Costmap, cfg: EstimatorConfig) -> Costmap:
    """The map as the node publishes it: costs shaped by ``cost_shape`` and ``cost_exponent``,
    then limited to ``max_cost``."""
    return costmap.shaped(cfg.cost_exponent, cfg.cost_shape).capped(cfg.max_cost)


def grid_region(grid: GridGeometry) -> Region:
    return Region(grid.origin_x, grid.origin_y, grid.origin_x + grid.width * grid.resolution,
                  grid.origin_y + grid.height * grid.resolution)


def map_job(key: Hashable, scene: Scene, grid: GridGeometry, cfg: EstimatorConfig,
            robot: tuple[float, float, float] | None,
            outline: NDArray[np.float64] | None = None) -> MapJob:
    """The costmap job of `scene` on `grid` as the configuration asks for it; `outline`:
    the room as given, when ``scene.room`` is it as the network learned rooms."""
    return MapJob(key, scene, grid, headings_for(cfg, robot), cfg.outside_room_cost, robot,
                  cfg.evaluation, AdaptiveSettings.for_tolerance(cfg.adaptive_tolerance),
                  outline)


class Estimation:
    """See the module docstring.

    Args:
        config: returns the current configuration.
        now_ns: the clock input stamps are judged by (the node's ROS clock) [ns].
        warn: ``warn(key, message)``, a rate-limited warning (dropped entities, bad links).
        log_error: an unthrottled error line (the inference process died / restarted).
        abort: True once the node is shutting down: a start-up or a call waiting for
            the inference process ends at once (`ScorerError`).
        scorer_factory: makes the scorer from the configuration in place of
            `make_scorer` (another model behind the same scenes and maps: the
            proxemics baseline of `sngnn navigate`); None = the network of `model_path`.

    Raises:
        ScorerError: the model cannot be loaded.
    """

    def __init__(self, model_path: str, inputs: SceneInputs, stats: MapStats,
                 config: Callable[[], EstimatorConfig], now_ns: Callable[[], int],
                 warn: Callable[[str, str], None], log_error: Callable[[str], None],
                 abort: Callable[[], bool] | None = None,
                 scorer_factory: Callable[[EstimatorConfig], Scorer] | None = None) -> None:
        self.model_path = model_path
        self.inputs = inputs
        self.stats = stats
        self._config = config
        self._now_ns = now_ns
        self._warn = warn
        self._log_error = log_error
        self._abort = abort
        self._scorer_factory = scorer_factory
        self._lock = threading.Lock()  # guards _prepared, _generation, _restart_at, _scorer
        self._prepared: _Prepared | None = None
        self._generation = 0
        self._restart_at = -float("inf")
        self._scorer: Scorer = self._new_scorer()
        self.map_grid: GridGeometry | None = None  # grid_mode 'map': the `map` topic's geometry
        self.rooms: MapRooms | None = None  # room_source 'map': the room the robot is in

    def _new_scorer(self) -> Scorer:
        cfg = self._config()
        if self._scorer_factory is not None:
            return self._scorer_factory(cfg)
        return make_scorer(self.model_path, cfg.chunk, cfg.threads or None,
                           in_process=not cfg.inference_process, abort=self._abort,
                           nearest=cfg.nearest)

    def describe(self) -> dict[str, Any]:
        """What the scorer reports: model, backend, process, pid, alive."""
        return self._scorer.describe()

    def reconfigured(self, chunk_changed: bool) -> None:
        """The configuration changed: rebuild scenes; pass a new chunk to the scorer."""
        with self._lock:
            self._prepared = None
            self._generation += 1
        if chunk_changed:
            try:
                self._scorer.set_chunk(self._config().chunk)
            except ScorerError:
                pass  # a dead process: its replacement takes the chunk from the configuration

    def close(self) -> None:
        """Stop the scorer (bounded: `ProcessScorer.close`); an abnormal exit is logged."""
        if self.rooms is not None:
            self.rooms.close()
        scorer = self._scorer
        scorer.close()
        code = getattr(scorer, "exitcode", None)
        if code not in (None, 0) and not getattr(scorer, "killed", False):
            self._log_error(f"the inference process ended with exit code {code}")

    # ------------------------------------------------------------------ scenes
    def _scene(self, snap: Snapshot, region: Region) -> _Prepared:
        cfg = self._config()
        with self._lock:
            cached, generation = self._prepared, self._generation
        key = (snap.version, generation, region)
        if cached is not None and cached.key == key:
            return cached
        bounded, dropped = bound_snapshot(snap, region, Bounds.of(cfg))
        if len(snap.room) > cfg.room_corners + 1 and len(bounded.room) != len(snap.room):
            # past SocNav1's corners (a room traced on a map); merging straight sides is silent
            self._warn("bounds/room", f"the room polygon has {len(snap.room)} points: the network "
                       f"is given {len(bounded.room)} (room_corners {cfg.room_corners}, "
                       f"room_tolerance_m {cfg.room_tolerance_m})")
        if dropped["people_over_cap"] or dropped["objects_over_cap"]:
            self.stats.dropped(dropped)
            self._warn("bounds/cap", f"scene over its caps: left out {dropped['people_over_cap']} "
                       f"people (max_people {cfg.max_people}) and {dropped['objects_over_cap']} "
                       f"objects (max_objects {cfg.max_objects}), keeping the nearest")
        scene, warnings = build_scene(bounded, cfg)
        for w in warnings:
            self._warn("interactions/range", w)
        motion = cfg.motion
        outline = snap.room if bounded.room is not snap.room else None  # cut for the network
        prepared = _Prepared(scene, key, with_predictions(scene, motion),
                             len(movers(scene, motion)), outline)
        with self._lock:
            if generation == self._generation:
                self._prepared = prepared
        return prepared

    def snapshot(self, need_robot: bool) -> Snapshot:
        """The latest inputs, checked (`InputError` with the reason)."""
        return self.inputs.snapshot(self._now_ns(), self._config().max_input_age_s, need_robot)

    def _live_scorer(self) -> Scorer:
        """The scorer; a dead inference process is replaced (at most every RESTART_PERIOD_S)."""
        with self._lock:
            scorer = self._scorer
            if scorer.describe().get("alive", True) or (self._abort and self._abort()):
                return scorer  # alive, or shutting down: no new process
            now = time.monotonic()
            if now - self._restart_at < RESTART_PERIOD_S:
                return scorer
            self._restart_at = now
        self._log_error("the inference process died; starting a new one")
        try:
            new = self._new_scorer()
        except ScorerError as exc:
            self._log_error(f"cannot restart the inference process: {exc}")
            return scorer
        with self._lock:
            self._scorer = new
        scorer.close()
        return new

    # ---------------------------------------------------------------- outputs
    def make_map(self, should_stop: Callable[[], bool] | None = None) -> MadeMap:
        """The costmap of the latest inputs.

        Raises:
            InputError, SceneError: no map possible (the reason says why).
            Cancelled: ``should_stop()`` turned True.
            ScorerError: the inference process died.
        """
        ready = self.prepare_map()
        return MadeMap(self._retrying(lambda s: s.costmap(ready.job, should_stop)),
                       ready.snapshot, ready.scene, ready.grid)

    def prepare_map(self) -> PreparedMap:
        """The job of the costmap of the latest inputs, not scored yet (`make_map`).

        Raises:
            InputError, SceneError: no map possible (the reason says why).
        """
        cfg = self._config()
        snap = self._map_snapshot(cfg)
        grid = grid_for(cfg, snap.robot, self.map_grid, snap.room)
        prep = self._scene(snap, grid_region(grid))
        self.stats.scene_people(len(prep.scene.humans), prep.moving)
        job = map_job(prep.key, prep.scored, grid, cfg, snap.robot, prep.outline)
        return PreparedMap(job, snap, prep.scene, grid)

    def _map_snapshot(self, cfg: EstimatorConfig) -> Snapshot:
        """The inputs of a map; with room_source 'map', the room is the one the robot is in
        now (`MapRooms.room_for`: never a room it has left)."""
        rooms = self.rooms
        if rooms is None:
            return self.snapshot(cfg.needs_robot)
        rooms.room_for(self.inputs.latest(ROBOT))  # raises until the robot's room is derived
        snap = self.snapshot(need_robot=True)
        return replace(snap, room=rooms.room_for(snap.robot))

    def _retrying(self, call: Callable[[Scorer], Any]) -> Any:
        """`call(scorer)`; once more on a new scorer when the inference process died in it."""
        scorer = self._live_scorer()
        try:
            return call(scorer)
        except ScorerError:
            if scorer.describe().get("alive", True):
                raise
            replacement = self._live_scorer()
            if replacement is scorer:
                raise
            return call(replacement)

    def score(self, poses: NDArray[np.float64], frames: list[str]) -> NDArray[np.float32]:
        """Compliance of each pose (x, y, yaw) against the current scene.

        Raises:
            InputError: no scene yet, a stale input, or a pose in another frame
                than the scene's (kind 'frame').
            SceneError: the current inputs do not make a usable scene.
        """
        snap = self.snapshot(need_robot=False)
        for k, frame in enumerate(frames):
            if frame != snap.frame_id:
                raise InputError("frame", f"poses[{k}] is in frame '{frame}' but the scene is "
                                          f"in frame '{snap.frame_id}' (not transformed: no "
                                          "tf2 or no global_frame)")
        prep = self._scene(snap, Region.around(poses[:, :2]))
        return self._retrying(lambda s: s.score(prep.key, prep.scored, poses))
