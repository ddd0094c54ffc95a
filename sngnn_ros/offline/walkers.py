"""Walking people: does the cost go where a real pedestrian is going? (`sngnn walkers`)

Measured on hand-annotated pedestrian sequences in the ``obsmat.txt`` form
(ETH / BIWI, UCY, as converted by OpenTraj; ../shared/pedestrians/README.md):
one observation a line, ``frame person_id x z y vx vz vy`` (positions [m],
velocities [m/s] on the ground plane; z unused).

The cases, exactly as issue 24 defines them:

- the annotation step (in frame numbers) is the median difference between
  consecutive annotated frames; "ahead" is `ahead_steps` (3) steps later
  (1.2 s at 2.5 Hz);
- every `every`-th (10th) annotated frame, sorted, from the first;
- each person there faster than `min_speed` (0.5 m/s) who is still annotated
  `ahead_steps` steps later is a walker;
- the scene: everyone within `radius` (7 m) of the walker at that frame
  (the walker included) becomes a person with the heading of their velocity
  (what a tracker gives: ``atan2(vy, vx)``) and that velocity; no objects,
  no interactions; a square room of side `room` (16 m), axis-aligned,
  centred on the walker;
- "ahead" is the walker's annotated position `ahead_steps` later, "behind"
  that point reflected through the present position; each is scored as the
  mean compliance over `headings` (8) robot headings 2πk/8.

The scene goes through `sngnn_ros.core.motion.with_predictions` before it is
scored, the same function the node uses (`sngnn_ros.estimator.estimation`),
so a horizon of 0 measures today's behaviour and any other the node's.
All 2 × 8 poses of one case are one call of the scorer.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..core.motion import Motion, with_predictions
from ..core.scene import Entity, Scene

__all__ = ["WalkerCase", "WalkerSettings", "folders", "measure", "read_obsmat",
           "summarise", "walker_cases"]

OBSMAT = "obsmat.txt"


class PoseScorer(Protocol):
    """`ComplianceEstimator` or `ProxemicsModel`: compliance of a scene at poses (P, 3)."""

    def score(self, scene: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]: ...


@dataclass(frozen=True)
class WalkerSettings:
    """The case definition (defaults: issue 24's)."""

    ahead_steps: int = 3  # annotation steps to the "ahead" point (1.2 s at 2.5 Hz)
    min_speed: float = 0.5  # [m/s] walkers are faster than this
    radius: float = 7.0  # [m] people this close to the walker are in the scene
    room: float = 16.0  # [m] side of the square room centred on the walker
    headings: int = 8  # robot headings per point, evenly spaced, averaged
    every: int = 10  # every n-th annotated frame


@dataclass(frozen=True)
class WalkerCase:
    """One walker at one frame: the scene and the two points to compare."""

    folder: str
    frame: int
    person: int
    scene: Scene
    ahead: tuple[float, float]  # [m] the annotated position `ahead_steps` later
    behind: tuple[float, float]  # [m] `ahead` reflected through the present position


def read_obsmat(path: str | Path) -> NDArray[np.float64]:
    """The rows of an ``obsmat.txt`` file: (n, 8) frame, id, x, z, y, vx, vz, vy."""
    rows = np.loadtxt(path, dtype=np.float64, ndmin=2)
    if rows.shape[1] != 8:
        raise ValueError(f"{path}: expected 8 columns (frame id x z y vx vz vy), "
                         f"got {rows.shape[1]}")
    if not np.all(np.isfinite(rows)):
        raise ValueError(f"{path}: NaN or inf in the data")
    return rows


def folders(data: str | Path) -> list[Path]:
    """`data` itself when it holds an obsmat.txt, else its sub-folders that do (sorted)."""
    data = Path(data)
    if (data / OBSMAT).is_file():
        return [data]
    found = sorted(p for p in data.iterdir() if (p / OBSMAT).is_file()) if data.is_dir() else []
    if not found:
        raise ValueError(f"{data}: no {OBSMAT} there nor in any sub-folder")
    return found


def annotation_step(frames: NDArray[np.float64]) -> int:
    """The median difference between consecutive annotated frame numbers."""
    uniq = np.unique(frames)
    if len(uniq) < 2:
        raise ValueError("need at least two annotated frames to find the annotation step")
    return int(round(float(np.median(np.diff(uniq)))))


def walker_cases(rows: NDArray[np.float64], settings: WalkerSettings = WalkerSettings(),
                 folder: str = "") -> list[WalkerCase]:
    """The cases of one sequence (see the module docstring), in frame then file order."""
    s = settings
    step = annotation_step(rows[:, 0])
    frames = np.unique(rows[:, 0])[:: s.every]
    key = {(int(r[0]), int(r[1])): i for i, r in enumerate(rows)}
    by_frame: dict[int, NDArray[np.int64]] = {}
    order = np.argsort(rows[:, 0], kind="stable")
    bounds = np.searchsorted(rows[order, 0], np.unique(rows[:, 0]))
    for f, lo, hi in zip(np.unique(rows[:, 0]), bounds, [*bounds[1:], len(rows)], strict=True):
        by_frame[int(f)] = order[lo:hi]
    half = 0.5 * s.room
    out: list[WalkerCase] = []
    for f in frames.astype(int):
        idx = by_frame[int(f)]
        here = rows[idx]
        xy = here[:, [2, 4]]
        vel = here[:, [5, 7]]
        speed = np.hypot(vel[:, 0], vel[:, 1])
        for k in range(len(idx)):
            if speed[k] <= s.min_speed:
                continue
            later = key.get((int(f) + s.ahead_steps * step, int(here[k, 1])))
            if later is None:
                continue
            near = np.flatnonzero(np.hypot(*(xy - xy[k]).T) <= s.radius)
            humans = tuple(
                Entity(n + 1, float(xy[j, 0]), float(xy[j, 1]),
                       math.atan2(float(vel[j, 1]), float(vel[j, 0])),
                       float(vel[j, 0]), float(vel[j, 1]))
                for n, j in enumerate(near))
            cx, cy = float(xy[k, 0]), float(xy[k, 1])
            room = np.array([(cx - half, cy - half), (cx + half, cy - half),
                             (cx + half, cy + half), (cx - half, cy + half)])
            ax, ay = float(rows[later, 2]), float(rows[later, 4])
            out.append(WalkerCase(folder, int(f), int(here[k, 1]), Scene(humans, (), (), room),
                                  (ax, ay), (2 * cx - ax, 2 * cy - ay)))
    return out


def measure(scorer: PoseScorer, cases: Iterable[WalkerCase], motion: Motion,
            headings: int = 8) -> NDArray[np.float64]:
    """(n, 2) mean compliance over `headings` robot headings at ahead and behind, per case.

    Each case's scene is first given its walkers' predicted positions
    (`with_predictions`, as the node does), then its 2 × `headings` poses are
    scored in one call.
    """
    yaws = 2 * math.pi * np.arange(headings) / headings
    out = []
    for case in cases:
        pts = np.repeat(np.array([case.ahead, case.behind]), headings, axis=0)
        poses = np.column_stack([pts, np.tile(yaws, 2)])
        comp = np.asarray(scorer.score(with_predictions(case.scene, motion), poses),
                          dtype=np.float64)
        out.append(comp.reshape(2, headings).mean(axis=1))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def summarise(scores: NDArray[np.float64]) -> dict[str, Any]:
    """n, the share of cases where ahead costs more than behind, the mean gap
    (behind − ahead compliance) and the ahead / behind means."""
    n = len(scores)
    if n == 0:
        return {"n": 0, "ahead_costlier": math.nan, "gap": math.nan, "ahead": math.nan,
                "behind": math.nan}
    ahead, behind = scores[:, 0], scores[:, 1]
    return {"n": n, "ahead_costlier": float(np.mean(ahead < behind)),
            "gap": float(np.mean(behind - ahead)), "ahead": float(ahead.mean()),
            "behind": float(behind.mean())}


def walkers_study(scorer: PoseScorer, data: str | Path, motions: Sequence[Motion],
                  settings: WalkerSettings = WalkerSettings()) -> dict[str, Any]:
    """Every folder of `data` measured with each of `motions`: per folder and overall."""
    per_folder = {p.name: walker_cases(read_obsmat(p / OBSMAT), settings, p.name)
                  for p in folders(data)}
    rows = []
    for motion in motions:
        scores = {name: measure(scorer, cases, motion, settings.headings)
                  for name, cases in per_folder.items()}
        row = {"motion": asdict(motion), "folders": {k: summarise(v) for k, v in scores.items()},
               "overall": summarise(np.concatenate(list(scores.values())))}
        rows.append(row)
    return {"data": str(data), "settings": asdict(settings), "rows": rows}


def format_study(study: dict[str, Any], model: str) -> str:
    """The study as a plain-text table, one line per (motion, folder) and overall."""
    lines = [f"walkers of {study['data']} scored by {model} (ahead: the position "
             f"{study['settings']['ahead_steps']} annotation steps later; behind: reflected)",
             f"{'horizon s':>9} {'steps':>5} {'folder':<14} {'n':>5} {'ahead costlier':>14} "
             f"{'gap':>7} {'ahead':>7} {'behind':>7}"]
    for row in study["rows"]:
        m = row["motion"]
        items = [*row["folders"].items(), ("overall", row["overall"])]
        for name, r in items:
            lines.append(f"{m['horizon_s']:>9g} {m['steps']:>5d} {name:<14} {r['n']:>5d} "
                         f"{100 * r['ahead_costlier']:>13.1f}% {r['gap']:>7.3f} "
                         f"{r['ahead']:>7.3f} {r['behind']:>7.3f}")
    return "\n".join(lines)
