"""Time the `sngnn soak` scene's costmaps in one process, without ROS (docs/node.md).

The scene is the soak publisher's: 8 people walking in a 12 m room (seed 0),
2 objects, the robot on a 1 m circle; each map is the node's default (8 m at
0.05 m around the robot, adaptive, the robot's heading), made like the
inference process makes it (`sngnn_ros.estimator.scorer`). Prints p50 / p95 / max of
the compute time per map.

    .venv/bin/python tools/soak_scene_maps.py                 # back to back
    .venv/bin/python tools/soak_scene_maps.py --gap 0.15      # 150 ms idle between maps
    .venv/bin/python tools/soak_scene_maps.py --hog 1         # another process holds a core
    .venv/bin/python tools/soak_scene_maps.py --gap 0.15 --spinners 2  # idle cores kept awake
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from sngnn_ros.core.resources import default_model_path
from sngnn_ros.core.scene import Entity
from sngnn_ros.estimator.estimation import map_job
from sngnn_ros.estimator.node_config import EstimatorConfig
from sngnn_ros.estimator.pipeline import Snapshot, build_scene, grid_for
from sngnn_ros.estimator.scorer import LocalScorer, MapJob
from sngnn_ros.ros.soak import object_poses, robot_pose, room_polygon, step, walkers

SPIN = "while True: pass"


def jobs(n: int, dt: float) -> list[MapJob]:
    """The maps of the soak's first n periods of dt seconds, as the node makes them."""
    cfg = EstimatorConfig()
    room = room_polygon()
    objects = tuple(Entity(k, *p) for k, p in enumerate(object_poses(2, 0)))
    people = walkers(8, 0)
    out = []
    for i in range(n):
        step(people, dt)
        robot = robot_pose(i * dt)
        snap = Snapshot(i, "map", tuple(Entity(k, *p[:3]) for k, p in enumerate(people)),
                        objects, room, robot, None, 0, 0)
        scene, _ = build_scene(snap, cfg)
        out.append(map_job(i, scene, grid_for(cfg, robot), cfg, robot))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maps", type=int, default=60)
    ap.add_argument("--gap", type=float, default=0.0, help="idle time between maps [s]")
    ap.add_argument("--hog", type=int, default=0,
                    help="processes spinning at normal priority meanwhile (cores held)")
    ap.add_argument("--spinners", type=int, default=0,
                    help="processes spinning at nice 19 meanwhile (keep idle cores awake)")
    args = ap.parse_args(argv)
    cfg = EstimatorConfig()
    scorer = LocalScorer(str(default_model_path()), cfg.chunk, cfg.threads or None)
    todo = jobs(args.maps + 3, 0.2)
    procs = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(args.hog)]
    procs += [subprocess.Popen(["nice", "-n", "19", sys.executable, "-c", SPIN])
              for _ in range(args.spinners)]
    try:
        for job in todo[:3]:  # warm-up
            scorer.costmap(job)
        times = []
        for job in todo[3:]:
            time.sleep(args.gap)
            times.append(scorer.costmap(job).compute_s)
    finally:
        for p in procs:
            p.kill()
    ms = np.array(times) * 1e3
    print(f"{args.maps} maps, gap {args.gap:g} s, {args.hog} hog(s), {args.spinners} "
          f"spinner(s): compute p50 {np.percentile(ms, 50):.1f}  p95 "
          f"{np.percentile(ms, 95):.1f}  max {ms.max():.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
