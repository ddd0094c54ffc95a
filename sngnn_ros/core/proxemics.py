"""A model-based baseline: Gaussian personal spaces around people, as social costmap layers use.

This is the kind of hand-made model the SNGNN paper compares the GAT with
(it reports a test MSE of 0.12965 for one). Every human carries an
asymmetric Gaussian personal space, wider in front of the person than behind
(Kirby's asymmetric Gaussian; the static form of the proxemic layer of ROS
`social_navigation_layers`). In the person's frame, with the robot at
forward offset f and lateral offset l [m] from the person::

    cost_h = A · exp(-(f² / (2 σ_f²) + l² / (2 σ_s²))),   σ_f = σ_front if f >= 0 else σ_back

An interaction adds a cost along the segment between its two parties, at
distance d [m] from the robot to that segment::

    cost_i = A_i · exp(-d² / (2 σ_i²))

and the robot's compliance is ``clip(1 - max(cost_h, cost_i over all humans and
interactions), 0, 1)`` (1 with nobody around). The robot's own heading plays no
part. The six parameters are fitted on the SocNav1 training split (Manso,
Bachiller, Núñez, Calderita, Faria; CC BY 4.0) by a coarse grid search
refined by a pattern search, numpy only.

Command line::

    python -m sngnn_ros.core.proxemics fit --train socnav_training.json --out models/proxemics.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .resources import find_resource
from .scene import LabelledScene, Scene, poses_array, read_socnav1

__all__ = ["FORMAT", "ProxemicsError", "ProxemicsModel", "ProxemicsParams", "main"]

FORMAT = "sngnn_ros.proxemics/1"
DEFAULT_FILE = "proxemics.json"
DATA_CREDIT = (
    "SocNav1 by L. J. Manso, P. Bachiller, P. Núñez, L. V. Calderita, D. R. Faria "
    "(CC BY 4.0, github.com/gnns4hri/SocNav1)"
)


class ProxemicsError(ValueError):
    """A proxemics parameter file that is missing fields, has bad values or another format."""


@dataclass(frozen=True)
class ProxemicsParams:
    """Parameters of the personal-space model (defaults: textbook values, before fitting)."""

    amplitude: float = 1.0  # peak cost at a person, 0..1 (1 = compliance 0 on top of them)
    sigma_front: float = 1.0  # [m] std of the Gaussian along the person's facing, in front
    sigma_back: float = 0.5  # [m] std along the facing axis, behind the person
    sigma_side: float = 0.6  # [m] std across the facing axis (left/right)
    interaction_amplitude: float = 0.5  # peak cost on the segment between interacting parties
    interaction_sigma: float = 0.4  # [m] std of the cost across that segment

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProxemicsError(f"{f.name} must be a finite number, got {v!r}")
        for name in ("sigma_front", "sigma_back", "sigma_side", "interaction_sigma"):
            if getattr(self, name) <= 0:
                raise ProxemicsError(f"{name} must be > 0 [m], got {getattr(self, name)}")
        for name in ("amplitude", "interaction_amplitude"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ProxemicsError(f"{name} must be in 0..1, got {getattr(self, name)}")

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: Any) -> ProxemicsParams:
        if not isinstance(d, dict):
            raise ProxemicsError(f"params must be an object, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        if set(d) != names:
            missing, extra = sorted(names - set(d)), sorted(set(d) - names)
            raise ProxemicsError(f"params: missing {missing}, unknown {extra}")
        return cls(**{k: float(v) for k, v in d.items()})


# ------------------------------------------------------------------- the maths
def person_cost(
    forward: NDArray[np.float64], lateral: NDArray[np.float64], p: ProxemicsParams
) -> NDArray[np.float64]:
    """Personal-space cost at offsets (forward, lateral) [m] in the person's frame."""
    sigma_f = np.where(forward >= 0.0, p.sigma_front, p.sigma_back)
    return p.amplitude * np.exp(-0.5 * ((forward / sigma_f) ** 2 + (lateral / p.sigma_side) ** 2))


def segment_cost(dist: NDArray[np.float64], p: ProxemicsParams) -> NDArray[np.float64]:
    """Interaction cost at distance `dist` [m] from the segment between the two parties."""
    return p.interaction_amplitude * np.exp(-0.5 * (dist / p.interaction_sigma) ** 2)


