"""`sngnn navigate --scenes`: every room task driven with every layer at every cost factor.

One task (`tasks.RoomTask`) is one robot run per layer and factor, closed loop as in the
crowd benchmark (docs/navigation.md, "Rooms"): at the node's rate the layer's map is made
around the robot by the estimator's own code (`layers.SocialMap`: the people standing as
rated, the objects, the room polygon and, for ``links=given``, the scene's links), the
planner plans on Nav2's reading of it with the room's walls and the bodies impassable,
and the robot drives one period at up to `TaskSettings.speed`. A run ends at the goal or
after `timeout_factor` times the straight line's time at that speed.

Three pieces, as `run.py`'s: `select_tasks`, `run_rooms` (on `pool.run_items`), and the
table (`format_room_table`; the summary is `run.summarise` with `ROOM_METRICS`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ...core.scene import read_socnav1
from .layers import Layer, SocialMap
from .planner import PlannerSettings
from .pool import run_items
from .robot import RobotLimits
from .room_metrics import task_metrics
from .rooms import RoomWorld, WorldSettings
from .run import pick
from .simulate import Drive, Trajectory
from .tasks import RoomTask, TaskRule, room_tasks
from .timing import TALLY, merge

__all__ = ["ROOM_COLUMNS", "RoomBench", "TaskSettings", "format_room_table", "run_rooms",
           "select_tasks", "simulate_task", "task_run"]


@dataclass(frozen=True)
class TaskSettings:
    rate_hz: float = 5.0  # [Hz] map, plan and control rate (the node's rate_hz)
    speed: float = 1.0  # [m/s] the robot's top speed: a walking pace
    max_accel: float = 1.0  # [m/s^2] the crowd benchmark's
    timeout_factor: float = 3.0  # a run times out after this times the straight line's time
    goal_tolerance: float = 0.25  # [m] Nav2's xy_goal_tolerance
    clearing_m: float = 0.5  # [m] a robot in a body's or a wall's inflation plans from the
    #                          nearest cell it may be in (Nav2 clears the robot's footprint)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class RoomBench:
    rule: TaskRule = field(default_factory=TaskRule)
    world: WorldSettings = field(default_factory=WorldSettings)
    sim: TaskSettings = field(default_factory=TaskSettings)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    tasks: int = 0  # at most this many tasks, spread over the file (0 = all)
    shard: tuple[int, int] = (0, 1)  # (k, n): only tasks k, k + n, ... of those
    rest: bool = False  # the tasks that `tasks` leaves out instead of those it picks
    kinds: tuple[str, ...] = ()  # only tasks of these kinds (people, object, control); () all


def select_tasks(scenes: str | Path, bench: RoomBench) -> tuple[list[RoomTask], list[RoomTask]]:
    """Every task of the file's scenes (of `bench.kinds`) and this run's (`run.pick`, then
    the shard)."""
    every = room_tasks(read_socnav1(scenes), bench.rule, bench.world)
    if bench.kinds:
        every = [t for t in every if t.kind in bench.kinds]
    k, n = bench.shard
    return every, pick(every, bench.tasks, bench.rest)[k::n]


def task_run(task: RoomTask, world: RoomWorld, planner: PlannerSettings,
             sim: TaskSettings) -> Drive:
    """The robot of one task at the start, heading for the goal."""
    periods = int(math.ceil(sim.timeout_factor * task.straight / sim.speed / sim.dt))
    return Drive(world.grid, task.start_xy, task.goal_xy, RobotLimits(sim.speed, sim.max_accel),
                 planner, sim.dt, periods, 0.0, sim.goal_tolerance, world.blocked,
                 sim.clearing_m)


def simulate_task(task: RoomTask, world: RoomWorld, social: SocialMap,
                  planner: PlannerSettings, sim: TaskSettings) -> Trajectory:
    """The robot's run of `task` on `social`'s maps, made at once."""
    run = task_run(task, world, planner, sim)
    social.start(task.scene.room, task.scene.objects, world.links())
    bodies = np.zeros((0, 5))  # the people's bodies are in world.blocked
    with TALLY.layer(social.layer.name):
        for _ in range(run.periods):
            if run.step(social.costs(world.people, run.state.pose), bodies):
                break
    return run.trajectory()


class _Maps:
    """A worker's maps, one per layer (closed when the worker's run ends)."""

    def __init__(self, layers: Sequence[str]) -> None:
        self.maps = [SocialMap(Layer.parse(spec)) for spec in layers]

    def close(self) -> None:
        for social in self.maps:
            social.close()


def _setup(layers: Sequence[str]) -> _Maps:
    return _Maps(layers)


def _drive(maps: _Maps, job: tuple[RoomTask, Sequence[float], RoomBench]
           ) -> tuple[list[dict[str, Any]], dict[str, Any], dict[str, Any]]:
    """The records of one task (a layer without a map once: its path is the same at every
    factor), its paths (key 'LAYER@W') and where its time went (`timing.Tally.take`)."""
    task, factors, bench = job
    world = RoomWorld(task.scene, bench.world)
    key = task.key()
    records: list[dict[str, Any]] = []
    paths: dict[str, Any] = {}
    for social in maps.maps:
        once = getattr(social.layer, "model", "") == "none"
        for w in factors[:1] if once else factors:
            traj = simulate_task(task, world, social, replace(bench.planner, factor=w),
                                 bench.sim)
            metrics = task_metrics(traj, task, world)
            for v in factors if once else (w,):
                records.append(key | {"layer": social.layer.name, "factor": v} | metrics)
                paths[f"{social.layer.name}@{v:g}"] = traj.xy.tolist()
    return records, {"task": key | {"start_xy": task.start_xy, "goal_xy": task.goal_xy},
                     "paths": paths}, TALLY.take()


def run_rooms(scenes: str | Path, layers: Sequence[Layer], factors: Sequence[float],
              bench: RoomBench = RoomBench(), jobs: int = 1,
              progress: Callable[[list[dict[str, Any]], int, int], None] | None = None,
              keep: int = 0, quiet: bool = False) -> dict[str, Any]:
    """One record per (task, layer, factor); the paths of task number `keep` (for
    `figure.draw_room_task`). `progress(records, done, total)` after each task."""
    every, tasks = select_tasks(scenes, bench)
    t0 = time.monotonic()
    specs = [layer.name for layer in layers]

    def report(done: dict[int, Any]) -> None:
        if progress is not None:
            progress([r for i in sorted(done) for r in done[i][0]], len(done), len(tasks))

    TALLY.take()  # what this process tallied before (a run in it) is not this run's
    out = run_items([(task, tuple(factors), bench) for task in tasks], _setup, (specs,),
                    _drive, jobs, report, quiet)
    records = [r for mine, _, _ in out for r in mine]
    return {"scenes": str(scenes), "settings": asdict(bench), "tasks_available": len(every),
            "tasks": len(tasks), "episodes": len(tasks), "layers": specs,
            "factors": list(factors), "shard": list(bench.shard), "jobs": jobs,
            "seconds": time.monotonic() - t0, "records": records,
            "kept": out[keep][1] if 0 <= keep < len(out) else {},
            "timings": merge([spent for _, _, spent in out])}


ROOM_COLUMNS = (("success", "success %", 100.0), ("spl", "SPL", 1.0),
                ("path_length", "path m", 1.0), ("crosses", "crosses an interaction %", 100.0),
                ("crosses_people", "between two people %", 100.0),
                ("crosses_object", "person–object %", 100.0),
                ("crosses_pair", "through its pair %", 100.0),
                ("o_space", "in an o-space %", 100.0), ("within_0.5", "<0.5 m %", 100.0),
                ("within_1.2", "<1.2 m %", 100.0), ("front_1.2", "<1.2 m in front %", 100.0),
                ("behind_1.2", "<1.2 m behind %", 100.0))


def format_room_table(summary: Sequence[dict[str, Any]], folder: str = "all") -> str:
    """A Markdown table of `summary`'s rows for one task kind (or 'all'): mean [95 % CI]."""
    from .run import format_table

    return format_table(summary, folder, ROOM_COLUMNS)

