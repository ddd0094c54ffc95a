"""`sngnn heatmap`: a scene and its compliance heat map (or the published map) as a PNG."""

from __future__ import annotations

import argparse
import sys

HELP = "draw a scene and its compliance heat map to a PNG"


def add_arguments(h: argparse.ArgumentParser) -> None:
    h.add_argument("scene", help="SocNav1 JSON-lines file")
    h.add_argument("-o", "--output", required=True, help="PNG to write")
    h.add_argument("--index", type=int, default=0, help="line of the file (0-based)")
    h.add_argument("--model", help="checkpoint (default: the shipped model) or 'proxemics'")
    h.add_argument("--resolution", type=float, default=0.05, help="[m/cell]")
    h.add_argument("--yaw", type=float, default=0.0,
                   help="robot heading at every cell [rad] (REP 103, 0 = the scene's +x)")
    h.add_argument("--headings", type=int, default=0,
                   help="if > 0, take the worst case over this many headings instead of --yaw")
    h.add_argument("--published", action="store_true",
                   help="draw instead the OccupancyGrid the node publishes at its default "
                   "parameters (8 m x 8 m at 0.05 m, robot at the origin facing +x): cost "
                   "0..100 white to black, unknown in teal, as a map viewer shows it")


def run(args: argparse.Namespace) -> int:
    from ..offline.grid_image import draw_published_grid
    from ..offline.heatmap import draw_heatmap

    try:
        if args.published:
            if args.model == "proxemics":
                raise ValueError("--published draws the node's map: a checkpoint, not proxemics")
            out = draw_published_grid(args.scene, args.output, index=args.index, model=args.model)
        else:
            out = draw_heatmap(args.scene, args.output, index=args.index, model=args.model,
                               resolution=args.resolution, yaw=args.yaw, headings=args.headings)
    except (OSError, ValueError, RuntimeError, ImportError) as exc:
        print(f"sngnn heatmap: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0
