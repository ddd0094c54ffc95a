"""Rooms from a building map (sngnn_ros.core.map_room): time per derivation, and the house.

    .venv/bin/python tools/map_rooms.py [--maps DIR] [--picture PNG]
    .venv/bin/python tools/map_rooms.py --socnav ../shared/socnav1/socnav_dev.json

Prints the time of one derivation (median of 5) on the house map of
../shared/maps (aws_small_house, from a position in each room marked in
test/data/aws_small_house_rooms.json) and on a synthetic 4000 x 4000 cell
map (200 m of 10 m rooms at 0.05 m, a door in every wall). With
--picture, draws the house with each room derived from it (needs pillow).

With --socnav FILE, the round trip of every scene's room instead: the polygon
drawn into a 0.05 m map (walls occupied, outside unknown), the room derived
back from it at the robot's position, and the node's default costmap (8 m at
0.05 m around the robot, its yaw) and score at the robot made with each;
prints the share of cells within 2 cost units and both MSEs against the labels,
and the scenes whose derived room leaves out some of the polygon's cells; with
--picture, draws those scenes (the derived room green, the rest of the
polygon's free space white, outside grey).
A command of its own (not `sngnn`): docs/rooms.md.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from sngnn_ros.core.costmap import GridGeometry
from sngnn_ros.core.map_room import OccupancyMap, derive_room
from sngnn_ros.offline.building_map import load_map

ROOT = Path(__file__).resolve().parents[1]
MARKED = ROOT / "test" / "data" / "aws_small_house_rooms.json"


def timed(occ: OccupancyMap, x: float, y: float, repeats: int = 5) -> tuple[float, object]:
    times, room = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        room = derive_room(occ, x, y)
        times.append(1e3 * (time.perf_counter() - t))
    return statistics.median(times), room


def synthetic(n: int = 4000) -> OccupancyMap:
    cells = np.zeros((n, n), np.int8)
    cells[::200, :] = 100
    cells[:, ::200] = 100
    for k in range(100, n, 200):
        cells[k - 8:k + 8, ::200] = 0
        cells[::200, k - 8:k + 8] = 0
    return OccupancyMap(GridGeometry(0.0, 0.0, 0.05, n, n), cells)


def picture(house: OccupancyMap, rooms: list, path: Path) -> None:
    from PIL import Image

    grey = np.where(house.cells == 100, 0, np.where(house.cells == 0, 255, 205)).astype(np.uint8)
    rgb = np.stack([grey] * 3, axis=-1)
    colours = [(230, 80, 60), (60, 120, 230), (60, 170, 80), (200, 150, 40)]
    g = house.grid
    for room, colour in zip(rooms, colours, strict=False):
        r0 = round((room.region.origin_y - g.origin_y) / g.resolution)
        c0 = round((room.region.origin_x - g.origin_x) / g.resolution)
        m = np.zeros(grey.shape, bool)
        m[r0:r0 + room.region.height, c0:c0 + room.region.width] = room.inside
        m &= house.cells != 100
        rgb[m] = (0.45 * rgb[m] + 0.55 * np.array(colour)).astype(np.uint8)
    ys, xs = np.nonzero(house.cells >= 0)
    crop = rgb[ys.min() - 5:ys.max() + 6, xs.min() - 5:xs.max() + 6][::-1]
    Image.fromarray(crop).resize((crop.shape[1] * 2, crop.shape[0] * 2), Image.NEAREST).save(path)


def socnav_round_trip(path: Path, picture_path: Path | None = None) -> dict[str, object]:
    """The room of each scene of `path` as given and as derived from its drawing (module doc)."""
    from dataclasses import replace

    from sngnn_ros.core.resources import default_model_path
    from sngnn_ros.core.scene import read_socnav1
    from sngnn_ros.estimator.bounds import Bounds, learned_room
    from sngnn_ros.estimator.estimation import map_job, published
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.estimator.pipeline import grid_for
    from sngnn_ros.estimator.scorer import make_scorer
    from sngnn_ros.offline.building_map import draw_room

    cfg = EstimatorConfig()
    bounds, robot = Bounds.of(cfg), (0.0, 0.0, 0.0)
    grid = grid_for(cfg, robot)
    scorer = make_scorer(str(default_model_path()), cfg.chunk, cfg.threads or None,
                         in_process=True, nearest=cfg.nearest)
    close = n_cells = worst = 0
    errors: dict[str, list[float]] = {"polygon": [], "map": []}
    cut: list[tuple[int, object, object]] = []  # (scene, its drawing, the derived room)
    try:
        for k, ls in enumerate(read_socnav1(path)):
            drawn = draw_room(ls.scene.room)
            got = derive_room(drawn, *robot[:2])
            derived = got.polygon
            if _left_out(drawn, got):
                cut.append((k, drawn, got))
            costs = []
            for name, room in (("polygon", ls.scene.room), ("map", derived)):
                scene = replace(ls.scene, room=learned_room(room, bounds))
                res = scorer.costmap(map_job((name, k), scene, grid, cfg, robot, room))
                costs.append(published(res.costmap, cfg).cost.astype(np.int16))
                errors[name].append((res.robot_score - ls.score) ** 2)
            diff = np.abs(costs[0] - costs[1])
            diff[(costs[0] < 0) != (costs[1] < 0)] = 100  # inside one room, outside the other
            close += int((diff <= 2).sum())
            n_cells += diff.size
            worst = max(worst, int(diff.max()))
    finally:
        scorer.close()
    mse = {k: float(np.mean(v)) for k, v in errors.items()}
    if picture_path is not None:
        cut_picture(cut, picture_path)
    return {"scenes": len(errors["map"]), "cells_within_2_percent": 100.0 * close / n_cells,
            "worst_cell": worst, "mse_polygon": mse["polygon"], "mse_map": mse["map"],
            "mse_difference": mse["map"] - mse["polygon"],
            "scenes_cut": {str(k): round(100.0 * _left_out(d, g) / int((d.cells == 0).sum()), 1)
                           for k, d, g in cut}}


def _in_window(occ: OccupancyMap, room) -> np.ndarray:  # noqa: ANN001 (a DerivedRoom)
    """The cells of `occ` under the derived room's window."""
    g, reg = occ.grid, room.region
    r0 = round((reg.origin_y - g.origin_y) / g.resolution)
    c0 = round((reg.origin_x - g.origin_x) / g.resolution)
    return occ.cells[r0:r0 + reg.height, c0:c0 + reg.width]


