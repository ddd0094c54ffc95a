"""`sngnn bag`: a recorded ROS 2 bag in, the node's social costmaps out (an MCAP), without
ROS (issue 46; docs/bags.md)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HELP = ("a recorded ROS 2 bag (.db3 or .mcap) in, the node's social costmaps, compliance, "
        "markers and diagnostics out as one MCAP, without ROS (issue 46)")


def add_arguments(b: argparse.ArgumentParser) -> None:
    b.add_argument("bag", type=Path, help="the bag: a .db3 or .mcap file, or its folder")
    b.add_argument("-o", "--out", type=Path, required=True,
                   help="the output .mcap (written only when complete)")
    b.add_argument("-p", dest="params", action="append", default=[], metavar="NAME:=VALUE",
                   help="a node parameter, as --ros-args -p takes it (markers defaults to "
                        "true here)")
    b.add_argument("--params", dest="files", action="append", default=[], type=Path,
                   metavar="FILE.yaml", help="a ROS 2 parameters file (sngnn_estimator's or "
                   "/**'s ros__parameters), applied before -p")
    b.add_argument("-r", dest="remaps", action="append", default=[], metavar="OLD:=NEW",
                   help="read the node's topic OLD from the bag's NEW, as --ros-args -r")
    b.add_argument("--jobs", type=int, default=min(4, os.cpu_count() or 1),
                   help="maps scored at once, in worker processes (default: one per core, "
                        "at most 4; 1 = in this process)")
    b.add_argument("--copy", choices=("all", "inputs", "none"), default="all",
                   help="which of the bag's topics are copied into OUT (default all: the "
                        "camera beside the costmap)")
    b.add_argument("--summary", type=Path, metavar="PNG",
                   help="also draw compliance over time and the share of time above each cost")
    b.add_argument("--json", action="store_true",
                   help="print a JSON object on the last line (real-time factor, maps, ...)")
    b.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..estimator.scorer import ScorerError
    from ..offline.bag.options import OptionError
    from ..offline.bag.source import BagError

    try:
        return _run(args)
    except (OptionError, BagError, ScorerError, OSError) as exc:
        print(f"sngnn bag: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"sngnn bag: interrupted: {args.out} not written", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    from ..offline.bag.maps import MapPool
    from ..offline.bag.run import prepare, replay_into, start_replay, warnings

    bar = _progress_bar(args)

    def show(message: str) -> None:
        (bar.write if bar is not None else print)(f"sngnn bag: warning: {message}",
                                                   file=sys.stderr)

    if args.jobs < 1:
        raise _option_error("--jobs must be at least 1")
    t0 = time.perf_counter()
    job = prepare(args.bag, args.params, args.files, args.remaps, show)
    with job.source:
        cfg = job.cfg
        pool = MapPool(job.model_path, cfg.chunk, cfg.nearest, args.jobs, cfg.threads or 1)
        try:
            start_replay(job, pool)
            if bar is not None:
                bar.total = round(max(0.0, (job.source.end_ns - job.source.start_ns) * 1e-9), 1)
            startup_s = time.perf_counter() - t0
            outcome = replay_into(job, args.out, args.copy, _updater(bar))
            outcome.startup_s = startup_s
        except BaseException:
            pool.close(cancel=True)
            raise
        finally:
            if bar is not None:
                bar.close()
        pool.close()
    for note in warnings(outcome, job):
        print(f"sngnn bag: warning: {note}", file=sys.stderr)
    print(f"sngnn bag: {args.out}: {outcome.maps} maps from {outcome.duration_s:.1f} s of bag "
          f"in {outcome.wall_s:.1f} s ({outcome.realtime_factor:.1f}x real time, "
          f"--jobs {args.jobs}; {outcome.startup_s:.1f} s to start)")
    if args.summary is not None:
        _summary(args.summary, outcome, cfg, args.bag)
    if args.json:
        print(json.dumps(outcome.as_json(args.jobs) | {"bag": str(args.bag),
                                                       "out": str(args.out)}))
    return 0


def _option_error(message: str) -> Exception:
    from ..offline.bag.options import OptionError

    return OptionError(message)


def _progress_bar(args: argparse.Namespace):
    if args.quiet:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=0.0, unit="s", unit_scale=False, desc="bag time", file=sys.stderr,
                bar_format="{desc}: {n:.1f}/{total} s |{bar}| {elapsed} [{rate_fmt}]")


def _updater(bar):
    if bar is None:
        return None

    def update(t_s: float) -> None:
        if t_s - bar.n >= 0.5:
            bar.update(t_s - bar.n)

    return update


def _summary(path: Path, outcome, cfg, bag: Path) -> None:
    from ..offline.bag.summary import draw_summary

    if not outcome.compliance:
        print("sngnn bag: warning: no compliance published (no robot pose): no --summary",
              file=sys.stderr)
        return
    times, scores = zip(*outcome.compliance, strict=True)
    try:
        draw_summary(path, times, scores, cfg.cost_exponent, cfg.max_cost, bag.name,
                     cfg.cost_shape)
    except ImportError:
        print("sngnn bag: warning: --summary needs matplotlib (the viz extra)", file=sys.stderr)
        return
    print(f"sngnn bag: {path}: compliance over time and the share of time above each cost")
