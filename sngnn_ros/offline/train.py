"""Training and evaluation of the GAT on SocNav1 (ROS-free)."""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import torch

from ..core.interactions import with_inferred_interactions
from ..core.model import GAT, GATConfig, build_model, file_sha256, load_checkpoint, save_checkpoint
from ..core.scene import LabelledScene, mirror, read_socnav1
from .data import GraphSet
from .host import host_info


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 40  # upper bound on passes over the (mirrored) training set
    patience: int = 12  # stop after this many epochs without a better dev MSE
    batch_size: int = 64  # graphs per optimiser step
    lr: float = 2e-3  # Adam learning rate (cosine-decayed to lr/20 over `epochs`)
    weight_decay: float = 0.0  # L2 penalty
    seed: int = 0  # seeds weight init and shuffling
    mirror: bool = True  # add the left-right mirror image of every training scene
    max_minutes: float = 20.0  # wall-clock budget; training stops at the end of an epoch past it
    threads: int = 2  # torch intra-op threads
    ema: float = 0.998  # decay of the exponential moving average of the weights (0 = off);
    # the averaged weights are what is evaluated on dev and kept
    teachers: tuple[str, ...] = ()  # checkpoints to distil from: their mean score is the target
    teacher_weight: float = 1.0  # target = w * teachers' mean + (1 - w) * human label
    # with teachers: this many extra copies of every (mirrored) training scene with the robot
    # displaced by up to augment_m [m] and augment_deg [deg], scored by the teachers only
    augment: int = 0
    augment_m: float = 0.3
    augment_deg: float = 15.0
    # one more copy of every labelled graph with the interactions the node infers instead of
    # the hand-made ones (what a tracker without interactions gives), trained to the original's
    # target: the score of the scene, not of its inferred links
    relink: bool = False
    # one more copy of every labelled graph with no interactions at all (link dropout: what a
    # tracker gives when the node's inference finds none, or is off), trained the same way
    unlink: bool = False
    # cross-fitting: with folds = K >= 2, train on the training scenes outside fold `fold`
    # (the split of `fold_of`); such a teacher then scores only the scenes of its own fold
    folds: int = 0
    fold: int = 0

    def __post_init__(self) -> None:
        one = isinstance(self.teachers, str | Path)  # one path given as such
        object.__setattr__(self, "teachers",
                           tuple(str(t) for t in ((self.teachers,) if one else self.teachers)))
        if not 0.0 <= self.teacher_weight <= 1.0:
            raise ValueError("teacher_weight must be in 0..1")
        if self.augment < 0 or self.augment_m < 0 or self.augment_deg < 0:
            raise ValueError("augment, augment_m and augment_deg must be >= 0")
        if self.augment and not self.teachers:
            raise ValueError("augment needs teachers: displaced scenes have no human label")
        if self.folds == 1 or self.folds < 0 or (self.folds and not 0 <= self.fold < self.folds):
            raise ValueError("folds must be 0 (off) or >= 2, and fold in 0..folds-1")


def fold_of(n_scenes: int, folds: int) -> np.ndarray:
    """The fold (0..folds-1) of each of `n_scenes` training scenes, in their file order.

    A fixed shuffle, the same for every seed, so that the K teachers of one
    cross-fitting each leave out one part of one partition; sizes differ by at
    most one.
    """
    perm = np.random.default_rng([folds, 0xF01D]).permutation(n_scenes)
    out = np.empty(n_scenes, dtype=np.int64)
    out[perm] = np.arange(n_scenes) % folds
    return out


def displaced(scenes: list[LabelledScene], copies: int, radius_m: float, max_deg: float,
              seed: int) -> list[LabelledScene]:
    """`copies` unlabelled versions of every scene with the robot moved off its origin.

    The robot goes to a uniform random pose within `radius_m` and ±`max_deg` of
    where it stood (kept inside the room), and the scene is re-expressed in its
    new frame — the poses a costmap asks about, near the labelled one. Seeded by
    its own generator, so the training stream is the same with or without it.
    """
    from ..core.scene import points_in_polygon

    rng = np.random.default_rng([seed, 0xA06])
    out = []
    for k in range(copies):
        for ls in scenes:
            room = ls.scene.room  # closed on construction
            for _ in range(20):  # a pose inside the room (the origin is, in SocNav1)
                r, a = radius_m * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
                x, y = r * math.cos(a), r * math.sin(a)
                if points_in_polygon(np.array([[x, y]]), room)[0]:
                    break
            else:
                x = y = 0.0
            yaw = math.radians(rng.uniform(-max_deg, max_deg))
            c, s = math.cos(-yaw), math.sin(-yaw)  # the inverse of the robot's pose
            moved = ls.scene.transformed(-(c * x - s * y), -(s * x + c * y), -yaw)
            out.append(LabelledScene(f"{ls.identifier}+{k}", moved, math.nan))
    return out


