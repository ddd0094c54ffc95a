"""`sngnn`: the ROS-free command line — train, evaluate, benchmark, measure the adaptive
map's error, draw heat maps."""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

from . import __version__


def _default_data_dir() -> Path:
    env = os.environ.get("SNGNN_DATA")
    if env:
        return Path(env)
    for cand in (Path.cwd() / ".." / "shared" / "socnav1", Path.cwd() / "shared" / "socnav1"):
        if cand.is_dir():
            return cand.resolve()
    return Path("socnav1")


def _model_arg(value: str | None):
    """Load the model named on the command line ('proxemics' = the model-based baseline;
    'a.pt,b.pt,...' = fold models scoring their split out of fold)."""
    if value and "," in value:
        from .offline.evaluate import CrossFitted

        return CrossFitted([v for v in value.split(",") if v])
    if value == "proxemics":
        from .core.proxemics import ProxemicsModel

        return ProxemicsModel.load_default()
    from .core.engine import ComplianceEstimator

    return ComplianceEstimator.load(value)


def cmd_train(args: argparse.Namespace) -> int:
    from .core.archs import make_config, paper_transform
    from .offline.model_card import write_model_card
    from .offline.train import TrainConfig, fold_problem, load_teacher, train_files

    data = _default_data_dir()
    train_path = Path(args.train or data / "socnav_training.json")
    dev_path = Path(args.dev or data / "socnav_dev.json")
    for p in (train_path, dev_path):
        if not p.is_file():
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
    from .core.model import CheckpointError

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


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .core.scene import read_socnav1
    from .offline.evaluate import Ensemble, paired_difference, scene_errors, summary, with_links

    try:
        models = [_model_arg(m) for m in (args.model or [None])]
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


