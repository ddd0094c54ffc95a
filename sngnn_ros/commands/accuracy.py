"""`sngnn accuracy`: the adaptive costmap's error against the exact one over SocNav1 scenes."""

from __future__ import annotations

import argparse
import json
import sys

from .common import adaptive_settings, add_adaptive_arguments, default_data_dir

HELP = ("error of the adaptive costmap against the exact one over a SocNav1 file (published "
        "costs 0..100)")


def add_arguments(a: argparse.ArgumentParser) -> None:
    a.add_argument("--data", help="SocNav1 file (default: $SNGNN_DATA or ../shared/socnav1 dev)")
    a.add_argument("--model", help="checkpoint (default: the shipped model)")
    a.add_argument("--scenes", help="range START:STOP of scenes (0-based; default all)")
    a.add_argument("--maps", nargs="+", metavar="SIZE:RES:HEADINGS",
                   help="map kinds, e.g. 8:0.05:1 (fixed heading) 8:0.1:8 (worst of 8); "
                   "default 8 m at 0.1 and 0.05 m, fixed and worst of 8")
    add_adaptive_arguments(a)
    a.add_argument("--merge", nargs="+", metavar="JSON",
                   help="merge the --json outputs of disjoint --scenes runs instead")
    a.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..offline.accuracy import report

    try:
        stats, settings, ranges, data = _merged(args) if args.merge else _measured(args)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        print(f"sngnn accuracy: {exc}", file=sys.stderr)
        return 2
    result = report(stats, settings) | {"scene_ranges": ranges, "data": sorted(data)[0]}
    print(f"scenes {ranges} of {result['data']}")
    if args.json:
        print(json.dumps(result))
    return 0


def _merged(args: argparse.Namespace) -> tuple:
    """(stats, settings, scene ranges, data files) of the --json outputs named by --merge."""
    from ..offline.accuracy import merge_reports

    parts = []
    for path in args.merge:
        with open(path, encoding="utf-8") as fh:
            parts.append(json.loads(fh.read().strip().splitlines()[-1]))
    stats, settings = merge_reports(parts)
    ranges = sorted(tuple(r) for p in parts for r in p.get("scene_ranges", []))
    return stats, settings, ranges, {p.get("data") for p in parts}


def _measured(args: argparse.Namespace) -> tuple:
    """(stats, settings, scene ranges, data files) of the maps this run measures."""
    from ..core.scene import read_socnav1
    from ..offline.accuracy import DEFAULT_KINDS, MapKind, measure

    settings = adaptive_settings(args)
    data_path = args.data or str(default_data_dir() / "socnav_dev.json")
    scenes = read_socnav1(data_path)
    lo, hi = 0, len(scenes)
    if args.scenes:
        a, _, b = args.scenes.partition(":")
        lo, hi = int(a or 0), min(int(b or len(scenes)), len(scenes))
    kinds = DEFAULT_KINDS
    if args.maps:
        kinds = tuple(MapKind(float(sz), float(res), int(h)) for sz, res, h in
                      (m.split(":") for m in args.maps))
    import torch

    from ..core.engine import ComplianceEstimator

    torch.set_num_threads(2)
    est = ComplianceEstimator.load(args.model)
    stats = measure(est, scenes[lo:hi], kinds, settings)
    return stats, settings, [(lo, hi)], {data_path}