def relinked(scenes: list[LabelledScene]) -> list[LabelledScene]:
    """Each scene with the interactions the node infers by default instead of its own.

    Unlabelled, so that the teachers' figures stay those of the originals; in
    training each copy learns its original's target, the score of the scene as
    it is, which is what the node should say when a tracker gives no links.
    """
    return [LabelledScene(ls.identifier + " relinked", with_inferred_interactions(ls.scene),
                          math.nan) for ls in scenes]


def unlinked(scenes: list[LabelledScene]) -> list[LabelledScene]:
    """Each scene without any interactions (unlabelled, as in `relinked`)."""
    return [LabelledScene(ls.identifier + " unlinked", replace(ls.scene, interactions=()),
                          math.nan) for ls in scenes]


def load_teacher(path: str | Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """A checkpoint to distil from (any architecture, either transform), and its metadata.

    Built outside the seeded RNG stream, so that a student's initialisation and
    shuffling are the same with or without a teacher. Raises `CheckpointError`
    for an unreadable file.
    """
    with torch.random.fork_rng(devices=[]):
        return load_checkpoint(path)


def fold_problem(metas: list[dict[str, Any]], own: dict[str, int] | None = None) -> str | None:
    """Why these teachers cannot give every training graph a fair target, or None.

    `own` is the student's fold ({"fold", "folds"} and, once the split is read,
    "scenes") when it is itself a fold model. Then every teacher must be of that
    same fold — trained on the same scenes, so it scores them all — since any
    other has seen the scenes the student holds out. Otherwise a teacher without
    a fold scores every scene, and fold teachers must come from one split and
    bring every fold 0..K-1.
    """
    folds = [m.get("fold") for m in metas]
    if own is not None:
        fields = [k for k in ("fold", "folds", "scenes") if k in own]
        if any(not f or [f[k] for k in fields] != [own[k] for k in fields] for f in folds):
            return (f"a model trained with --folds {own['folds']} --fold {own['fold']} needs "
                    "teachers of that same fold: any other has seen the scenes it holds out")
        return None
    folds = [f for f in folds if f]
    if not folds or len(folds) < len(metas):
        return None
    splits = {(f["folds"], f["scenes"]) for f in folds}
    if len(splits) > 1:
        return f"fold teachers from different splits (K, scenes): {sorted(splits)}"
    k = folds[0]["folds"]
    missing = sorted(set(range(k)) - {f["fold"] for f in folds})
    return f"fold teachers of a {k}-fold split lack fold(s) {missing}" if missing else None


def teacher_scores(paths: tuple[str, ...], train_scenes: list[LabelledScene],
                   dev_scenes: list[LabelledScene], sets: dict[int, tuple[GraphSet, GraphSet]],
                   n_base: int | None = None, own_fold: dict[str, int] | None = None,
                   ) -> tuple[torch.Tensor, dict[str, Any]]:
    """The teachers' mean score of every training graph, and what the card says of them.

    Each teacher reads the scenes through its own transform (`sets` caches the
    (train, dev) graph sets per transform, in the same scene order), so an
    ensemble may mix architectures and transforms. Its dev MSE is that of the
    mean prediction.

    Cross-fitting: graph j of `train_scenes` is a copy (mirror, displacement)
    of training scene j % `n_base`. A teacher trained with `--folds K --fold k`
    scores only the graphs of the scenes in fold k, which it never saw, so no
    graph's target carries what a teacher memorised of its own label. Every
    graph needs at least one teacher; the others score all graphs. A student
    that is itself a fold model (`own_fold`) takes only teachers of its own fold,
    which were trained on the same scenes and score them all (`fold_problem`).
    """
    loaded = [load_teacher(p) for p in paths]
    if own_fold is not None and (why := fold_problem([m for _, m in loaded], own_fold)):
        raise ValueError(why)
    n_base = n_base or len(train_scenes)
    base = np.arange(len(train_scenes)) % n_base
    total, count = np.zeros(len(train_scenes)), np.zeros(len(train_scenes))
    dev_preds, members = [], []
    for path, (teacher, meta) in zip(paths, loaded, strict=True):
        t = teacher.config.transform
        if t not in sets:
            sets[t] = (GraphSet(train_scenes, t), GraphSet(dev_scenes, t))
        tr, dev = sets[t]
        mask = np.ones(len(train_scenes), dtype=bool)
        fold = meta.get("fold")
        if fold and own_fold is None:
            if fold["scenes"] != n_base:
                raise ValueError(f"{path}: a fold teacher of a {fold['scenes']}-scene training "
                                 f"split; this one has {n_base} scenes")
            mask = fold_of(n_base, fold["folds"])[base] == fold["fold"]
        total[mask] += predict(teacher, tr)[mask]
        count[mask] += 1
        dev_preds.append(predict(teacher, dev))
        members.append({"path": str(path), "sha256": file_sha256(Path(path)),
                        "arch": getattr(teacher, "ARCH", "gat"), "transform": t,
                        "dev_mse": float(np.mean((dev_preds[-1] - dev.y.numpy()) ** 2)),
                        **({"fold": fold} if fold else {})})
    if not count.all():
        missing = sorted(set(base[count == 0]))
        raise ValueError(f"no teacher scores {len(missing)} training scene(s) (e.g. scene "
                         f"{missing[0]}): fold teachers must cover every fold")
    labels_tr = np.array([ls.score for ls in train_scenes])  # NaN for displaced copies
    labels_dev = np.array([ls.score for ls in dev_scenes])
    soft, soft_dev = total / count, np.mean(dev_preds, axis=0)
    info = {"members": members, "dev_mse": float(np.mean((soft_dev - labels_dev) ** 2)),
            "train_mse_vs_labels": float(np.nanmean((soft - labels_tr) ** 2))}  # labelled ones
    return torch.from_numpy(soft.astype(np.float32)), info


def predict(model: GAT, data: GraphSet, batch_size: int = 512) -> np.ndarray:
    """Compliance predictions clamped to 0..1, one per graph."""
    model.eval()
    out = []
    with torch.no_grad():
        for b in data.batches(batch_size):
            out.append(model(b.x, b.src, b.dst, b.robot, b.edge_type).clamp(0.0, 1.0))
    return torch.cat(out).numpy()


def mse(model: GAT, data: GraphSet) -> float:
    """Mean squared error on the 0..1 scale."""
    return float(np.mean((predict(model, data) - data.y.numpy()) ** 2))


def train(
    train_scenes: list[LabelledScene],
    dev_scenes: list[LabelledScene],
    model_config: GATConfig,
    cfg: TrainConfig,
    log: TextIO | None = None,
    on_epoch: Callable[[dict[str, Any]], None] | None = None,
) -> tuple[GAT, dict[str, Any]]:
    """Train with early stopping on the dev split; returns the best model and a history."""
    log = log or sys.stderr  # looked up per call: a caller may have replaced sys.stderr
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)  # the teachers' and then the model's construction draw from it
    rng = np.random.default_rng(cfg.seed)
    t0 = time.monotonic()
    data = _prepare(train_scenes, dev_scenes, model_config, cfg, log, t0)
    model = build_model(model_config)
    mean, std = data.tr.feature_stats()
    model.feat_mean.copy_(mean)
    model.feat_std.copy_(std)
    best, history = _fit(model, data.tr, data.dev, cfg, rng, t0, log, on_epoch)
    model.load_state_dict(best[2])
    model.eval()
    fold_info = _held_out_score(model, data, model_config, cfg, log)
    info = {
        "best_dev_mse": best[0],
        "best_epoch": best[1],
        "epochs_run": len(history),
        "train_graphs": len(data.tr),
        "dev_graphs": len(data.dev),
        "minutes": (time.monotonic() - t0) / 60,
        "history": history,
        "model_config": dataclasses.asdict(model_config),
        "train_config": dataclasses.asdict(cfg),
        "teacher": data.teacher_info,
        "fold": fold_info,
        "host": host_info(cfg.threads),  # bit-identical reruns need the same CPU type and threads
    }
    return model, info


