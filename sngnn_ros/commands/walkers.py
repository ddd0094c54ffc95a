"""`sngnn walkers`: on real pedestrians, does a walker's future position cost more than the
point as far behind them? (issue 24)"""

from __future__ import annotations

import argparse
import json
import sys

from .common import model_arg

HELP = ("real pedestrians (obsmat.txt): does a walker's future position cost more than the "
        "point as far behind them? (issue 24)")


def add_arguments(w: argparse.ArgumentParser) -> None:
    from ..core.motion import DEFAULT_HORIZON_S, DEFAULT_MIN_SPEED, DEFAULT_STEPS

    w.add_argument("--data", required=True, help="a sequence folder with obsmat.txt, or a "
                   "folder of them")
    w.add_argument("--model", help="checkpoint (default: the shipped model) or 'proxemics'")
    w.add_argument("--horizon", type=float, nargs="+", default=[DEFAULT_HORIZON_S],
                   help=f"prediction horizon(s) [s] to measure, 0 = off (default "
                   f"{DEFAULT_HORIZON_S:g}, the node's motion_horizon_s)")
    w.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                   help=f"predicted nodes per walker (default {DEFAULT_STEPS}, the node's)")
    w.add_argument("--min-speed", type=float, default=DEFAULT_MIN_SPEED,
                   help=f"[m/s] slower people stand (default {DEFAULT_MIN_SPEED:g}, the node's)")
    w.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.motion import Motion
    from ..offline.evaluate import model_name
    from ..offline.walkers import format_study, walkers_study

    try:
        model = model_arg(args.model)
        motions = [Motion(horizon_s=h, steps=args.steps, min_speed=args.min_speed)
                   for h in args.horizon]
        study = walkers_study(model, args.data, motions)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn walkers: {exc}", file=sys.stderr)
        return 2
    study["model"] = str(model_name(model))
    print(format_study(study, study["model"]))
    if args.json:
        print(json.dumps(study))
    return 0