def _left_out(occ: OccupancyMap, room) -> int:  # noqa: ANN001 (a DerivedRoom)
    """Free cells of the drawing that the derived room leaves out."""
    return int(((_in_window(occ, room) == 0) & ~room.inside).sum())


def cut_picture(cut: list, path: Path, size: int = 200) -> None:
    """The scenes of `cut` side by side, 4 a row: derived room green, the rest of the
    polygon white, walls black, outside grey (needs pillow)."""
    from PIL import Image

    tiles = []
    for _, occ, room in cut:
        cells = _in_window(occ, room)
        rgb = np.full(cells.shape + (3,), 150, np.uint8)
        rgb[cells == 0] = 255
        rgb[room.inside & (cells == 0)] = (120, 210, 120)
        rgb[cells >= 65] = 0
        img = Image.fromarray(rgb[::-1])
        img.thumbnail((size, size), Image.NEAREST)
        tile = Image.new("RGB", (size, size), (255, 255, 255))
        tile.paste(img, ((size - img.width) // 2, (size - img.height) // 2))
        tiles.append(tile)
    cols = 4
    sheet = Image.new("RGB", (cols * size, -(-len(tiles) // cols) * size), (255, 255, 255))
    for i, tile in enumerate(tiles):
        sheet.paste(tile, ((i % cols) * size, (i // cols) * size))
    sheet.save(path)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=Path, default=ROOT.parent / "shared" / "maps")
    p.add_argument("--picture", type=Path, default=None)
    p.add_argument("--socnav", type=Path, default=None, metavar="FILE")
    args = p.parse_args()
    if args.socnav:
        print(json.dumps(socnav_round_trip(args.socnav, args.picture), indent=1))
        return 0
    house = load_map(args.maps / "aws_small_house" / "map.yaml")
    marked = json.loads(MARKED.read_text())["rooms"]
    rooms = []
    for name, spec in marked.items():
        poly = np.array(spec["polygon"])
        x, y = (float(v) for v in poly.mean(axis=0))
        ms, room = timed(house, x, y)
        rooms.append(room)
        print(f"house {house.grid.width} x {house.grid.height}, robot in '{name}' ({x:.1f}, "
              f"{y:.1f}): {ms:.1f} ms, {room.area_m2:.1f} m2, {len(room.polygon) - 1} corners")
    big = synthetic()
    ms, room = timed(big, 105.0, 105.0)
    print(f"synthetic 4000 x 4000 (10 m rooms): {ms:.1f} ms, {room.area_m2:.1f} m2, window "
          f"{room.region.width} x {room.region.height} cells")
    if args.picture:
        picture(house, rooms, args.picture)
        print(f"picture: {args.picture}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