@dataclass
class _Prepared:
    """The featurised training and dev graphs with their targets set, and what the card says
    of the teachers and of the fold left out."""

    tr: GraphSet
    dev: GraphSet
    held_out: list[LabelledScene]  # cross-fitting: the training scenes of fold `fold`
    own_fold: dict[str, int] | None
    teacher_info: dict[str, Any] | None


def _prepare(train_scenes: list[LabelledScene], dev_scenes: list[LabelledScene],
             model_config: GATConfig, cfg: TrainConfig, log: TextIO, t0: float) -> _Prepared:
    """Leave the fold out, add the copies, featurise, and set the targets (labels or the
    teachers' scores)."""
    n_scenes = len(train_scenes)
    held_out: list[LabelledScene] = []
    own_fold = {"fold": cfg.fold, "folds": cfg.folds, "scenes": n_scenes} if cfg.folds else None
    if cfg.folds:  # cross-fitting: leave fold `fold` out (and evaluate on it at the end)
        fold = fold_of(n_scenes, cfg.folds)
        held_out = [ls for ls, k in zip(train_scenes, fold, strict=True) if k == cfg.fold]
        train_scenes = [ls for ls, k in zip(train_scenes, fold, strict=True) if k != cfg.fold]
    scenes, n_labelled, n_own_links, n_relinked = _with_copies(train_scenes, cfg)
    tr = GraphSet(scenes, model_config.transform)
    dev = GraphSet(dev_scenes, model_config.transform)
    print(f"train: {len(tr)} graphs (mirror={cfg.mirror}, {n_own_links - n_labelled} displaced, "
          f"{n_relinked} relinked, {len(tr) - n_own_links - n_relinked} unlinked), "
          f"dev: {len(dev)} graphs, "
          f"featurised in {time.monotonic() - t0:.1f}s", file=log, flush=True)
    teacher_info = None
    if cfg.teachers:  # distillation: fit the teachers' mean score of the same (mirrored) graphs
        sets = {model_config.transform: (tr, dev)}
        soft, teacher_info = teacher_scores(cfg.teachers, scenes, dev_scenes, sets,
                                            n_base=len(train_scenes), own_fold=own_fold)
        tr.y = cfg.teacher_weight * soft + (1.0 - cfg.teacher_weight) * tr.y
        tr.y[n_labelled:] = soft[n_labelled:]  # displaced copies: the teachers' scores only
        print(f"distilling from {len(cfg.teachers)} teacher(s) (dev MSE of their mean "
              f"{teacher_info['dev_mse']:.5f}), target = {cfg.teacher_weight} x teachers + "
              f"{1 - cfg.teacher_weight:g} x label", file=log, flush=True)
    for start in range(n_own_links, len(tr), n_labelled):  # relinked, unlinked copies:
        tr.y[start:start + n_labelled] = tr.y[:n_labelled].clone()  # the originals' targets
    return _Prepared(tr, dev, held_out, own_fold, teacher_info)