def cmd_search(args: argparse.Namespace) -> int:
    from .core.scene import read_socnav1
    from .offline.search.defaults import NEEDS_OPTUNA, hide_password

    try:
        from .offline.search.study import ALL_ARCHS, SearchConfig, run_search
        from .offline.search.table import import_jsonl
    except ModuleNotFoundError as exc:
        if exc.name != "optuna":
            raise
        print(f"sngnn search: {NEEDS_OPTUNA}", file=sys.stderr)
        return 2

    if args.import_jsonl:
        try:
            n = import_jsonl(args.import_jsonl, args.storage, args.study)
        except (OSError, ValueError) as exc:
            print(f"sngnn search: --import-jsonl: {exc}", file=sys.stderr)
            return 2
        print(f"imported {n} trials of {args.import_jsonl} into study {args.study!r} of "
              f"{hide_password(args.storage)}")
        return 0
    data = _default_data_dir()
    paths = [Path(args.train or data / "socnav_training.json"),
             Path(args.dev or data / "socnav_dev.json")]
    for p in paths:
        if not p.is_file():
            print(f"sngnn search: data file not found: {p}", file=sys.stderr)
            return 2
    archs = ALL_ARCHS if args.arch == "all" else tuple(args.arch.split(","))
    transforms = (1, 2) if args.transform == "both" else (int(args.transform),)
    try:
        search = SearchConfig(space=args.space, lr_range=args.lr_range, epochs=args.epochs,
                              trial_minutes=args.trial_minutes, ema=args.ema,
                              threads=args.threads, seed=args.seed)
        run_search(read_socnav1(paths[0]), read_socnav1(paths[1]), archs, transforms,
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


def cmd_compare(args: argparse.Namespace) -> int:
    from .offline.search import compare
    from .offline.search.markdown import write_between

    data = _default_data_dir()
    dev = Path(args.dev or data / "socnav_dev.json")
    try:
        rows = compare.select_rows(args.rows, args.optional)
    except ValueError as exc:
        print(f"sngnn compare: {exc}", file=sys.stderr)
        return 2
    failures = 0
    train = Path(args.train or data / "socnav_training.json")
    needed = (dev,) if args.retime else () if args.table_only else (train, dev)
    for p in needed:
        if not p.is_file():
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


def cmd_table(args: argparse.Namespace) -> int:
    from .offline.search.defaults import NEEDS_OPTUNA, hide_password

    try:
        from .offline.search.table import (
            PRUNE_BEGIN,
            PRUNE_END,
            import_jsonl,
            read_study,
            render_pruners,
            render_table,
            write_between,
        )
    except ModuleNotFoundError as exc:
        if exc.name != "optuna":
            raise
        print(f"sngnn table: {NEEDS_OPTUNA}", file=sys.stderr)
        return 2

    try:
        if args.results:  # the old JSON-lines record: imported once (again: adds nothing)
            import_jsonl(args.results, args.storage, args.study)
        rows = read_study(args.storage, args.study)
        if not rows:
            raise ValueError(f"no finished trials in study {args.study!r} of "
                             f"{hide_password(args.storage)}")
        if args.pruners:
            text = render_pruners(rows)
            if args.out:
                write_between(args.out, text, PRUNE_BEGIN, PRUNE_END)
        else:
            text = render_table(rows)
            if args.out:
                write_between(args.out, text)
    except (OSError, ValueError) as exc:
        print(f"sngnn table: {exc}", file=sys.stderr)
        return 2
    print(text, end="")
    return 0


def _adaptive_settings(args: argparse.Namespace):
    from .core.adaptive import AdaptiveSettings

    return AdaptiveSettings.for_tolerance(args.tolerance, max_range=args.max_range,
                                          coarse_m=args.coarse_m, recheck=args.recheck)


def cmd_bench(args: argparse.Namespace) -> int:
    from .core.engine import _gat_kernel
    from .offline.bench import run_adaptive_bench, run_bench

    if args.kernel_level:
        try:
            if _gat_kernel is None:
                raise ValueError("the C extension is not built")
            _gat_kernel.set_forward_level(args.kernel_level)
        except ValueError as exc:
            print(f"sngnn bench: --kernel-level {args.kernel_level}: {exc}", file=sys.stderr)
            return 2
    if args.adaptive:
        from .core.nearest import Nearest

        result = run_adaptive_bench(model_path=args.model, data=args.data, repeats=args.repeats,
                                    threads=args.threads, workers=args.workers,
                                    settings=_adaptive_settings(args),
                                    nearest=Nearest(args.nearest_people, args.nearest_objects))
        if args.json:
            print(json.dumps(result))
        return 0
    result = run_bench(model_path=args.model, data=args.data, poses=args.poses,
                       repeats=args.repeats, pyg=not args.no_pyg, threads=args.threads,
                       memory_poses=args.memory_poses, workers=args.workers,
                       backend=args.backend)
    if args.json:
        print(json.dumps(result))
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    from .core.scene import read_socnav1
    from .offline.accuracy import DEFAULT_KINDS, MapKind, measure, merge_reports, report

    try:
        if args.merge:
            parts = []
            for path in args.merge:
                with open(path, encoding="utf-8") as fh:
                    parts.append(json.loads(fh.read().strip().splitlines()[-1]))
            stats, settings = merge_reports(parts)
            ranges = sorted(tuple(r) for p in parts for r in p.get("scene_ranges", []))
            data = {p.get("data") for p in parts}
        else:
            settings = _adaptive_settings(args)
            data_path = args.data or str(_default_data_dir() / "socnav_dev.json")
            scenes = read_socnav1(data_path)
            lo, hi = 0, len(scenes)
            if args.scenes:
                a, _, b = args.scenes.partition(":")
                lo, hi = int(a or 0), min(int(b or len(scenes)), len(scenes))
            kinds = DEFAULT_KINDS
            if args.maps:
                kinds = tuple(MapKind(float(sz), float(res), int(h)) for sz, res, h in
                              (m.split(":") for m in args.maps))
            import torch

            from .core.engine import ComplianceEstimator

            torch.set_num_threads(2)
            est = ComplianceEstimator.load(args.model)
            stats = measure(est, scenes[lo:hi], kinds, settings)
            ranges, data = [(lo, hi)], {data_path}
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        print(f"sngnn accuracy: {exc}", file=sys.stderr)
        return 2
    result = report(stats, settings) | {"scene_ranges": ranges, "data": sorted(data)[0]}
    print(f"scenes {ranges} of {result['data']}")
    if args.json:
        print(json.dumps(result))
    return 0


def cmd_heatmap(args: argparse.Namespace) -> int:
    from .offline.grid_image import draw_published_grid
    from .offline.heatmap import draw_heatmap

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


def cmd_interactions(args: argparse.Namespace) -> int:
    from .core.interactions import link_agreement
    from .core.scene import read_socnav1
    from .offline.evaluate import evaluate_scenes, with_links

    rule = {"hh_distance": args.hh_distance, "ho_distance": args.ho_distance,
            "facing_angle": math.radians(args.facing_deg)}
    try:
        scenes = read_socnav1(args.data)
        result = link_agreement([ls.scene for ls in scenes], **rule)
        result |= {"data": str(args.data), "hh_distance": args.hh_distance,
                   "ho_distance": args.ho_distance, "facing_deg": args.facing_deg}
        if args.model != "none":
            model = _model_arg(args.model)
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


def cmd_bounds(args: argparse.Namespace) -> int:
    from .core.scene import read_socnav1
    from .estimator.bounds import radius_effect

    try:
        scenes = [ls.scene for ls in read_socnav1(args.data)]
        rows = radius_effect(scenes, _model_arg(args.model), args.radii, size_m=args.size)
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


def cmd_soak(args: argparse.Namespace) -> int:
    try:
        from .ros.soak import main as soak_main
    except ImportError as exc:
        print(f"sngnn soak needs rclpy and the sngnn_interfaces package: {exc}", file=sys.stderr)
        return 2
    return soak_main(args.rest)


def cmd_orientation(args: argparse.Namespace) -> int:
    from .core.scene import read_socnav1
    from .offline.evaluate import model_name
    from .offline.orientation import orientation_study

    try:
        scenes = read_socnav1(args.data)
        model = _model_arg(args.model)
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
def cmd_walkers(args: argparse.Namespace) -> int:
    from .core.motion import Motion
    from .offline.evaluate import model_name
    from .offline.walkers import format_study, walkers_study

    try:
        model = _model_arg(args.model)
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


def _adaptive_args(p: argparse.ArgumentParser) -> None:
    from .core.adaptive import AdaptiveSettings

    d = AdaptiveSettings()
    p.add_argument("--tolerance", type=float, default=d.tolerance,
                   help=f"adaptive: refinement threshold [cost units] (default {d.tolerance:g}; "
                   "the finest level's threshold and the range limit scale with it)")
    p.add_argument("--coarse-m", type=float, default=d.coarse_m,
                   help=f"adaptive: coarsest block size [m] (default {d.coarse_m:g})")
    p.add_argument("--max-range", type=float, default=None,
                   help="adaptive: a block whose values span more than this [cost units] is "
                        f"refined (default {d.max_range / d.tolerance:g} x tolerance)")
    p.add_argument("--recheck", type=float, default=d.recheck,
                   help="adaptive: a block whose surplus is within this fraction of the "
                        "tolerance of it gets its sub-block centres scored too (default "
                        f"{d.recheck:g}; 0 = off)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sngnn", description=__doc__)
    p.add_argument("--version", action="version", version=f"sngnn_ros {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train the GAT on SocNav1 (mirror augmentation, "
                       "early stopping on dev)")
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
    t.add_argument("--folds", type=int, default=0, metavar="K",
                   help="cross-fitting: train on the training scenes outside fold --fold of K "
                   "(a fixed split); as a --teacher, such a model scores only its own fold's "
                   "scenes, which it never saw, so pass one per fold")
    t.add_argument("--fold", type=int, default=0, metavar="k", help="with --folds: 0..K-1")
    t.set_defaults(func=cmd_train)

    from .offline.search.defaults import (
        DEFAULT_PRUNER,
        DEFAULT_STORAGE,
        DEFAULT_STUDY,
        GRACE_S,
        PRUNER_NAMES,
        SAMPLERS,
    )

    s = sub.add_parser("search", help="hyper-parameter search over the paper's architectures "
                       "on Optuna studies (resumable; many workers may share one storage)")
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
    s.set_defaults(func=cmd_search)

    from .offline.search.compare import DEFAULT_RESULTS, DEFAULT_RUNS

    c = sub.add_parser("compare", help="the paper's Table 1 at the full training budget: every "
                       "architecture trained with the teacher's recipe, several seeds "
                       "(resumable), then its cost per pose")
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
    c.set_defaults(func=cmd_compare)

    tb = sub.add_parser("table", help="markdown table of a search's results (from its study)")
    tb.add_argument("--storage", default=DEFAULT_STORAGE, help="Optuna storage URL")
    tb.add_argument("--study", default=DEFAULT_STUDY, help="search name")
    tb.add_argument("--results", metavar="FILE.jsonl",
                    help="an old JSON-lines results file: imported into the study first")
    tb.add_argument("--pruners", action="store_true",
                    help="instead: replay every pruner on the study's unpruned trials")
    tb.add_argument("--out", help="markdown file to put the table in (between its markers)")
    tb.set_defaults(func=cmd_table)

    e = sub.add_parser("evaluate", help="MSE (0..1 scale) of a model over a SocNav1 file")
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
    e.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    e.set_defaults(func=cmd_evaluate)

    b = sub.add_parser("bench", help="costmap engine speed vs a per-pose loop and PyG")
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
                   "has (to measure what an AVX2-only or other CPU gets)")
    b.add_argument("--memory-poses", type=int, default=40000,
                   help="poses scored in a fresh process to measure peak memory")
    b.add_argument("--adaptive", action="store_true", help="instead: whole costmaps, exact "
                   "against adaptive evaluation, for the maps of issue 12 (see docs/speed.md)")
    _adaptive_args(b)
    from .core.nearest import SOCNAV1_MAX_OBJECTS, SOCNAV1_MAX_PEOPLE

    b.add_argument("--nearest-people", type=int, default=SOCNAV1_MAX_PEOPLE,
                   help="adaptive: each pose sees its nearest this many people (default "
                        f"{SOCNAV1_MAX_PEOPLE}, SocNav1's most; 0 = all, as before issue #23's "
                        "crowd fix)")
    b.add_argument("--nearest-objects", type=int, default=SOCNAV1_MAX_OBJECTS,
                   help=f"adaptive: the same for objects (default {SOCNAV1_MAX_OBJECTS}; 0 = all)")
    b.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    b.set_defaults(func=cmd_bench)

    a = sub.add_parser("accuracy", help="error of the adaptive costmap against the exact one "
                       "over a SocNav1 file (published costs 0..100)")
    a.add_argument("--data", help="SocNav1 file (default: $SNGNN_DATA or ../shared/socnav1 dev)")
    a.add_argument("--model", help="checkpoint (default: the shipped model)")
    a.add_argument("--scenes", help="range START:STOP of scenes (0-based; default all)")
    a.add_argument("--maps", nargs="+", metavar="SIZE:RES:HEADINGS",
                   help="map kinds, e.g. 8:0.05:1 (fixed heading) 8:0.1:8 (worst of 8); "
                   "default 8 m at 0.1 and 0.05 m, fixed and worst of 8")
    _adaptive_args(a)
    a.add_argument("--merge", nargs="+", metavar="JSON",
                   help="merge the --json outputs of disjoint --scenes runs instead")
    a.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    a.set_defaults(func=cmd_accuracy)

    h = sub.add_parser("heatmap", help="draw a scene and its compliance heat map to a PNG")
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
    h.set_defaults(func=cmd_heatmap)

    i = sub.add_parser("interactions", help="how well the geometric interaction rule (the "
                       "node's, when no interactions are published) recovers SocNav1's links")
    i.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    from .core.interactions import FACING_DEG, HH_DISTANCE, HO_DISTANCE

    i.add_argument("--hh-distance", type=float, default=HH_DISTANCE,
                   help=f"[m] (node default {HH_DISTANCE:g})")
    i.add_argument("--ho-distance", type=float, default=HO_DISTANCE,
                   help=f"[m] (node default {HO_DISTANCE:g})")
    i.add_argument("--facing-deg", type=float, default=FACING_DEG,
                   help=f"[deg] (node default {FACING_DEG:g})")
    i.add_argument("--model", default=None, help="checkpoint scored with given, inferred and no "
                   "links (default: the shipped model; 'none' to skip)")
    i.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    i.set_defaults(func=cmd_interactions)

    bd = sub.add_parser("bounds", help="what dropping people and objects beyond a radius of the "
                        "grid changes in published maps (how relevance_radius_m was chosen)")
    bd.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    bd.add_argument("--radii", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 6.0, 8.0],
                    help="radii to try [m]")
    bd.add_argument("--size", type=float, default=8.0,
                    help="side of the robot-centred grid [m] (default 8, the node's)")
    bd.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    bd.add_argument("--json", action="store_true", help="print a JSON list on the last line")
    bd.set_defaults(func=cmd_bounds)

    sk = sub.add_parser("soak", help="the installed estimator node under sustained input "
                        "load: map rate, latency, service time, CPU, memory (needs rclpy)",
                        add_help=False)
    sk.set_defaults(func=cmd_soak)
    o = sub.add_parser("orientation", help="what an unknown facing direction costs: MSE with "
                       "every human's yaw replaced by each candidate default "
                       "(sngnn_ros.estimator.tracks)")
    o.add_argument("--data", required=True, help="SocNav1 JSON-lines file")
    o.add_argument("--model", help="checkpoint (default: the shipped model) or 'proxemics'")
    o.add_argument("--seeds", type=int, default=5, help="draws for the 'random' row (0 = skip)")
    o.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    o.set_defaults(func=cmd_orientation)
    from .core.motion import DEFAULT_HORIZON_S, DEFAULT_MIN_SPEED, DEFAULT_STEPS

    w = sub.add_parser("walkers", help="real pedestrians (obsmat.txt): does a walker's future "
                       "position cost more than the point as far behind them? (issue 24)")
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
    w.set_defaults(func=cmd_walkers)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["soak"]:  # everything after it is the soak command's own
        args = argparse.Namespace(func=cmd_soak, rest=argv[1:])
    else:
        args = build_parser().parse_args(argv)
    args.argv = argv
    t0 = time.monotonic()
    rc = args.func(args)
    if os.environ.get("SNGNN_VERBOSE"):
        print(f"({time.monotonic() - t0:.1f}s)", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
