"""The speed of `sngnn bag` (issue 46): a bag of 8 walking people, the node's defaults.

Writes a recording (`sngnn_ros.offline.bag.synth.walkers_recording`: 8 people walking
at 0.6..1.4 m/s around a standing robot on /tf, people at 10 Hz, tf at 20 Hz) as an
MCAP, runs `sngnn bag` on it at the node's defaults (8 m at 0.05 m, 5 Hz, adaptive)
for each --jobs given, and prints the real-time factor of each (bag seconds per wall
second, once the model is loaded and the workers started; and with their start-up).
A benchmark, not a test: run it with nothing else heavy on the machine.

    .venv/bin/python tools/bag_bench.py [--seconds 60] [--jobs 1 2]
    .venv/bin/python tools/bag_bench.py --write walkers   # only write the bag (walkers/)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from sngnn_ros.offline.bag.synth import walkers_recording, write_bag


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="bag length [s]")
    p.add_argument("--people", type=int, default=8)
    p.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    p.add_argument("--write", type=Path, help="only write the bag into this new folder")
    args = p.parse_args()
    if args.write is not None:
        print(write_bag(args.write, walkers_recording(args.people, args.seconds)))
        return 0
    sngnn = str(Path(sys.executable).with_name("sngnn"))
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_bag(Path(tmp, "walkers"), walkers_recording(args.people, args.seconds))
        print(f"{args.people} walking people, {args.seconds:g} s, {os.cpu_count()} cores")
        for jobs in args.jobs:
            out = Path(tmp, f"out{jobs}.mcap")
            res = subprocess.run([sngnn, "bag", str(bag), "-o", str(out), "-p",
                                  "global_frame:=map", "-p", "robot_pose_source:=tf",
                                  "--jobs", str(jobs), "--json", "--quiet"],
                                 capture_output=True, text=True, check=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            total = r["wall_s"] + r["startup_s"]
            print(f"--jobs {jobs}: {r['maps']} maps in {r['wall_s']:.1f} s: "
                  f"{r['realtime_factor']:.1f}x real time ({r['startup_s']:.1f} s to start; "
                  f"{args.seconds / total:.1f}x with it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