def _with_copies(train_scenes: list[LabelledScene], cfg: TrainConfig,
                 ) -> tuple[list[LabelledScene], int, int, int]:
    """The training scenes in the order their targets are set: the scenes and their mirror
    images (labelled), the displaced copies (teachers' scores), then the relinked and the
    unlinked copies of the labelled ones (their originals' targets); with the number
    labelled, the number up to the end of the displaced copies, and the number relinked."""
    scenes = list(train_scenes) + ([mirror(s) for s in train_scenes] if cfg.mirror else [])
    n_labelled = len(scenes)
    if cfg.augment:
        scenes += displaced(scenes, cfg.augment, cfg.augment_m, cfg.augment_deg, cfg.seed)
    n_own_links = len(scenes)  # from here on: copies with other links, the originals' targets
    if cfg.relink:
        scenes += relinked(scenes[:n_labelled])
    n_relinked = len(scenes) - n_own_links
    if cfg.unlink:
        scenes += unlinked(scenes[:n_labelled])
    return scenes, n_labelled, n_own_links, n_relinked


def _fit(model: GAT, tr: GraphSet, dev: GraphSet, cfg: TrainConfig, rng: np.random.Generator,
         t0: float, log: TextIO, on_epoch: Callable[[dict[str, Any]], None] | None,
         ) -> tuple[tuple[float, int, dict[str, Any]], list[dict[str, Any]]]:
    """The epoch loop: (best dev MSE, its epoch, its weights) and one history row per epoch."""
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(tr) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(
        opt, T_max=cfg.epochs * steps_per_epoch, eta_min=cfg.lr / 20
    )
    averaged = torch.optim.swa_utils.AveragedModel(
        model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(cfg.ema)
    ) if cfg.ema else None
    best = (math.inf, -1, copy.deepcopy(model.state_dict()))
    history = []
    for epoch in range(1, cfg.epochs + 1):
        te = time.monotonic()
        total = _epoch(model, tr, cfg.batch_size, rng, opt, sched, averaged)
        kept = averaged.module if averaged is not None else model
        dev_mse = mse(kept, dev)
        if dev_mse < best[0]:
            best = (dev_mse, epoch, copy.deepcopy(kept.state_dict()))
        elapsed = time.monotonic() - t0
        row = {"epoch": epoch, "train_mse": total / len(tr), "dev_mse": dev_mse,
               "best_dev_mse": best[0], "best_epoch": best[1], "seconds": elapsed}
        history.append(row)
        print(f"epoch {epoch:3d}/{cfg.epochs}  train {row['train_mse']:.5f}  dev {dev_mse:.5f}  "
              f"best {best[0]:.5f} @{best[1]}  {time.monotonic() - te:.1f}s/epoch  "
              f"{elapsed / 60:.1f} min", file=log, flush=True)
        if on_epoch:
            on_epoch(row)
        if (why := _stop(epoch, best[1], elapsed, cfg)):
            print(why, file=log)
            break
    return best, history


