"""`sngnn compare`: the paper's Table 1 at the full training budget (resumable)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import default_data_dir, missing_file

HELP = ("the paper's Table 1 at the full training budget: every architecture trained with the "
        "teacher's recipe, several seeds (resumable), then its cost per pose")


def add_arguments(c: argparse.ArgumentParser) -> None:
    from ..offline.search.compare import DEFAULT_RESULTS, DEFAULT_RUNS

    c.add_argument("--rows", default="all",
                   help="'all' or comma-separated rows such as gat_t1,rgcn_t2")
    c.add_argument("--optional", action="store_true",
                   help="with --rows all: also gat on transform 2 and ggnn on transform 1")
    c.add_argument("--seeds", type=int, default=3, help="seeds per row (1, 2, 3, ...)")
    c.add_argument("--jobs", type=int, default=2,
                   help="single-thread trainings run side by side (default: 2, one per core)")
    c.add_argument("--results", default=DEFAULT_RESULTS, help="the record (JSON lines)")
    c.add_argument("--runs", default=DEFAULT_RUNS, help="checkpoints, cards and logs of the runs")
    c.add_argument("--retime", action="store_true",
                   help="train nothing: time every row's cost per pose again (after an engine "
                   "change; the table shows the newest timing) and render the table")
    c.add_argument("--table-only", action="store_true",
                   help="only render the table from the record")
    c.add_argument("--out", help="markdown file to put the table in (between its markers)")
    c.add_argument("--train", help="training split (default: $SNGNN_DATA or ../shared/socnav1)")
    c.add_argument("--dev", help="development split")


def run(args: argparse.Namespace) -> int:
    from ..offline.search import compare
    from ..offline.search.markdown import write_between

    data = default_data_dir()
    dev = Path(args.dev or data / "socnav_dev.json")
    try:
        rows = compare.select_rows(args.rows, args.optional)
    except ValueError as exc:
        print(f"sngnn compare: {exc}", file=sys.stderr)
        return 2
    failures = 0
    train = Path(args.train or data / "socnav_training.json")
    needed = (dev,) if args.retime else () if args.table_only else (train, dev)
    if (p := missing_file(needed)) is not None:
        print(f"sngnn compare: data file not found: {p} (use --train/--dev or "
              "SNGNN_DATA)", file=sys.stderr)
        return 2
    if args.retime:
        compare.measure_costs(rows, args.results, dev, again=True)
    elif not args.table_only:
        seeds = range(1, args.seeds + 1)  # seed 1 is the shipped teacher's
        failures = compare.run_plan(rows, seeds, args.results, args.runs, jobs=args.jobs,
                                    train_args=["--train", str(train), "--dev", str(dev)])
        compare.measure_costs(rows, args.results, dev)  # after training: the machine is idle
    text = compare.table(rows, args.results)
    print(text)
    if args.out:
        write_between(args.out, text + "\n", compare.BEGIN, compare.END)
    return 1 if failures else 0
