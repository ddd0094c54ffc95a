"""One closed-loop episode of `sngnn navigate`: map, plan, drive, at the node's rate.

At every period ``1 / rate_hz`` (the node's default rate, 5 Hz: 0.2 s) the
crowd is read at that instant (`Crowd.at`, the walker left out), the layer's
map is made around the robot (`SocialMap.costs`), the planner plans on it from
where the robot is (`planner`), and the robot drives for one period
(`robot.drive`). The episode ends when the robot is within `goal_tolerance`
of the goal (success) or when `timeout_factor` times the walker's own time
has passed (timeout). The pedestrians do not react to the robot.

The room is a square of side `room_m`, axis-aligned and centred on the
midpoint of start and goal: the planning grid, and the room the network is
given (the sequences annotate none; docs/navigation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...core.costmap import GridGeometry
from .episodes import Crowd, Episode
from .layers import SocialMap
from .planner import PlannerSettings, cell_costs, nearest_passable, plan_path, social_layer
from .robot import RobotLimits, RobotState, drive
from .timing import TALLY

__all__ = ["Drive", "EpisodeRun", "SimSettings", "Trajectory", "room_of", "simulate",
           "walker_trajectory"]


@dataclass(frozen=True)
class SimSettings:
    rate_hz: float = 5.0  # [Hz] map, plan and control rate (the node's rate_hz)
    timeout_factor: float = 2.0  # the episode times out after this times the walker's time
    goal_tolerance: float = 0.25  # [m] Nav2's xy_goal_tolerance
    room_m: float = 16.0  # [m] side of the square room (the planning grid)
    resolution: float = 0.05  # [m/cell] the planning grid's (the node's map's)
    max_accel: float = 1.0  # [m/s^2]
    min_speed: float = 0.5  # [m/s] the robot's top speed is the walker's, at least this

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class Trajectory:
    """Where the robot (or the walker) was: times [s] (T,), positions [m] (T, 2)."""

    times: NDArray[np.float64]
    xy: NDArray[np.float64]
    reached: bool


def room_of(ep: Episode, sim: SimSettings) -> tuple[GridGeometry, NDArray[np.float64]]:
    """The planning grid (cells on multiples of the resolution, as the node's map's) and the
    room polygon (4, 2) [m] of an episode."""
    res = float(np.float32(sim.resolution))  # as grid_for rounds it
    n = int(round(sim.room_m / res))
    cx, cy = 0.5 * (ep.start_xy[0] + ep.goal_xy[0]), 0.5 * (ep.start_xy[1] + ep.goal_xy[1])
    ox = math.floor((cx - 0.5 * n * res) / res + 0.5) * res
    oy = math.floor((cy - 0.5 * n * res) / res + 0.5) * res
    x1, y1 = ox + n * res, oy + n * res
    return GridGeometry(ox, oy, res, n, n), np.array([(ox, oy), (x1, oy), (x1, y1), (ox, y1)])


class Drive:
    """One robot's run, period by period, from `start` to `goal` [m] on the planning `grid`:
    each period `step` plans on the map it is given (Nav2's reading, the people's bodies
    and `blocked` cells impassable) from where the robot is and drives one period of
    `dt` [s], from time `t0` [s], for at most `periods` periods (the timeout). With
    `clearing_m` a robot in an impassable cell plans from the nearest passable one within
    that distance (`planner.nearest_passable`; the crowds' people move away, the rooms'
    do not)."""

    def __init__(self, grid: GridGeometry, start: tuple[float, float],
                 goal: tuple[float, float], limits: RobotLimits, planner: PlannerSettings,
                 dt: float, periods: int, t0: float = 0.0, goal_tolerance: float = 0.25,
                 blocked: NDArray[np.bool_] | None = None, clearing_m: float = 0.0) -> None:
        self.grid, self.goal, self.limits, self.planner = grid, goal, limits, planner
        self.dt, self.periods, self.goal_tolerance, self.blocked = dt, periods, \
            goal_tolerance, blocked
        self.clearing_m = clearing_m
        (sx, sy), (gx, gy) = start, goal
        self.state = RobotState(sx, sy, 0.0, 0.0, math.atan2(gy - sy, gx - sx))
        self.t = t0
        self.times, self.xy = [self.t], [(sx, sy)]
        self.reached = False

    def step(self, made: tuple[GridGeometry, NDArray[np.int8]] | None,
             people: NDArray[np.float64]) -> bool:
        """Plan on `made` (the social map's grid and costs, None: no social layer) among
        `people` from where the robot is, drive one period; True when the goal is reached."""
        with TALLY.part("plan costs"):
            layer = social_layer(self.grid, *(made if made is not None else (None, None)))
            costs = cell_costs(self.grid, layer, people, self.planner, self.blocked)
            here: tuple[float, float] | None = (self.state.x, self.state.y)
            if self.clearing_m > 0:
                here = nearest_passable(self.grid, costs, here, self.clearing_m)
        with TALLY.part("plan search"):
            path = None if here is None else plan_path(
                self.grid, costs, here, self.goal, self.planner.search)
        TALLY.count("periods")
        self.state = drive(self.state, path, self.goal, self.limits, self.dt)
        self.t += self.dt
        self.times.append(self.t)
        self.xy.append((self.state.x, self.state.y))
        self.reached = math.dist((self.state.x, self.state.y), self.goal) <= self.goal_tolerance
        return self.reached

    def trajectory(self) -> Trajectory:
        return Trajectory(np.array(self.times), np.array(self.xy), self.reached)


class EpisodeRun(Drive):
    """One crowd episode's robot: what the in-process loop (`simulate`) and the loop through
    ROS (`sngnn_ros.ros.navigate_replay`) share. Each period: `people` (the crowd now, the
    walker left out), then `step` with the map to plan on."""

    def __init__(self, ep: Episode, crowd: Crowd, planner: PlannerSettings,
                 sim: SimSettings) -> None:
        grid, self.room = room_of(ep, sim)
        #: the most periods the episode may last (the timeout)
        periods = int(math.ceil(sim.timeout_factor * ep.steps * crowd.dt / sim.dt))
        super().__init__(grid, ep.start_xy, ep.goal_xy,
                         RobotLimits(max(ep.speed, sim.min_speed), sim.max_accel), planner,
                         sim.dt, periods, ep.start * crowd.dt, sim.goal_tolerance)
        self.ep, self.crowd = ep, crowd

    def present(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The others now: their rows of the crowd (M,) and state (M, 5: x, y, vx, vy, yaw)."""
        return self.crowd.at(self.t, without=self.ep.walker)

    def people(self) -> NDArray[np.float64]:
        """The others' state now (M, 5: x, y, vx, vy, yaw)."""
        return self.present()[1]


def simulate(ep: Episode, crowd: Crowd, social: SocialMap, planner: PlannerSettings,
             sim: SimSettings = SimSettings()) -> Trajectory:
    """The robot's run of episode `ep` on `social`'s maps, made at once (module docstring)."""
    run = EpisodeRun(ep, crowd, planner, sim)
    social.start(run.room)
    with TALLY.layer(social.layer.name):
        for _ in range(run.periods):
            people = run.people()
            if run.step(social.costs(people, run.state.pose), people):
                break
    return run.trajectory()


def walker_trajectory(ep: Episode, crowd: Crowd, sim: SimSettings = SimSettings()
                      ) -> Trajectory:
    """The walker's own walk from start to goal, read at the robot's rate (the human row)."""
    dt, t0 = sim.dt, ep.start * crowd.dt
    n = int(round(ep.steps * crowd.dt / dt))
    times = t0 + dt * np.arange(n + 1)
    walk = ep.walk(crowd)
    k = (times - t0) / crowd.dt
    xy = np.column_stack([np.interp(k, np.arange(len(walk)), walk[:, i]) for i in (0, 1)])
    return Trajectory(times, xy, True)
