"""`sngnn orientation`: what an unknown facing direction costs (MSE per assumed heading)."""

from __future__ import annotations

import argparse
import json
import sys

from .common import model_arg

HELP = ("what an unknown facing direction costs: MSE with every human's yaw replaced by each "
        "candidate default (sngnn_ros.estimator.tracks)")


def add_arguments(o: argparse.ArgumentParser) -> None:
    o.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    o.add_argument("--model", help="checkpoint (default: the shipped model) or 'proxemics'")
    o.add_argument("--seeds", type=int, default=5, help="draws for the 'random' row (0 = skip)")
    o.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.scene import read_socnav1
    from ..offline.evaluate import model_name
    from ..offline.orientation import orientation_study

    try:
        scenes = read_socnav1(args.data)
        model = model_arg(args.model)
        rows = orientation_study(model, scenes, seeds=args.seeds)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn orientation: {exc}", file=sys.stderr)
        return 2
    name = model_name(model)
    print(f"humans' yaw replaced by each assumption, {len(scenes)} scenes of {args.data}:")
    print(f"{'assumed heading':<16} {'MSE given links':>16} {'MSE inferred links':>19}")
    for r in rows:
        extra = (f" (random: mean of {r['seeds']} draws, std {r['mse_given_links_std']:.5f} / "
                 f"{r['mse_inferred_links_std']:.5f})" if r["policy"] == "random" else "")
        print(f"{r['policy']:<16} {r['mse_given_links']:>16.5f} "
              f"{r['mse_inferred_links']:>19.5f}{extra}")
    if args.json:
        print(json.dumps({"data": str(args.data), "model": str(name), "rows": rows}))
    return 0
