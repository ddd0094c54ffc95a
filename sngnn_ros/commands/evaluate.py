"""`sngnn evaluate`: the MSE of one or more models over a SocNav1 file."""

from __future__ import annotations

import argparse
import json
import sys

from .common import model_arg

HELP = "MSE (0..1 scale) of a model over a SocNav1 file"


def add_arguments(e: argparse.ArgumentParser) -> None:
    e.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    e.add_argument("--model", nargs="+", action="extend",
                   help="checkpoint path (default: the shipped model) or 'proxemics'; several: "
                   "each, then the mean of their scores (an ensemble); F0.pt,F1.pt,...: the "
                   "models of `sngnn train --folds K --fold 0..K-1`, each scoring the scenes "
                   "of its fold of the training split (a K-fold estimate)")
    e.add_argument("--bootstrap", type=int, default=2000, metavar="N",
                   help="with several models: each one's MSE minus the first's, with its spread "
                   "over N paired resamples of the scenes (0 = off)")
    e.add_argument("--links", choices=("given", "inferred", "none"), default="given",
                   help="the scenes' interactions: SocNav1's hand-made ones (default), those the "
                   "node infers by default (what a tracker without interactions gets), or none")
    e.add_argument("--nearest-people", type=int, metavar="K",
                   help="score each scene with only the K people nearest the robot, as the "
                   "node does with its nearest_people K (networks only; default: every "
                   "person, as SocNav1 labelled the scenes)")
    e.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.scene import read_socnav1
    from ..offline.evaluate import Ensemble, paired_difference, scene_errors, summary, with_links

    try:
        models = [model_arg(m) for m in (args.model or [None])]
        if args.nearest_people is not None:
            models = [nearest_only(m, args.nearest_people) for m in models]
        scenes = with_links(read_socnav1(args.data), args.links)
        if len(models) > 1:
            models.append(Ensemble(models))
        errors = [scene_errors(m, scenes) for m in models]
        results = [dict(summary(m, e), data=args.data, links=args.links)
                   for m, e in zip(models, errors, strict=True)]
        if args.bootstrap and len(models) > 1:
            for r, e in zip(results[1:], errors[1:], strict=True):
                r["vs_first"] = paired_difference(errors[0], e, args.bootstrap)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"sngnn evaluate: {exc}", file=sys.stderr)
        return 2
    names = [*(args.model or ["shipped model"]), None]
    for name, r in zip(names, results, strict=False):
        label = r["model"] if name is None else f"{r['model']} ({name})"
        line = f"{label}: MSE {r['mse']:.5f} over {r['n']} scenes of {args.data}"
        if args.links != "given":
            line += f" ({args.links} links)"
        if "vs_first" in r:
            v = r["vs_first"]
            line += (f"; minus the first: {v['diff']:+.5f} (paired bootstrap sd {v['sd']:.5f}, "
                     f"95 % {v['low']:+.5f}..{v['high']:+.5f})")
        print(line)
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else
                         {**results[-1], "members": results[:-1]}))
    return 0


def nearest_only(model, people: int):
    """`model` (a network) scoring with only its `people` nearest people at the robot."""
    from ..core.engine import ComplianceEstimator
    from ..offline.evaluate import NearestOnly

    if people < 1 or not isinstance(model, ComplianceEstimator):
        raise ValueError("--nearest-people needs K >= 1 and a network (a .pt, not "
                         "proxemics nor fold models)")
    return NearestOnly(model, people)
