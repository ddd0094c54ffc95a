"""`sngnn search`: the hyper-parameter search over the paper's architectures (Optuna)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .common import default_data_dir, missing_file, search_modules

HELP = ("hyper-parameter search over the paper's architectures on Optuna studies (resumable; "
        "many workers may share one storage)")


def add_arguments(s: argparse.ArgumentParser) -> None:
    from ..offline.search.defaults import (
        DEFAULT_PRUNER,
        DEFAULT_STORAGE,
        DEFAULT_STUDY,
        GRACE_S,
        PRUNER_NAMES,
        SAMPLERS,
    )

    s.add_argument("--arch", default="all", help="'all' or comma-separated names")
    s.add_argument("--transform", choices=("1", "2", "both"), default="both")
    s.add_argument("--trials", type=int, default=2, help="trials per architecture and transform")
    s.add_argument("--minutes", type=float, help="start no trial after this many minutes")
    s.add_argument("--epochs", type=int, default=4, help="epoch cap per trial")
    s.add_argument("--trial-minutes", type=float, default=2.0, help="wall-clock cap per trial")
    s.add_argument("--space", choices=("cpu", "paper"), default="cpu",
                   help="sizes: the paper's Table 2 ranges or a CPU-sized version")
    s.add_argument("--lr-range", choices=("wide", "paper"), default="wide",
                   help="learning rate: wide 1e-4..5e-3 or the paper's 1e-6..1e-4")
    s.add_argument("--ema", type=float, default=0.0, help="weight averaging decay (0 = off)")
    s.add_argument("--threads", type=int, default=1)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--storage", default=DEFAULT_STORAGE,
                   help="Optuna storage URL shared by all workers (default: %(default)s; "
                   "for several machines a PostgreSQL database, "
                   "postgresql+psycopg://USER@HOST:5432/DATABASE, password in ~/.pgpass)")
    s.add_argument("--study", default=DEFAULT_STUDY,
                   help="search name: its studies are <study>:<arch>:t<transform>")
    s.add_argument("--sampler", choices=SAMPLERS, default="paired",
                   help="paired: trial k is the same seeded draw for every architecture "
                   "(default); tpe: Optuna's TPE per architecture (not paired)")
    s.add_argument("--pruner", choices=PRUNER_NAMES, default=DEFAULT_PRUNER,
                   help="stop losing trials after an epoch (default %(default)s, chosen by "
                   "measurement: docs/architectures.md)")
    s.add_argument("--grace", type=int, default=GRACE_S, metavar="SECONDS",
                   help="a running trial without a heartbeat for this long is taken as lost "
                   "(its worker died) and rerun (default %(default)s; heartbeats every "
                   "grace/4.5 s)")
    s.add_argument("--import-jsonl", metavar="FILE",
                   help="only import an old JSON-lines results file into the study, then exit")
    s.add_argument("--train", help="training split (default: $SNGNN_DATA or ../shared/socnav1)")
    s.add_argument("--dev", help="development split")
    s.add_argument("-v", "--verbose", action="store_true", help="print every epoch")


def run(args: argparse.Namespace) -> int:
    from ..offline.search.defaults import hide_password

    if (modules := search_modules("search", "study", "table")) is None:
        return 2
    study, table = modules
    if args.import_jsonl:
        try:
            n = table.import_jsonl(args.import_jsonl, args.storage, args.study)
        except (OSError, ValueError) as exc:
            print(f"sngnn search: --import-jsonl: {exc}", file=sys.stderr)
            return 2
        print(f"imported {n} trials of {args.import_jsonl} into study {args.study!r} of "
              f"{hide_password(args.storage)}")
        return 0
    from ..core.scene import read_socnav1

    data = default_data_dir()
    paths = [Path(args.train or data / "socnav_training.json"),
             Path(args.dev or data / "socnav_dev.json")]
    if (p := missing_file(paths)) is not None:
        print(f"sngnn search: data file not found: {p}", file=sys.stderr)
        return 2
    archs = study.ALL_ARCHS if args.arch == "all" else tuple(args.arch.split(","))
    transforms = (1, 2) if args.transform == "both" else (int(args.transform),)
    try:
        search = study.SearchConfig(space=args.space, lr_range=args.lr_range,
                                    epochs=args.epochs, trial_minutes=args.trial_minutes,
                                    ema=args.ema, threads=args.threads, seed=args.seed)
        study.run_search(read_socnav1(paths[0]), read_socnav1(paths[1]), archs, transforms,
                         args.trials, search, storage=args.storage, study=args.study,
                         minutes=args.minutes, sampler=args.sampler, pruner=args.pruner,
                         # recorded with every trial and shown by `sngnn table`: no password
                         command="sngnn " + " ".join(shlex.quote(hide_password(a))
                                                     for a in sys.argv[1:]),
                         train_log=sys.stderr if args.verbose else None, grace=args.grace)
    except ValueError as exc:
        print(f"sngnn search: {exc}", file=sys.stderr)
        return 2
    return 0
