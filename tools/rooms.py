"""What the network says about rooms with more walls than SocNav1's, as given and as learned.

    .venv/bin/python tools/rooms.py [--model PATH] [--data DIR] [--json]

Prints three tables (docs/rooms.md), with the node's defaults
(`room_corners` 20, `room_tolerance_m` 0.1, `sngnn_ros.core.room`):

1. *Sides cut into pieces*: an empty 8 m square room whose sides are cut
   into k equal pieces (4k walls), scored at its centre and 0.5 m from a
   corner; as given to the network, and as learned.
2. *Rooms traced on a map*: a 7 m x 5 m room rotated by an angle, drawn on a
   0.05 m occupancy grid and traced along its cells' edges (the outline a
   floor plan or `map_server` map gives); the robot-centred 8 m map at 0.1 m
   (exact, fixed heading), empty and with one person in it, against the map
   of the rectangle itself: the worst cell and the mean difference over the
   cells inside both rooms, for the traced polygon as given and as learned,
   and the time `room_as_learned` took.
3. *Room size*: empty square rooms of side 8 to 100 m (the robot at the
   centre) and the same with one person 1.2 m ahead of it, facing it: the
   compliance at the centre, 0.6 m ahead and 2.2 m away; for `room_polygon`,
   a polygon much larger than the room the robot is in.
4. *SocNav1's own rooms* (with `--data`, the folder of the splits): how many
   `room_as_learned` changes (none may: the network learned them as they
   are), their most corners, the share with a corner within the
   tolerance of its neighbours' segment (kept, as within 20 corners), and
   the longer side of their bounding boxes.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.room import (
    ROOM_TOLERANCE_M,
    SOCNAV1_MAX_CORNERS,
    deviation,
    room_as_learned,
)
from sngnn_ros.core.scene import Entity, Scene, points_in_polygon, read_socnav1

PIECES = (1, 2, 5, 10, 25)
SIDES = (8.0, 16.0, 30.0, 50.0, 100.0)
ANGLES = (0, 10, 20, 30, 45)
TOLERANCE_M = ROOM_TOLERANCE_M  # the node's room_tolerance_m
CELL_M = 0.05  # the occupancy grid the rooms are traced on
PERSON = Entity(1, 1.0, 0.5, math.pi)


def cut_square(pieces: int, half: float = 4.0) -> NDArray[np.float64]:
    c = np.array([(-half, -half), (half, -half), (half, half), (-half, half)])
    t = np.arange(pieces)[:, None] / pieces
    return np.vstack([c[i] + t * (c[(i + 1) % 4] - c[i]) for i in range(4)])


def rectangle(angle_deg: float, hx: float = 3.5, hy: float = 2.5) -> NDArray[np.float64]:
    a = math.radians(angle_deg)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]) @ rot.T


def traced(room: NDArray[np.float64], cell: float = CELL_M,
           extent: float = 12.0) -> NDArray[np.float64]:
    """The outline of the grid cells whose centres lie in `room`, along the cells' edges
    (counter-clockwise, a corner at every change of direction and every cell corner)."""
    n = int(round(extent / cell))
    centres = (np.arange(n) - n / 2 + 0.5) * cell
    x, y = np.meshgrid(centres, centres)
    closed = Scene((), (), (), room).room
    inside = points_in_polygon(np.column_stack([x.ravel(), y.ravel()]), closed)
    m = np.zeros((n + 2, n + 2), dtype=bool)
    m[1:-1, 1:-1] = inside.reshape(n, n)
    step = {}  # the boundary's directed edges, inside on the left: corner -> next corner
    for r, c in zip(*np.nonzero(m), strict=True):
        if not m[r - 1, c]:
            step[(c, r)] = (c + 1, r)
        if not m[r, c + 1]:
            step[(c + 1, r)] = (c + 1, r + 1)
        if not m[r + 1, c]:
            step[(c + 1, r + 1)] = (c, r + 1)
        if not m[r, c - 1]:
            step[(c, r + 1)] = (c, r)
    start = min(step)
    loop, at = [start], step[start]
    while at != start:
        loop.append(at)
        at = step[at]
    ij = np.array(loop, dtype=np.float64)
    return (ij - 1) * cell + centres[0] - 0.5 * cell


def sides_table(est: ComplianceEstimator) -> list[dict]:
    poses = np.array([(0.0, 0.0, 0.0), (-3.5, -3.5, 0.8)])
    rows = []
    for k in PIECES:
        room = cut_square(k)
        learned = room_as_learned(room, SOCNAV1_MAX_CORNERS, TOLERANCE_M)
        rows.append({"pieces": k, "walls": len(room), "walls_learned": len(learned),
                     "given": est.score(Scene((), (), (), room), poses).tolist(),
                     "learned": est.score(Scene((), (), (), learned), poses).tolist()})
    return rows


def traced_table(est: ComplianceEstimator) -> list[dict]:
    grid, pol = GridGeometry.centred(0.0, 0.0, 8, 8, 0.1), HeadingPolicy.fixed(0.0)

    def cost(people: tuple, room: NDArray[np.float64]) -> tuple[NDArray, NDArray[np.bool_]]:
        sc = Scene(people, (), (), room)
        m = compute_costmap(est, sc, grid, pol, evaluation="exact").cost.astype(np.int64)
        return m, grid.inside(sc.room).reshape(m.shape)

    rows = []
    for angle in ANGLES:
        true = rectangle(angle)
        poly = traced(true)
        t = time.perf_counter()
        learned = room_as_learned(poly, SOCNAV1_MAX_CORNERS, TOLERANCE_M)
        ms = 1e3 * (time.perf_counter() - t)
        row = {"angle": angle, "corners": len(poly), "corners_learned": len(learned),
               "learn_ms": ms}
        for who, people in (("empty", ()), ("person", (PERSON,))):
            ref, ref_in = cost(people, true)
            for name, room in (("given", poly), ("learned", learned)):
                m, inside = cost(people, room)
                d = np.abs(m - ref)[inside & ref_in]
                row[f"{who} {name}"] = {"max": int(d.max()), "mean": float(d.mean())}
        rows.append(row)
    return rows


def least_deviation(room: NDArray[np.float64]) -> float:
    """The distance [m] of the room's corner nearest the segment between its neighbours."""
    p = [(float(x), float(y)) for x, y in room[:-1]]
    return min(deviation(p[i - 1], p[i], p[(i + 1) % len(p)]) for i in range(len(p)))


