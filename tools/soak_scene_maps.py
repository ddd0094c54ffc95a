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
import math
import subprocess
import sys
import time

import numpy as np

from sngnn_ros.core.adaptive import AdaptiveSettings
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.scene import Entity
from sngnn_ros.estimator.node_config import EstimatorConfig
from sngnn_ros.estimator.pipeline import Snapshot, build_scene, grid_for, headings_for
from sngnn_ros.estimator.scorer import MapJob, _make_map, _PlanCache
from sngnn_ros.ros.soak import ROOM_HALF, _step, _walkers

SPIN = "while True: pass"


def jobs(n: int, dt: float) -> list[MapJob]:
    cfg = EstimatorConfig()
    h = ROOM_HALF
    room = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
    objects = (Entity(100, -4.0, 4.0, 0.0), Entity(101, 4.0, -4.0, math.pi))
    walkers = _walkers(8, 0)
    out = []
    for i in range(n):
        _step(walkers, dt)
        a = 0.2 * i * dt
        robot = (math.cos(a), math.sin(a), a + math.pi / 2)
        people = tuple(Entity(k, *walkers[k, :3]) for k in range(len(walkers)))
        scene, _ = build_scene(Snapshot(i, "map", people, objects, room, robot, None, 0, 0), cfg)
        out.append(MapJob(i, scene, grid_for(cfg, robot, None), headings_for(cfg, robot), -1,
                          robot, cfg.evaluation,
                          AdaptiveSettings.for_tolerance(cfg.adaptive_tolerance)))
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
    est = ComplianceEstimator.load()
    plans = _PlanCache(est)
    todo = jobs(args.maps + 3, 0.2)
    procs = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(args.hog)]
    procs += [subprocess.Popen(["nice", "-n", "19", sys.executable, "-c", SPIN])
              for _ in range(args.spinners)]
    try:
        for job in todo[:3]:  # warm-up
            _make_map(est, plans, job, None)
        times = []
        for job in todo[3:]:
            time.sleep(args.gap)
            t0 = time.perf_counter()
            _make_map(est, plans, job, None)
            times.append(time.perf_counter() - t0)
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
