"""`sngnn train`: train a model on SocNav1 and write its checkpoint and model card."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .common import default_data_dir, missing_file

HELP = "train the GAT on SocNav1 (mirror augmentation, early stopping on dev)"


def add_arguments(t: argparse.ArgumentParser) -> None:
    t.add_argument("--train", help="training split (default: $SNGNN_DATA or ../shared/socnav1)")
    t.add_argument("--dev", help="development split used for early stopping")
    t.add_argument("--out", help="checkpoint to write (default: models/sngnn_gat.pt for gat, "
                   "models/sngnn_<arch>_t<transform>.pt otherwise)")
    t.add_argument("--arch", default="gat", help="gat (default), gcn, rgcn, ggnn, "
                   "rgcn_gat_stacked, rgcn_gat_interleaved or rgcn_gat_decreasing; --hidden "
                   "is units per head for gat, the hidden layer width for the others")
    t.add_argument("--transform", type=int, choices=(1, 2),
                   help="scene-to-graph transform (default: 1 for gat and gcn, else 2)")
    t.add_argument("--hidden", type=int, default=32, help="units per head")
    t.add_argument("--heads", type=int, default=2)
    t.add_argument("--layers", type=int, default=5, help="GAT layers incl. the output layer")
    t.add_argument("--alpha", type=float, default=0.2, help="LeakyReLU slope of attention")
    t.add_argument("--activation", choices=("elu", "relu"), default="elu")
    t.add_argument("--epochs", type=int, default=40)
    t.add_argument("--patience", type=int, default=12)
    t.add_argument("--batch-size", type=int, default=64)
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--weight-decay", type=float, default=0.0)
    t.add_argument("--ema", type=float, default=0.998, help="weight averaging decay (0 = off)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--max-minutes", type=float, default=20.0)
    t.add_argument("--no-mirror", action="store_true", help="skip the mirror augmentation")
    t.add_argument("--threads", type=int, default=2,
                   help="torch threads (results are reproducible for a given thread count)")
    _add_teacher_arguments(t)
    t.add_argument("--folds", type=int, default=0, metavar="K",
                   help="cross-fitting: train on the training scenes outside fold --fold of K "
                   "(a fixed split); as a --teacher, such a model scores only its own fold's "
                   "scenes, which it never saw, so pass one per fold")
    t.add_argument("--fold", type=int, default=0, metavar="k", help="with --folds: 0..K-1")


def _add_teacher_arguments(t: argparse.ArgumentParser) -> None:
    """Distillation and the copies of the training graphs (displaced, relinked, unlinked)."""
    t.add_argument("--teacher", nargs="+", action="extend", metavar="CHECKPOINT",
                   help="distil from these checkpoints (any architecture or transform): train "
                   "on their mean score of the training graphs instead of the human labels "
                   "(see the model card)")
    t.add_argument("--teacher-weight", type=float, default=1.0,
                   help="with --teacher: target = w x teachers' mean + (1 - w) x label "
                   "(default 1)")
    t.add_argument("--augment", type=int, default=0, metavar="K",
                   help="with --teacher: K extra copies of every training scene with the robot "
                   "displaced (up to --augment-m and --augment-deg), scored by the teachers")
    t.add_argument("--augment-m", type=float, default=0.3)
    t.add_argument("--augment-deg", type=float, default=15.0)
    t.add_argument("--relink", action="store_true",
                   help="one more copy of every labelled training graph with the interactions "
                   "the node infers instead of the hand-made ones, trained to the original's "
                   "target (for trackers that publish no interactions)")
    t.add_argument("--unlink", action="store_true",
                   help="one more copy of every labelled training graph without any "
                   "interactions, trained to the original's target (link dropout)")


def run(args: argparse.Namespace) -> int:
    from ..core.archs import make_config, paper_transform
    from ..offline.model_card import write_model_card
    from ..offline.train import TrainConfig, fold_problem, load_teacher, train_files

    data = default_data_dir()
    train_path = Path(args.train or data / "socnav_training.json")
    dev_path = Path(args.dev or data / "socnav_dev.json")
    if (p := missing_file((train_path, dev_path))) is not None:
        print(f"sngnn train: data file not found: {p} (use --train/--dev or SNGNN_DATA)",
              file=sys.stderr)
        return 2
    try:  # --hidden: units per head for gat, the layer width for the others
        mc = make_config(args.arch, hidden=args.hidden, heads=args.heads, layers=args.layers,
                         alpha=args.alpha, activation=args.activation,
                         transform=args.transform or paper_transform(args.arch))
    except ValueError as exc:
        print(f"sngnn train: {exc}", file=sys.stderr)
        return 2
    from ..core.model import CheckpointError

    metas = []
    for teacher in args.teacher or ():  # fail before the splits are featurised
        try:
            metas.append(load_teacher(teacher)[1])
        except CheckpointError as exc:
            print(f"sngnn train: --teacher: {exc}", file=sys.stderr)
            return 2
    try:
        tc = TrainConfig(epochs=args.epochs, patience=args.patience, batch_size=args.batch_size,
                         lr=args.lr, weight_decay=args.weight_decay, seed=args.seed,
                         mirror=not args.no_mirror, max_minutes=args.max_minutes, ema=args.ema,
                         threads=args.threads, teachers=tuple(args.teacher or ()),
                         teacher_weight=args.teacher_weight, augment=args.augment,
                         augment_m=args.augment_m, augment_deg=args.augment_deg,
                         folds=args.folds, fold=args.fold, relink=args.relink,
                         unlink=args.unlink)
    except ValueError as exc:
        print(f"sngnn train: {exc}", file=sys.stderr)
        return 2
    own = {"fold": tc.fold, "folds": tc.folds} if tc.folds else None
    if (why := fold_problem(metas, own)):  # the split's size is checked once it is read
        print(f"sngnn train: --teacher: {why}", file=sys.stderr)
        return 2
    out = Path(args.out or ("models/sngnn_gat.pt" if args.arch == "gat"
                            else f"models/sngnn_{args.arch}_t{mc.transform}.pt"))
    try:
        info = train_files(train_path, dev_path, out, mc, tc)
    except ValueError as exc:  # e.g. fold teachers of another training split
        print(f"sngnn train: {exc}", file=sys.stderr)
        return 2
    command = "sngnn " + " ".join(shlex.quote(a) for a in args.argv)
    card = write_model_card(out, info, command, train_path, dev_path)
    print(f"wrote {out} and {card}; best dev MSE {info['best_dev_mse']:.5f} "
          f"(epoch {info['best_epoch']}, {info['minutes']:.1f} min)")
    return 0
