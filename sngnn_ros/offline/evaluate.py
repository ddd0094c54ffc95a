"""MSE of a model over a SocNav1 file, on the 0..1 scale (as the paper reports it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..core.engine import ComplianceEstimator
from ..core.scene import LabelledScene, read_socnav1
from .data import GraphSet
from .train import predict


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


def model_name(model: ComplianceEstimator | SceneScorer) -> str:
    if isinstance(model, ComplianceEstimator):
        cfg = model.config
        arch = getattr(model.model, "ARCH", "gat")
        heads = f"{cfg.heads}x" if hasattr(cfg, "heads") else ""
        return f"{arch} {cfg.layers} layers {heads}{cfg.hidden}"
    return model.name


def evaluate_scenes(model, scenes: list[LabelledScene]) -> dict[str, Any]:
    y = np.array([s.score for s in scenes])
    if np.any(np.isnan(y)):
        raise ValueError("every scene needs a score to be evaluated")
    pred = predict_scenes(model, scenes)
    return {"model": model_name(model), "mse": float(np.mean((pred - y) ** 2)), "n": len(y)}


def evaluate_file(model, path: str | Path) -> dict[str, Any]:
    """Evaluate on a SocNav1 JSON-lines file; errors name the file and line."""
    result = evaluate_scenes(model, read_socnav1(path))
    result["data"] = str(path)
    return result