def _epoch(model: GAT, tr: GraphSet, batch_size: int, rng: np.random.Generator,
           opt: torch.optim.Optimizer, sched: Any, averaged: Any) -> float:
    """One pass over the shuffled training graphs; the sum of their squared errors."""
    model.train()
    total = 0.0
    for b in tr.batches(batch_size, rng):
        opt.zero_grad()
        loss = torch.mean((model(b.x, b.src, b.dst, b.robot, b.edge_type) - b.y) ** 2)
        loss.backward()
        opt.step()
        sched.step()
        if averaged is not None:
            averaged.update_parameters(model)
        total += float(loss.detach()) * len(b.y)
    return total


def _stop(epoch: int, best_epoch: int, elapsed: float, cfg: TrainConfig) -> str | None:
    """Why training stops after `epoch` (None: it goes on)."""
    if epoch - best_epoch >= cfg.patience:
        return f"early stop: no better dev MSE for {cfg.patience} epochs"
    if elapsed > cfg.max_minutes * 60:
        return f"time budget of {cfg.max_minutes} min reached"
    return None


def _held_out_score(model: GAT, data: _Prepared, model_config: GATConfig, cfg: TrainConfig,
                    log: TextIO) -> dict[str, Any] | None:
    """Cross-fitting: the MSE on the scenes this model never saw, an estimate beside dev of
    1/K of training (None without folds)."""
    if not cfg.folds:
        return None
    fold_info = {**data.own_fold, "held_out_scenes": len(data.held_out),
                 "held_out_mse": mse(model, GraphSet(data.held_out, model_config.transform))}
    print(f"fold {cfg.fold}/{cfg.folds}: MSE {fold_info['held_out_mse']:.5f} on its "
          f"{len(data.held_out)} held-out training scenes", file=log, flush=True)
    return fold_info


def train_files(
    train_path: str | Path,
    dev_path: str | Path,
    out: str | Path,
    model_config: GATConfig,
    cfg: TrainConfig,
    log: TextIO | None = None,
) -> dict[str, Any]:
    """Read the splits, train, and write the checkpoint to `out`."""
    model, info = train(read_socnav1(train_path), read_socnav1(dev_path), model_config, cfg, log)
    meta = {k: v for k, v in info.items() if k != "history"}
    meta["train_data"] = str(Path(train_path).name)
    meta["dev_data"] = str(Path(dev_path).name)
    save_checkpoint(model, out, meta)
    return info