def _person_frame(
    scene: Scene, xy: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Forward and lateral offsets (H, P) [m] of the points `xy` (P, 2) from each human."""
    if not scene.humans:
        return np.zeros((0, len(xy))), np.zeros((0, len(xy)))
    h = np.array([(e.x, e.y, e.yaw) for e in scene.humans], dtype=np.float64)
    dx = xy[None, :, 0] - h[:, 0:1]
    dy = xy[None, :, 1] - h[:, 1:2]
    c, s = np.cos(h[:, 2:3]), np.sin(h[:, 2:3])
    return c * dx + s * dy, -s * dx + c * dy


def _segment_distances(scene: Scene, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance (I, P) [m] from the points `xy` (P, 2) to each interaction's segment."""
    where = {e.id: (e.x, e.y) for e in scene.humans + scene.objects}
    pairs = [(where[it.a], where[it.b]) for it in scene.unique_interactions()
             if it.a in where and it.b in where]
    if not pairs:
        return np.zeros((0, len(xy)))
    seg = np.array(pairs, dtype=np.float64)  # (I, 2 ends, 2)
    a = seg[:, 0][:, None, :]  # (I, 1, 2)
    ab = (seg[:, 1] - seg[:, 0])[:, None, :]
    ap = xy[None] - a  # (I, P, 2)
    len2 = np.sum(ab**2, axis=-1)
    t = np.clip(np.sum(ap * ab, axis=-1) / np.where(len2 > 1e-12, len2, 1.0), 0.0, 1.0)
    return np.linalg.norm(ap - t[..., None] * ab, axis=-1)


@dataclass(frozen=True)
class _Origins:
    """Pose-independent geometry of many scenes, robot at each scene's origin (for fitting)."""

    forward: NDArray[np.float64]  # (sum H,) robot's offset in each human's frame [m]
    lateral: NDArray[np.float64]
    human_scene: NDArray[np.int64]  # (sum H,) scene index of each human
    seg_dist: NDArray[np.float64]  # (sum I,) robot's distance to each interaction segment [m]
    seg_scene: NDArray[np.int64]
    n: int

    @classmethod
    def of(cls, scenes: Sequence[Scene]) -> _Origins:
        origin = np.zeros((1, 2))
        f, lat, hs, d, ds = [], [], [], [], []
        for i, sc in enumerate(scenes):
            fw, la = _person_frame(sc, origin)
            f.append(fw[:, 0])
            lat.append(la[:, 0])
            hs.append(np.full(len(fw), i))
            sd = _segment_distances(sc, origin)[:, 0]
            d.append(sd)
            ds.append(np.full(len(sd), i))

        def cat(parts: list[NDArray], dtype: type) -> NDArray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        return cls(cat(f, np.float64), cat(lat, np.float64), cat(hs, np.int64),
                   cat(d, np.float64), cat(ds, np.int64), len(scenes))

    def compliance(self, p: ProxemicsParams) -> NDArray[np.float64]:
        worst = np.zeros(self.n)
        np.maximum.at(worst, self.human_scene, person_cost(self.forward, self.lateral, p))
        if p.interaction_amplitude > 0:
            np.maximum.at(worst, self.seg_scene, segment_cost(self.seg_dist, p))
        return np.clip(1.0 - worst, 0.0, 1.0)


def _scenes_of(scenes: Sequence[LabelledScene | Scene]) -> list[Scene]:
    return [s.scene if isinstance(s, LabelledScene) else s for s in scenes]


# ------------------------------------------------------------------- fitting
# Search space: amplitudes on a linear scale in 0..1, sigmas on a log scale.
_BOUNDS = {
    "amplitude": (0.05, 1.0),
    "sigma_front": (0.1, 6.0),
    "sigma_back": (0.1, 6.0),
    "sigma_side": (0.1, 6.0),
    "interaction_amplitude": (0.0, 1.0),
    "interaction_sigma": (0.05, 3.0),
}
_LOG = {"sigma_front", "sigma_back", "sigma_side", "interaction_sigma"}
_GRID = {
    "amplitude": (0.7, 0.85, 1.0),
    "sigma_front": (0.6, 1.0, 1.6, 2.5),
    "sigma_back": (0.4, 0.7, 1.1, 1.8),
    "sigma_side": (0.4, 0.7, 1.1, 1.8),
    "interaction_amplitude": (0.0, 0.4),
    "interaction_sigma": (0.4,),
}


def _pattern_search(
    loss: Callable[[ProxemicsParams], float],
    start: ProxemicsParams,
    step: float = 0.25,
    tol: float = 0.005,
    max_evals: int = 400,
) -> tuple[ProxemicsParams, float, int]:
    """Hooke-Jeeves-style coordinate search: try ±step on each parameter, halve when stuck.

    Steps are multiplicative (×e^±step) for sigmas and additive (±step/2.5) for amplitudes.
    """
    best, best_loss, evals = start, loss(start), 1
    names = list(_BOUNDS)
    while step > tol and evals < max_evals:
        improved = False
        for name in names:
            for sign in (1.0, -1.0):
                v = getattr(best, name)
                v = v * math.exp(sign * step) if name in _LOG else v + sign * step / 2.5
                lo, hi = _BOUNDS[name]
                v = min(max(v, lo), hi)
                if v == getattr(best, name):
                    continue
                cand = dataclasses.replace(best, **{name: v})
                cand_loss = loss(cand)
                evals += 1
                if cand_loss < best_loss - 1e-12:
                    best, best_loss, improved = cand, cand_loss, True
                    break
        if not improved:
            step /= 2.0
    return best, best_loss, evals


# ------------------------------------------------------------------- the model
class ProxemicsModel:
    """Compliance from Gaussian personal spaces; implements `evaluate.SceneScorer`.

    Args:
        params: the model's parameters (default: textbook values, unfitted).
        meta: free-form information kept in the JSON file (how it was fitted).
    """

    name = "proxemics"

    def __init__(self, params: ProxemicsParams | None = None,
                 meta: dict[str, Any] | None = None) -> None:
        self.params = params if params is not None else ProxemicsParams()
        self.meta: dict[str, Any] = dict(meta or {})

    def __repr__(self) -> str:
        return f"ProxemicsModel({self.params})"

    # ------------------------------------------------------------- scoring
    def score(self, scene: Scene, poses: NDArray[np.float64] | Sequence) -> NDArray[np.float32]:
        """Compliance 0..1 of `scene` at each robot pose (P, 3) [m, m, rad] (yaw unused)."""
        poses = poses_array(poses) if len(poses) else np.zeros((0, 3))
        xy = poses[:, :2]
        worst = np.zeros(len(xy))
        fw, lat = _person_frame(scene, xy)
        if len(fw):
            worst = np.maximum(worst, person_cost(fw, lat, self.params).max(axis=0))
        dist = _segment_distances(scene, xy)
        if len(dist):
            worst = np.maximum(worst, segment_cost(dist, self.params).max(axis=0))
        return np.clip(1.0 - worst, 0.0, 1.0).astype(np.float32)

    def predict_scenes(self, scenes: Sequence[LabelledScene | Scene]) -> NDArray[np.float64]:
        """Compliance 0..1 of each scene with the robot at the scene's origin: (S,)."""
        return _Origins.of(_scenes_of(scenes)).compliance(self.params)

    # ------------------------------------------------------------- fitting
    def fit(self, train_scenes: Sequence[LabelledScene], max_evals: int = 400) -> ProxemicsModel:
        """Fit the parameters to the labels of `train_scenes` (training split only!).

        Least squares on the 0..1 scale: a coarse grid (plus the current
        parameters), then a pattern search from the best point. Replaces
        `self.params`, records the fit in `self.meta["fit"]`, returns self.
        """
        y = np.array([s.score for s in train_scenes], dtype=np.float64)
        if len(y) == 0 or np.any(np.isnan(y)):
            raise ValueError("fit needs at least one scene, every one with a score")
        t0 = time.monotonic()
        geo = _Origins.of(_scenes_of(train_scenes))

        def loss(p: ProxemicsParams) -> float:
            return float(np.mean((geo.compliance(p) - y) ** 2))

        initial = self.params
        initial_loss = loss(initial)
        best, best_loss = initial, initial_loss
        names = list(_GRID)
        n_grid = 0
        for values in np.array(np.meshgrid(*_GRID.values(), indexing="ij")).reshape(
            len(names), -1
        ).T:
            cand = ProxemicsParams(**dict(zip(names, values.tolist(), strict=True)))
            cand_loss = loss(cand)
            n_grid += 1
            if cand_loss < best_loss:
                best, best_loss = cand, cand_loss
        best, best_loss, n_search = _pattern_search(loss, best, max_evals=max_evals)
        self.params = ProxemicsParams(**{k: round(v, 4) for k, v in best.as_dict().items()})
        self.meta["fit"] = {
            "n_scenes": len(y),
            "initial_params": initial.as_dict(),
            "initial_train_mse": initial_loss,
            "train_mse": loss(self.params),
            "evaluations": n_grid + n_search,
            "seconds": round(time.monotonic() - t0, 2),
        }
        return self

    # ------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write the parameters (and `meta`) as a small JSON file."""
        path = Path(path)
        payload = {"format": FORMAT, "name": self.name, "params": self.params.as_dict(),
                   "data": DATA_CREDIT, **{k: v for k, v in self.meta.items()
                                           if k not in ("format", "name", "params", "data")}}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ProxemicsModel:
        """Read a file written by `save`; a wrong format or bad values raise `ProxemicsError`."""
        path = Path(path)
        try:
            payload = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ProxemicsError(f"{path}: not JSON: {exc}") from exc
        if not isinstance(payload, dict) or payload.get("format") != FORMAT:
            fmt = payload.get("format") if isinstance(payload, dict) else None
            raise ProxemicsError(f"{path}: not a {FORMAT} file (format {fmt!r})")
        try:
            params = ProxemicsParams.from_dict(payload.get("params"))
        except ProxemicsError as exc:
            raise ProxemicsError(f"{path}: {exc}") from exc
        meta = {k: v for k, v in payload.items() if k not in ("format", "name", "params", "data")}
        return cls(params, meta)

    @classmethod
    def load_default(cls) -> ProxemicsModel:
        """The fitted parameters installed beside the GAT checkpoint (models/proxemics.json)."""
        return cls.load(find_resource("models", DEFAULT_FILE))


# ------------------------------------------------------------------- command line
def _cmd_fit(args: argparse.Namespace) -> int:
    try:
        train = read_socnav1(args.train)
        model = ProxemicsModel().fit(train, max_evals=args.max_evals)
    except (OSError, ValueError) as exc:
        print(f"proxemics fit: {exc}", file=sys.stderr)
        return 2
    model.meta["fit"]["train_data"] = Path(args.train).name
    model.meta["fit"]["command"] = "python -m sngnn_ros.core.proxemics " + " ".join(
        shlex.quote(a) for a in sys.argv[1:]
    )
    fit = model.meta["fit"]
    print(f"fitted on {fit['n_scenes']} scenes in {fit['seconds']:.1f}s "
          f"({fit['evaluations']} evaluations): train MSE {fit['initial_train_mse']:.5f} -> "
          f"{fit['train_mse']:.5f}")
    print(json.dumps(model.params.as_dict()))
    if args.dev:  # report only: the dev split plays no part in the fit
        dev = read_socnav1(args.dev)
        y = np.array([s.score for s in dev])
        dev_mse = float(np.mean((model.predict_scenes(dev) - y) ** 2))
        print(f"dev MSE {dev_mse:.5f} over {len(dev)} scenes of {args.dev}")
    print(f"wrote {model.save(args.out)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sngnn_ros.core.proxemics",
                                description="Gaussian personal-space baseline (SocNav1).")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="fit the parameters on a training split and write JSON")
    f.add_argument("--train", required=True, help="SocNav1 JSON-lines training split")
    f.add_argument("--out", default=f"models/{DEFAULT_FILE}", help="JSON file to write")
    f.add_argument("--dev", help="optional split to report the MSE on (not used to fit)")
    f.add_argument("--max-evals", type=int, default=400, help="pattern-search budget")
    f.set_defaults(func=_cmd_fit)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
