"""Rooms from a building map (sngnn_ros.core.map_room): time per derivation, the room on open
floors, the empty floor's cost, and the SocNav1 round trip.

    .venv/bin/python tools/map_rooms.py [--maps DIR] [--step M] [--picture PNG]
    .venv/bin/python tools/map_rooms.py --floor [--maps DIR]
    .venv/bin/python tools/map_rooms.py --socnav ../shared/socnav1/socnav_dev.json

The default run derives the room at every free position of a grid of --step
metres (default 2; a position whose cell is free) on every map of --maps
(each folder with a map.yaml, default ../shared/maps) and on synthetic maps
that reproduce what SLAM leaves (`sngnn_ros.offline.building_map.slam_hall`:
a shop floor with ragged walls, shelves and pillars, at 0.05 m and at 0.03 m;
200 m of 10 m rooms, 4000 x 4000 cells). At each position the time of one
derivation is the median of 5; per map it prints the median over the
positions and the worst position with its time, the most corners, and on
open floors (the depot, the halls) the least share of the free cells of the
robot's 8 m map that its room covers. With --picture, draws the house with
the rooms derived from each room marked in test/data/aws_small_house_rooms.json
(needs pillow).

With --floor, the cost of an empty floor instead: at the same positions, the
node's default costmap (8 m at 0.05 m around the robot, its yaw, no people)
made with the room from the map, as the node gives it to the network
(`sngnn_ros.estimator.bounds.learned_room`, room_clip_m), and without the clip
(room_clip_m 0); per map the median over positions of each map's median cost.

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
from sngnn_ros.core.map_room import OccupancyMap, RoomError, derive_room
from sngnn_ros.offline.building_map import load_map, slam_hall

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


def maps(folder: Path) -> list[tuple[str, OccupancyMap, bool]]:
    """(name, map, open floor) of every map.yaml under `folder`, then the synthetic ones; an
    open floor is one hall (the depot, the synthetic halls), whose room is the floor."""
    out = [(d.name, load_map(d / "map.yaml"), "depot" in d.name)
           for d in sorted(folder.iterdir()) if (d / "map.yaml").is_file()] \
        if folder.is_dir() else []
    out += [("synthetic shop floor, 0.05 m (slam_hall 30 x 20 m)", slam_hall(30, 20, 0.05),
             True),
            ("synthetic shop floor, 0.03 m", slam_hall(30, 20, 0.03, seed=1), True),
            ("synthetic 4000 x 4000 (200 m of 10 m rooms)", synthetic(), False)]
    return out


def positions(occ: OccupancyMap, step: float) -> list[tuple[float, float]]:
    """The grid points `step` [m] apart whose cell is free (a 20 x 20 block of the 4000 x
    4000 map: 40 m x 40 m is as good as 200 m for a window of 24 m)."""
    g = occ.grid
    span = min(g.width * g.resolution, 40.0), min(g.height * g.resolution, 40.0)
    out = []
    for y in np.arange(g.origin_y + step / 2, g.origin_y + span[1], step):
        for x in np.arange(g.origin_x + step / 2, g.origin_x + span[0], step):
            r, c = int((y - g.origin_y) / g.resolution), int((x - g.origin_x) / g.resolution)
            if 0 <= occ.cells[r, c] < 65:
                out.append((float(x), float(y)))
    return out


def coverage(occ: OccupancyMap, room, x: float, y: float, half: float = 4.0) -> float:  # noqa: ANN001
    """The share of the free cells of the 8 m square around (x, y) inside `room`."""
    g = occ.grid
    c0, c1 = (max(0, min(g.width, int((v - g.origin_x) / g.resolution))) for v in (x - half,
                                                                                 x + half))
    r0, r1 = (max(0, min(g.height, int((v - g.origin_y) / g.resolution))) for v in (y - half,
                                                                                  y + half))
    rr, cc = np.nonzero((occ.cells[r0:r1, c0:c1] >= 0) & (occ.cells[r0:r1, c0:c1] < 65))
    xs = g.origin_x + (cc + c0 + 0.5) * g.resolution
    ys = g.origin_y + (rr + r0 + 0.5) * g.resolution
    return float(np.mean([room.contains(a, b) for a, b in zip(xs, ys, strict=True)]))


def sweep(step: float, folder: Path) -> None:
    """The default run (module doc)."""
    for name, occ, open_floor in maps(folder):
        times, worst, corners, least = [], (0.0, None), 0, (1.0, None)
        for x, y in positions(occ, step):
            try:
                ms, room = timed(occ, x, y)
            except RoomError:
                continue  # no free cell near (a speck of floor in a wall)
            times.append(ms)
            worst = max(worst, (ms, (x, y)), key=lambda t: t[0])
            corners = max(corners, len(room.polygon) - 1)
            if open_floor:
                least = min(least, (coverage(occ, room, x, y), (x, y)), key=lambda t: t[0])
        g = occ.grid
        line = (f"{name}: {g.width} x {g.height} cells at {g.resolution:g} m, {len(times)} "
                f"positions {step:g} m apart: median {statistics.median(times):.1f} ms, worst "
                f"{worst[0]:.1f} ms at ({worst[1][0]:.1f}, {worst[1][1]:.1f}), at most "
                f"{corners} corners")
        if open_floor:
            line += (f"; the room covers at least {100 * least[0]:.1f} % of the free cells of "
                     f"the 8 m map (at ({least[1][0]:.1f}, {least[1][1]:.1f}))")
        print(line, flush=True)


def floor_costs(step: float, folder: Path) -> None:
    """--floor (module doc)."""
    from dataclasses import replace

    from sngnn_ros.core.resources import default_model_path
    from sngnn_ros.core.scene import Scene
    from sngnn_ros.estimator.bounds import Bounds, learned_room
    from sngnn_ros.estimator.estimation import map_job, published
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.estimator.pipeline import grid_for
    from sngnn_ros.estimator.scorer import make_scorer

    cfg = EstimatorConfig()
    scorer = make_scorer(str(default_model_path()), cfg.chunk, cfg.threads or None,
                         in_process=True, nearest=cfg.nearest)
    try:
        for name, occ, _ in maps(folder)[:-1]:  # not the 4000 x 4000 map of rooms
            medians: dict[str, list[float]] = {"clipped": [], "whole": []}
            for k, (x, y) in enumerate(positions(occ, step)):
                try:
                    polygon = derive_room(occ, x, y).polygon
                except RoomError:
                    continue
                grid = grid_for(cfg, (x, y, 0.0))
                for key, clip in (("clipped", cfg.room_clip_m), ("whole", 0.0)):
                    bounds = replace(Bounds.of(cfg), room_clip_m=clip)
                    net = learned_room(polygon, bounds, (x, y))
                    res = scorer.costmap(map_job((name, k, key), Scene(room=net), grid, cfg,
                                                 (x, y, 0.0), polygon))
                    cost = published(res.costmap, cfg).cost
                    medians[key].append(float(np.median(cost[cost >= 0])))
            print(f"{name}: empty floor, median cost over {len(medians['whole'])} positions "
                  f"{step:g} m apart: {statistics.median(medians['clipped']):g} (as the node "
                  f"gives the room, room_clip_m {cfg.room_clip_m:g}; worst position "
                  f"{max(medians['clipped']):g}), {statistics.median(medians['whole']):g} with "
                  f"the whole room (worst {max(medians['whole']):g})", flush=True)
    finally:
        scorer.close()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=Path, default=ROOT.parent / "shared" / "maps")
    p.add_argument("--step", type=float, default=2.0)
    p.add_argument("--picture", type=Path, default=None)
    p.add_argument("--floor", action="store_true")
    p.add_argument("--socnav", type=Path, default=None, metavar="FILE")
    args = p.parse_args()
    if args.socnav:
        print(json.dumps(socnav_round_trip(args.socnav, args.picture), indent=1))
        return 0
    if args.floor:
        floor_costs(args.step, args.maps)
        return 0
    sweep(args.step, args.maps)
    if args.picture:
        house = load_map(args.maps / "aws_small_house" / "map.yaml")
        marked = json.loads(MARKED.read_text())["rooms"]
        rooms = [derive_room(house, *(float(v) for v in np.array(spec["polygon"]).mean(axis=0)))
                 for spec in marked.values()]
        picture(house, rooms, args.picture)
        print(f"picture: {args.picture}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
