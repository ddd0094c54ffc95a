"""`sngnn bench`: the costmap engine's speed, per pose or as whole (adaptive) maps."""

from __future__ import annotations

import argparse
import json
import sys

from .common import adaptive_settings, add_adaptive_arguments

HELP = "costmap engine speed vs a per-pose loop and PyG"


def add_arguments(b: argparse.ArgumentParser) -> None:
    b.add_argument("--model", help="checkpoint (default: the shipped model)")
    b.add_argument("--data", help="SocNav1 file to take scenes from (default: dev split, "
                   "else the bundled scene)")
    b.add_argument("--poses", type=int, nargs="+", default=[1, 100, 1000, 6400, 10000])
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--threads", type=int, default=2)
    b.add_argument("--no-pyg", action="store_true", help="skip the PyTorch Geometric baseline")
    b.add_argument("--workers", type=int, help="engine worker threads (default: one per core, "
                   "at most 4; 1 = torch's own threading)")
    b.add_argument("--backend", choices=["auto", "c", "torch"], default="auto",
                   help="engine's forward pass: the C extension, torch ops, or auto (the "
                   "extension when built)")
    b.add_argument("--kernel-level", choices=["avx512", "avx2", "base"],
                   help="run this build of the C forward pass instead of the widest the CPU "
                   "has, its weights padded as such a CPU pads them (to measure what an "
                   "AVX2-only or other CPU gets)")
    b.add_argument("--memory-poses", type=int, default=40000,
                   help="poses scored in a fresh process to measure peak memory")
    b.add_argument("--adaptive", action="store_true", help="instead: whole costmaps, exact "
                   "against adaptive evaluation, for the maps of issues 12 and 45 (see "
                   "docs/speed.md)")
    add_adaptive_arguments(b)
    from ..core.nearest import SOCNAV1_MAX_OBJECTS, SOCNAV1_MAX_PEOPLE

    b.add_argument("--nearest-people", type=int, default=SOCNAV1_MAX_PEOPLE,
                   help="adaptive: each pose sees its nearest this many people (default "
                        f"{SOCNAV1_MAX_PEOPLE}, SocNav1's most; 0 = all, as before issue #23's "
                        "crowd fix)")
    b.add_argument("--nearest-objects", type=int, default=SOCNAV1_MAX_OBJECTS,
                   help=f"adaptive: the same for objects (default {SOCNAV1_MAX_OBJECTS}; 0 = all)")
    b.add_argument("--json", action="store_true", help="print a JSON object on the last line")


def run(args: argparse.Namespace) -> int:
    from ..core.engine import _gat_kernel
    from ..offline.bench import run_adaptive_bench, run_bench

    if args.kernel_level:
        try:
            if _gat_kernel is None:
                raise ValueError("the C extension is not built")
            _gat_kernel.set_forward_level(args.kernel_level)
        except ValueError as exc:
            print(f"sngnn bench: --kernel-level {args.kernel_level}: {exc}", file=sys.stderr)
            return 2
    if args.adaptive:
        from ..core.nearest import Nearest

        result = run_adaptive_bench(model_path=args.model, data=args.data, repeats=args.repeats,
                                    threads=args.threads, workers=args.workers,
                                    settings=adaptive_settings(args),
                                    nearest=Nearest(args.nearest_people, args.nearest_objects))
    else:
        result = run_bench(model_path=args.model, data=args.data, poses=args.poses,
                           repeats=args.repeats, pyg=not args.no_pyg, threads=args.threads,
                           memory_poses=args.memory_poses, workers=args.workers,
                           backend=args.backend)
    if args.json:
        print(json.dumps(result))
    return 0