def size_table(est: ComplianceEstimator) -> list[dict]:
    poses = np.array([(0.0, 0.0, 0.0), (0.6, 0.0, 0.0), (2.0, 1.0, 1.0)])
    person = (Entity(1, 1.2, 0.0, math.pi),)
    rows = []
    for side in SIDES:
        room = cut_square(1, side / 2)
        rows.append({"side_m": side,
                     "empty": est.score(Scene((), (), (), room), poses).tolist(),
                     "person": est.score(Scene(person, (), (), room), poses).tolist()})
    return rows


def socnav1_changed(data: Path) -> dict[str, float]:
    """Per split: the rooms `room_as_learned` changes, the rooms, and the share [%] with a
    corner within the tolerance of its neighbours' segment (kept: within 20 corners)."""
    out: dict[str, float] = {}
    for split in ("socnav_training.json", "socnav_dev.json"):
        rooms = [ls.scene.room for ls in read_socnav1(data / split)]
        out[f"{split} changed"] = sum(1 for r in rooms if room_as_learned(
            r, SOCNAV1_MAX_CORNERS, TOLERANCE_M) is not r)
        out[f"{split} rooms"] = len(rooms)
        out[f"{split} with a corner within {TOLERANCE_M} m, %"] = round(
            100.0 * float(np.mean([least_deviation(r) <= TOLERANCE_M for r in rooms])), 1)
        out[f"{split} most corners"] = max(len(r) - 1 for r in rooms)
        side = np.array([float(np.ptp(r, axis=0).max()) for r in rooms])  # bounding box [m]
        out[f"{split} room size m, median / 95 % / max"] = [
            round(float(v), 1) for v in np.percentile(side, [50, 95, 100])]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    p.add_argument("--data", type=Path, default=None, help="folder of the SocNav1 splits")
    p.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    args = p.parse_args()
    est = ComplianceEstimator.load(args.model)
    out: dict = {"sides": sides_table(est)}
    print("an empty 8 m square room, sides cut into k pieces: compliance at the centre / "
          "0.5 m from a corner")
    print(f"{'k':>4}{'walls':>7}{'as given':>16}{'as learned':>16}")
    for r in out["sides"]:
        print(f"{r['pieces']:>4}{r['walls']:>7}" + "".join(
            f"{f'{a:.3f} / {b:.3f}':>16}" for a, b in (r["given"], r["learned"])))
    out["traced"] = traced_table(est)
    print(f"\na 7 m x 5 m room traced on a {CELL_M} m grid, the 8 m map at 0.1 m against the "
          "rectangle's, worst cell / mean, empty and with one person")
    print(f"{'angle':>6}{'corners':>9}{'learned':>9}{'ms':>6}" + "".join(
        f"{h:>16}" for h in ("empty, given", "empty, learned", "person, given",
                              "person, learned")))
    for r in out["traced"]:
        cells = [f"{r[k]['max']} / {r[k]['mean']:.2f}" for k in
                 ("empty given", "empty learned", "person given", "person learned")]
        print(f"{r['angle']:>6}{r['corners']:>9}{r['corners_learned']:>9}{r['learn_ms']:>6.1f}"
              + "".join(f"{c:>16}" for c in cells))
    out["size"] = size_table(est)
    print("\nempty square rooms, and one person 1.2 m ahead: compliance at the centre / "
          "0.6 m ahead / 2.2 m away")
    print(f"{'side':>6}{'empty':>22}{'a person':>22}")
    for r in out["size"]:
        print(f"{r['side_m']:>6g}" + "".join(
            f"{' / '.join(f'{v:.3f}' for v in r[k]):>22}" for k in ("empty", "person")))
    if args.data is not None:
        out["socnav1_changed"] = socnav1_changed(args.data)
        print("\nSocNav1 rooms changed:", out["socnav1_changed"])
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
