"""`sngnn bounds`: what dropping far people and objects changes in published maps."""

from __future__ import annotations

import argparse
import json
import sys

from .common import model_arg

HELP = ("what dropping people and objects beyond a radius of the grid changes in published "
        "maps (how relevance_radius_m was chosen)")


def add_arguments(bd: argparse.ArgumentParser) -> None:
    bd.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    bd.add_argument("--radii", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 6.0, 8.0],
                    help="radii to try [m]")
    bd.add_argument("--size", type=float, default=8.0,
                    help="side of the robot-centred grid [m] (default 8, the node's)")
    bd.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    bd.add_argument("--json", action="store_true", help="print a JSON list on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.scene import read_socnav1
    from ..estimator.bounds import radius_effect

    try:
        scenes = [ls.scene for ls in read_socnav1(args.data)]
        rows = radius_effect(scenes, model_arg(args.model), args.radii, size_m=args.size)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn bounds: {exc}", file=sys.stderr)
        return 2
    print(f"{args.size:g} m x {args.size:g} m robot-centred map at 0.1 m, {len(scenes)} scenes "
          f"of {args.data}")
    print("| radius [m] | scenes losing entities | max abs change of compliance at the robot "
          "| max share of changed cells | scenes with changed cells |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['radius_m']:g} | {r['scenes_losing_entities']} | "
              f"{r['max_abs_delta_compliance_at_robot']:.5f} | "
              f"{100 * r['max_share_changed_cells']:.2f} % | {r['scenes_with_changed_cells']} |")
    if args.json:
        print(json.dumps(rows))
    return 0
