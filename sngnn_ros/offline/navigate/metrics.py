"""What `sngnn navigate` measures of one trajectory among the replayed crowd, and the
bootstrap intervals of their means (definitions and sources: docs/navigation.md).

Per episode (`episode_metrics`), from the positions at the control rate:

- ``success``: the goal reached (within the goal tolerance) before the timeout;
  ``timeout`` its complement (no other way to fail: a contact does not end an episode);
- ``time_to_goal`` [s] (successes only) and ``path_length`` [m] travelled;
- ``spl``: success weighted by path length, S · l / max(p, l), l the straight
  start-goal distance, p the path travelled (Anderson et al. 2018);
- ``stalled_s`` [s]: time spent slower than `STALL_SPEED` (HuNavSim's "time not moving");
- ``min_dist`` [m]: the smallest distance to any pedestrian (centre to centre);
- ``within_0.5`` / ``within_1.2``: the share of steps with someone closer than
  0.5 m / 1.2 m (HuNavSim's intimate / personal space intrusions, as a share of time);
- ``contact``: someone closer than `CONTACT_M` (the robot's and a person's radii) at any step;
- ``group_passes``: steps whose move crosses the line between two members of one group
  (groups.txt) no more than `GROUP_SPAN_M` apart at that instant;
- ``heading_changes`` [rad/m]: the cumulative heading change per metre travelled
  (HuNavSim's CHC, per metre so that short and long paths compare);
- ``jerk`` [m/s³]: the mean norm of the third derivative of position (SocNavBench).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .episodes import Crowd, Episode
from .simulate import Trajectory

__all__ = ["CONTACT_M", "METRICS", "NEAR_M", "bootstrap_mean", "episode_metrics",
           "motion_metrics", "nearest_distances", "segments_cross"]

STALL_SPEED = 0.05  # [m/s] slower is stalled
CONTACT_M = 0.45  # [m] robot radius 0.25 + person radius 0.2
GROUP_SPAN_M = 3.0  # [m] group members further apart than this are not a pair to pass between
NEAR_M = (0.5, 1.2)  # [m] the "within" radii
#: every metric of `episode_metrics`, in the order tables list them
METRICS = ("success", "timeout", "time_to_goal", "path_length", "spl", "stalled_s",
           "min_dist", "within_0.5", "within_1.2", "contact", "group_passes",
           "heading_changes", "jerk")


def nearest_distances(traj: Trajectory, crowd: Crowd, walker: int) -> NDArray[np.float64]:
    """(T,) distance [m] from each position to the nearest pedestrian then (inf: nobody)."""
    out = np.full(len(traj.times), np.inf)
    for k, (t, p) in enumerate(zip(traj.times, traj.xy, strict=True)):
        _, people = crowd.at(float(t), without=walker)
        if len(people):
            out[k] = float(np.hypot(*(people[:, :2] - p).T).min())
    return out


def segments_cross(a0: NDArray[np.float64], a1: NDArray[np.float64],
                   b0: NDArray[np.float64], b1: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether the move a0 -> a1 (2,) crosses each segment b0[i]-b1[i] (n, 2): a0 and a1 on
    two sides of the segment's line (a point on the line counts as its left side, so a path
    through a member line's point is counted once) and the line's crossing within the segment."""
    def side(p, q, r):  # sign of the cross product (q - p) x (r - p)
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    changes = (side(b0, b1, a0) >= 0) != (side(b0, b1, a1) >= 0)
    return changes & (side(a0, a1, b0) * side(a0, a1, b1) <= 0)


def group_passes(traj: Trajectory, crowd: Crowd, walker: int) -> int:
    """Moves of `traj` that cross the line between two group members (module docstring)."""
    pairs = np.array([p for p in crowd.groups if walker not in p], np.int64).reshape(-1, 2)
    if not len(pairs):
        return 0
    count = 0
    for k in range(1, len(traj.times)):
        rows, state = crowd.at(float(traj.times[k]))
        pos = dict(zip(rows.tolist(), state[:, :2], strict=True))
        both = [(pos[a], pos[b]) for a, b in pairs if a in pos and b in pos
                and math.dist(pos[a], pos[b]) <= GROUP_SPAN_M]
        if both:
            ends = np.array(both)
            count += int(segments_cross(traj.xy[k - 1], traj.xy[k], ends[:, 0],
                                        ends[:, 1]).any())
    return count


def motion_metrics(xy: NDArray[np.float64], dt: float,
                   length: float) -> tuple[float, float, float]:
    """(stalled [s], heading changes [rad/m], mean jerk [m/s^3]) of positions at period dt."""
    step = np.diff(xy, axis=0)
    speed = np.hypot(*step.T) / dt
    stalled = float((speed < STALL_SPEED).sum() * dt)
    moving = step[speed >= STALL_SPEED]
    turns = np.diff(np.arctan2(moving[:, 1], moving[:, 0])) if len(moving) > 1 else np.zeros(0)
    chc = float(np.abs((turns + np.pi) % (2 * np.pi) - np.pi).sum())
    jerk = np.diff(xy, n=3, axis=0) / dt ** 3
    mean_jerk = float(np.hypot(*jerk.T).mean()) if len(jerk) else math.nan
    return stalled, chc / length if length > 0 else math.nan, mean_jerk


def episode_metrics(traj: Trajectory, ep: Episode, crowd: Crowd) -> dict[str, float]:
    """The metrics of the module docstring for one trajectory of episode `ep`."""
    dt = float(traj.times[1] - traj.times[0]) if len(traj.times) > 1 else 1.0
    length = float(np.hypot(*np.diff(traj.xy, axis=0).T).sum())
    straight = math.dist(ep.start_xy, ep.goal_xy)
    near = nearest_distances(traj, crowd, ep.walker)
    stalled, chc, jerk = motion_metrics(traj.xy, dt, length)
    ok = float(traj.reached)
    return {
        "success": ok, "timeout": 1.0 - ok,
        "time_to_goal": float(traj.times[-1] - traj.times[0]) if ok else math.nan,
        "path_length": length, "spl": ok * straight / max(length, straight),
        "stalled_s": stalled,
        "min_dist": float(near.min()) if np.isfinite(near).any() else math.nan,
        **{f"within_{r:g}": float((near < r).mean()) for r in NEAR_M},
        "contact": float((near < CONTACT_M).any()),
        "group_passes": float(group_passes(traj, crowd, ep.walker)),
        "heading_changes": chc, "jerk": jerk,
    }


def bootstrap_mean(values: Sequence[float], samples: int = 1000, seed: int = 0
                   ) -> tuple[float, float, float]:
    """(mean, low, high): the mean of the finite `values` and its bootstrap 95 % interval
    (percentiles 2.5 and 97.5 of the means of `samples` resamples); NaNs when none is finite."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not len(v):
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(samples, len(v)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(v.mean()), float(lo), float(hi)
