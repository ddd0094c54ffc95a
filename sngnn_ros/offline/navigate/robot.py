"""The simulated robot of `sngnn navigate`: a holonomic disc that follows the latest plan.

Every control period ``dt`` it steers at the plan's point `lookahead` metres
ahead (the first path point at least that far from it; the goal when the path
is shorter: a pure-pursuit carrot), at up to ``max_speed``, slowing down so as
to stop at the goal with at most ``max_accel``; its velocity changes by at most
``max_accel · dt`` per period. Without a plan it brakes (at ``max_accel``) and
waits: what a Nav2 controller does when the planner fails. Its heading is the
direction it moves in (kept while it stands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["RobotLimits", "RobotState", "carrot", "drive"]


@dataclass(frozen=True)
class RobotLimits:
    max_speed: float  # [m/s]
    max_accel: float = 1.0  # [m/s^2]
    lookahead: float = 0.6  # [m] the carrot's distance along the plan


@dataclass(frozen=True)
class RobotState:
    x: float  # [m]
    y: float  # [m]
    vx: float  # [m/s]
    vy: float  # [m/s]
    yaw: float  # [rad]

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


def carrot(path: NDArray[np.float64], x: float, y: float, lookahead: float
           ) -> tuple[float, float]:
    """The first point of `path` (L, 2) after the one nearest (x, y) that is at least
    `lookahead` [m] from it; the last point when none is."""
    d = np.hypot(path[:, 0] - x, path[:, 1] - y)
    nearest = int(np.argmin(d))
    far = np.flatnonzero(d[nearest:] >= lookahead)
    k = nearest + int(far[0]) if len(far) else len(path) - 1
    return float(path[k, 0]), float(path[k, 1])


def drive(state: RobotState, path: NDArray[np.float64] | None, goal: tuple[float, float],
          limits: RobotLimits, dt: float) -> RobotState:
    """The state `dt` [s] later, following `path` (None: braking)."""
    want = np.zeros(2)
    if path is not None and len(path):
        tx, ty = carrot(path, state.x, state.y, limits.lookahead)
        to_goal = math.dist((state.x, state.y), goal)
        speed = min(limits.max_speed, math.sqrt(2.0 * limits.max_accel * to_goal))
        heading = np.array([tx - state.x, ty - state.y])
        norm = float(np.hypot(*heading))
        if norm > 1e-9:
            want = heading / norm * min(speed, norm / dt)
    v = np.array([state.vx, state.vy])
    dv = want - v
    step = limits.max_accel * dt
    n = float(np.hypot(*dv))
    if n > step:
        dv *= step / n
    v = v + dv
    yaw = math.atan2(v[1], v[0]) if np.hypot(*v) > 1e-3 else state.yaw
    return RobotState(state.x + float(v[0]) * dt, state.y + float(v[1]) * dt, float(v[0]),
                      float(v[1]), yaw)
