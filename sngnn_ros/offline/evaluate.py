"""MSE of a model over a SocNav1 file, on the 0..1 scale (as the paper reports it)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..core.engine import ComplianceEstimator
from ..core.interactions import with_inferred_interactions
from ..core.scene import LabelledScene, read_socnav1
from .data import GraphSet
from .train import fold_of, predict


class SceneScorer(Protocol):
    """Anything that scores SocNav1 scenes with the robot at its own origin."""

    name: str

    def predict_scenes(self, scenes: list[LabelledScene]) -> np.ndarray: ...


def predict_scenes(model: ComplianceEstimator | SceneScorer, scenes: list[LabelledScene]):
    """Compliance 0..1 for each scene (robot at the origin of the scene's frame)."""
    if isinstance(model, ComplianceEstimator):
        return predict(model.model, GraphSet(scenes, model.config.transform))
    return np.asarray(model.predict_scenes(scenes), dtype=np.float64)


class Ensemble:
    """The mean score of several models (e.g. teachers of different seeds, as distilled from)."""

    def __init__(self, members: list[ComplianceEstimator | SceneScorer]) -> None:
        if not members:
            raise ValueError("an ensemble needs at least one model")
        self.members = list(members)
        self.name = f"mean of {len(members)} models"

    def predict_scenes(self, scenes: list[LabelledScene]) -> np.ndarray:
        return np.mean([predict_scenes(m, scenes) for m in self.members], axis=0)


class CrossFitted:
    """Fold models of one split (`sngnn train --folds K --fold k`, k = 0..K-1) scoring it
    out of fold: each scene by the one model that was trained without it.

    A K-fold estimate on the training split — on 8,168 SocNav1 scenes, 15 times
    as many as dev — of what the recipe the models share gives on unseen scenes.
    Only the split they were made from can be scored (same number of scenes).
    """

    def __init__(self, paths: list[str | Path]) -> None:
        from ..core.model import CheckpointError, load_checkpoint

        folds = []
        for path in paths:
            model, meta = load_checkpoint(path)
            if not meta.get("fold"):
                raise CheckpointError(f"{path}: not a fold model (trained without --folds)")
            folds.append((meta["fold"], ComplianceEstimator(model)))
        splits = {(f["folds"], f["scenes"]) for f, _ in folds}
        k = folds[0][0]["folds"]
        if len(splits) > 1 or sorted(f["fold"] for f, _ in folds) != list(range(k)):
            raise CheckpointError("out-of-fold evaluation needs one model per fold of one split, "
                                  f"got (fold, K, scenes) "
                                  f"{[(f['fold'], f['folds'], f['scenes']) for f, _ in folds]}")
        self.folds, self.scenes = k, folds[0][0]["scenes"]
        self.members = [est for _, est in sorted(folds, key=lambda fe: fe[0]["fold"])]
        self.name = f"out of fold, {k} x {model_name(self.members[0])}"

    def predict_scenes(self, scenes: list[LabelledScene]) -> np.ndarray:
        if len(scenes) != self.scenes:
            raise ValueError(f"fold models of a {self.scenes}-scene split score only that split, "
                             f"not {len(scenes)} scenes")
        fold = fold_of(len(scenes), self.folds)
        out = np.empty(len(scenes))
        for k, est in enumerate(self.members):
            idx = np.flatnonzero(fold == k)
            out[idx] = predict_scenes(est, [scenes[i] for i in idx])
        return out


class NearestOnly:
    """A network scoring each scene at the robot as the node does with its
    ``nearest_people`` K: with only the K people nearest the robot (and SocNav1's most
    objects), through the engine's per-pose path; scenes of K people or fewer score as
    they do whole."""

    def __init__(self, est: ComplianceEstimator, people: int) -> None:
        from ..core.nearest import SOCNAV1_MAX_OBJECTS, Nearest

        self.est = ComplianceEstimator(est.model, nearest=Nearest(people, SOCNAV1_MAX_OBJECTS))
        self.name = f"{model_name(est)}, the {people} nearest people"

    def predict_scenes(self, scenes: list[LabelledScene]) -> np.ndarray:
        robot = np.zeros((1, 3))
        return np.array([float(self.est.score(s.scene, robot)[0]) for s in scenes])


LINKS = ("given", "inferred", "none")


def with_links(scenes: list[LabelledScene], links: str, **rule: float) -> list[LabelledScene]:
    """The scenes with their hand-made interactions ('given'), those the node's rule infers
    ('inferred', what a tracker without interactions gets; `rule` as for
    `infer_interactions`, default the node's) or none."""
    if links == "given":
        return scenes
    if links not in LINKS:
        raise ValueError(f"links must be one of {LINKS}, got {links!r}")
    return [dataclasses.replace(ls, scene=with_inferred_interactions(ls.scene, **rule)
                                if links == "inferred"
                                else dataclasses.replace(ls.scene, interactions=()))
            for ls in scenes]


def model_name(model: ComplianceEstimator | SceneScorer) -> str:
    if isinstance(model, ComplianceEstimator):
        cfg = model.config
        arch = getattr(model.model, "ARCH", "gat")
        heads = f"{cfg.heads}x" if hasattr(cfg, "heads") else ""
        return f"{arch} {cfg.layers} layers {heads}{cfg.hidden}"
    return model.name


def scene_errors(model, scenes: list[LabelledScene]) -> np.ndarray:
    """Squared error of each scene's score (their mean is the MSE)."""
    y = np.array([s.score for s in scenes])
    if np.any(np.isnan(y)):
        raise ValueError("every scene needs a score to be evaluated")
    return (predict_scenes(model, scenes) - y) ** 2


def summary(model, errors: np.ndarray) -> dict[str, Any]:
    """What `sngnn evaluate` reports of a model from its `scene_errors`."""
    return {"model": model_name(model), "mse": float(np.mean(errors)), "n": len(errors)}


def evaluate_scenes(model, scenes: list[LabelledScene]) -> dict[str, Any]:
    return summary(model, scene_errors(model, scenes))


def paired_difference(errors_a: np.ndarray, errors_b: np.ndarray, resamples: int = 2000,
                      seed: int = 0) -> dict[str, float]:
    """MSE of b minus MSE of a on the same scenes, and how far the scenes drawn decide it.

    A paired bootstrap: `resamples` draws of the scenes with replacement, each
    model scored on the same draw. `sd` is the standard deviation of the
    difference over the draws and `low`/`high` its central 95 % interval, so a
    difference well inside ±2 sd is one another sample of scenes could reverse.
    """
    a = np.asarray(errors_a, dtype=np.float64)
    b = np.asarray(errors_b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError("paired_difference needs two equal, non-empty lists of errors")
    if resamples < 2:
        raise ValueError("resamples must be at least 2")
    d = b - a
    rng = np.random.default_rng(seed)
    draws = np.empty(resamples)
    for k in range(resamples):  # one draw at a time: memory stays O(scenes)
        draws[k] = d[rng.integers(0, len(d), len(d))].mean()
    low, high = np.quantile(draws, [0.025, 0.975])
    return {"diff": float(d.mean()), "sd": float(draws.std()), "low": float(low),
            "high": float(high), "resamples": resamples}


def evaluate_file(model, path: str | Path) -> dict[str, Any]:
    """Evaluate on a SocNav1 JSON-lines file; errors name the file and line."""
    result = evaluate_scenes(model, read_socnav1(path))
    result["data"] = str(path)
    return result
