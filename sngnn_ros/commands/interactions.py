"""`sngnn interactions`: how well the node's geometric interaction rule recovers SocNav1's
links, and what its links cost a model."""

from __future__ import annotations

import argparse
import json
import math
import sys

from .common import model_arg

HELP = ("how well the geometric interaction rule (the node's, when no interactions are "
        "published) recovers SocNav1's links")


def add_arguments(i: argparse.ArgumentParser) -> None:
    i.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    from ..core.interactions import FACING_DEG, HH_DISTANCE, HO_DISTANCE

    i.add_argument("--hh-distance", type=float, default=HH_DISTANCE,
                   help=f"[m] (node default {HH_DISTANCE:g})")
    i.add_argument("--ho-distance", type=float, default=HO_DISTANCE,
                   help=f"[m] (node default {HO_DISTANCE:g})")
    i.add_argument("--facing-deg", type=float, default=FACING_DEG,
                   help=f"[deg] (node default {FACING_DEG:g})")
    i.add_argument("--model", default=None, help="checkpoint scored with given, inferred and no "
                   "links (default: the shipped model; 'none' to skip)")
    i.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.interactions import link_agreement
    from ..core.scene import read_socnav1
    from ..offline.evaluate import evaluate_scenes, with_links

    rule = {"hh_distance": args.hh_distance, "ho_distance": args.ho_distance,
            "facing_angle": math.radians(args.facing_deg)}
    try:
        scenes = read_socnav1(args.data)
        result = link_agreement([ls.scene for ls in scenes], **rule)
        result |= {"data": str(args.data), "hh_distance": args.hh_distance,
                   "ho_distance": args.ho_distance, "facing_deg": args.facing_deg}
        if args.model != "none":
            model = model_arg(args.model)
            given = evaluate_scenes(model, scenes)
            result["model"] = given["model"]
            result["mse_given_links"] = given["mse"]
            result["mse_inferred_links"] = evaluate_scenes(
                model, with_links(scenes, "inferred", **rule))["mse"]
            result["mse_no_links"] = evaluate_scenes(model, with_links(scenes, "none"))["mse"]
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn interactions: {exc}", file=sys.stderr)
        return 2
    print(f"rule {args.hh_distance:g} m / {args.ho_distance:g} m / {args.facing_deg:g} deg on "
          f"{args.data}: precision {result['precision']:.3f}, recall {result['recall']:.3f} "
          f"({result['inferred']} inferred, {result['links']} given links)")
    if "model" in result:
        print(f"{result['model']} MSE with the given links {result['mse_given_links']:.5f}, "
              f"inferred {result['mse_inferred_links']:.5f}, none {result['mse_no_links']:.5f}")
    if args.json:
        print(json.dumps(result))
    return 0
