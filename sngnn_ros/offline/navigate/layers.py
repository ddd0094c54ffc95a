"""The social layers a robot of `sngnn navigate` plans on, each map made as the node makes it.

A `Layer` is one of:

- ``none``: no social layer (only people's bodies are obstacles, in the planner);
- ``gat``: the shipped network (or ``PATH.pt``, any checkpoint);
- ``proxemics``: the fitted Gaussian personal spaces with their interaction terms
  (`sngnn_ros.core.proxemics`: a cost along the segment between interacting parties,
  the interaction-aware kind of Vega 2019 / social_nav2);
- ``gaussian``: the same personal spaces with the interaction terms off: what the common
  people layers give;

each with ``+motion`` for the node's motion prediction (`motion_horizon_s`,
default 1.2 s) or without it (horizon 0), with ``^K`` for the node's
``cost_exponent`` K (default 1; the cost ``100 s ** K`` of the node's ``cost_shape``:
the network's layers take the node's default, ``disturbing``; the Gaussians keep their
own cost, linear in them, ``power``, unless ``{cost_shape=...}`` says otherwise), e.g.
``gat+motion^2``, and last with ``{NAME=VALUE,...}`` for other parameters of the
node, e.g. ``gat+motion{nearest_people=4}`` (values as JSON, checked as the node
checks them); there ``links=given|inferred|none`` says what the layer is told of who
interacts where the data has links (SocNav1 scenes): their links on the node's
``interactions`` input (``given``, the default), none so that the node infers them from
the geometry (``inferred``: what a tracker gives), or none at all (``none``: the node's
``infer_interactions`` off). `SocialMap` makes the map of one
layer with the estimator's own code, without ROS: `SceneInputs` given the
tracked people (with their velocities, as people_msgs carries them), the
room and the robot's pose, then `Estimation.make_map` with an in-process
scorer and the node's `EstimatorConfig` defaults (an 8 m × 8 m grid at 0.05 m
centred on the robot, the robot's yaw at every cell, the adaptive
evaluation, inferred interactions, the nearest 20 people), capped at
``max_cost`` as the node publishes it.
"""

from __future__ import annotations

import json
import time
from collections.abc import Hashable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...core.costmap import GridGeometry, compute_costmap
from ...core.proxemics import ProxemicsModel
from ...core.scene import Entity, Scene
from ...estimator.estimation import Estimation, published
from ...estimator.health import MapStats
from ...estimator.node_config import EstimatorConfig, validate
from ...estimator.pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InteractionRef,
    SceneInputs,
    Stamped,
)
from ...estimator.scorer import MapJob, MapResult
from .timing import TALLY

__all__ = ["DEFAULT_LAYERS", "Layer", "ProxemicsScorer", "SocialMap", "layer_config"]

DEFAULT_LAYERS = ("none", "proxemics+motion", "gat", "gat+motion")
MODELS = ("none", "proxemics", "gaussian", "gat")  # and a checkpoint .pt
MOTION = "+motion"
#: what a layer's name sets (+motion, ^K) or the benchmark does (the network in process)
OWN_PARAMS = ("motion_horizon_s", "cost_exponent", "inference_process")
LINKS = ("given", "inferred", "none")  # the layer's {links=...}: what it is told of who interacts
FRAME = "map"


@dataclass(frozen=True)
class Layer:
    """A layer as named on the command line (see the module docstring)."""

    name: str
    model: str  # 'none', 'proxemics', 'gat' (the shipped file) or a checkpoint path
    motion: bool
    exponent: float = 1.0  # the node's cost_exponent
    params: tuple[tuple[str, Any], ...] = ()  # other parameters of the node, {NAME=VALUE}
    links: str = "given"  # {links=...} (module docstring)

    @classmethod
    def parse(cls, spec: str) -> Layer:
        head, params = _params(spec)
        links = dict(params).pop("links", "given")
        params = tuple((k, v) for k, v in params if k != "links")
        base, _, power = head.partition("^")
        exponent = _exponent(spec, power) if power else 1.0
        if (power or params) and base == "none":
            raise ValueError(f"layer {spec!r}: no social layer has no map to shape")
        model = base[:-len(MOTION)] if base.endswith(MOTION) else base
        if not model:
            raise ValueError(f"layer {spec!r}: name a model (none, proxemics, gat or a .pt)")
        if model == "none" and model != head:
            raise ValueError("layer 'none+motion': no social layer has no motion to predict")
        if model not in MODELS and not model.endswith(".pt"):
            raise ValueError(f"layer {spec!r}: none, proxemics, gat, gaussian or a checkpoint "
                             ".pt, each with +motion or without")
        if model in ("proxemics", "gaussian") and links == "none":
            raise ValueError(f"layer {spec!r}: links=none is for the network (the node's "
                             "infer_interactions off)")
        return cls(spec, model, base.endswith(MOTION), exponent, params, links)


def _params(spec: str) -> tuple[str, tuple[tuple[str, Any], ...]]:
    """A layer's name without its ``{NAME=VALUE,...}``, and those parameters, checked as the
    node checks them (the ones a layer sets itself refused)."""
    if not spec.endswith("}"):
        return spec, ()
    head, brace, body = spec[:-1].partition("{")
    if not brace or not body:
        raise ValueError(f"layer {spec!r}: parameters go last, as {{NAME=VALUE,...}}")
    params: dict[str, Any] = {}
    for item in body.split(","):
        name, eq, text = (part.strip() for part in item.partition("="))
        if not eq or not name:
            raise ValueError(f"layer {spec!r}: {item!r} is not NAME=VALUE")
        if name in OWN_PARAMS:
            raise ValueError(f"layer {spec!r}: {name} is set by the layer's name "
                             "(+motion, ^K) or by the benchmark")
        if name == "links":
            if text not in LINKS:
                raise ValueError(f"layer {spec!r}: links={text} is not one of "
                                 f"{', '.join(LINKS)}")
            params[name] = text
            continue
        try:
            params[name] = json.loads(text)
        except json.JSONDecodeError:
            params[name] = text
    reason = validate({k: v for k, v in params.items() if k != "links"})
    if reason:
        raise ValueError(f"layer {spec!r}: {reason}")
    return head, tuple(params.items())


def _exponent(spec: str, text: str) -> float:
    """K of a layer's ``^K``, checked as the node checks its cost_exponent parameter."""
    try:
        k = float(text)
    except ValueError:
        raise ValueError(f"layer {spec!r}: ^K needs a number K, the node's "
                         "cost_exponent") from None
    reason = validate({"cost_exponent": k})
    if reason:
        raise ValueError(f"layer {spec!r}: {reason}")
    return k


class ProxemicsScorer:
    """The estimator's `Scorer` protocol over `ProxemicsModel`, in this process: its maps go
    through `compute_costmap` as the network's do (same grid, evaluation, room)."""

    def __init__(self, model: ProxemicsModel | None = None) -> None:
        self._model = model if model is not None else ProxemicsModel.load_default()

    def plan(self, scene: Scene) -> Scene:  # compute_costmap's estimator: no planning
        return scene

    def score_plan(self, plan: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        return self._model.score(plan, poses)

    def costmap(self, job: MapJob, should_stop: Any = None) -> MapResult:
        t0 = time.perf_counter()
        cm = compute_costmap(self, job.scene, job.grid, job.headings,  # type: ignore[arg-type]
                             outside=job.outside, evaluation=job.evaluation,  # type: ignore
                             adaptive=job.adaptive, should_stop=should_stop,
                             outline=job.outline)
        at = None if job.robot is None else float(self._model.score(job.scene,
                                                                    np.asarray([job.robot]))[0])
        return MapResult(cm, at, time.perf_counter() - t0)

    def score(self, key: Hashable, scene: Scene,
              poses: NDArray[np.float64]) -> NDArray[np.float32]:
        return self._model.score(scene, poses)

    def set_chunk(self, chunk: int) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"model": "proxemics", "process": "in-process", "alive": True}

    def close(self) -> None:
        pass


def _personal_spaces(model: str) -> ProxemicsModel:
    """The fitted proxemics baseline; for ``gaussian`` with its interaction terms off."""
    fitted = ProxemicsModel.load_default()
    if model == "proxemics":
        return fitted
    return ProxemicsModel(replace(fitted.params, interaction_amplitude=0.0),
                          {"what": "the fitted personal spaces, interaction terms off"})


def layer_config(layer: Layer, base: EstimatorConfig | None = None) -> EstimatorConfig:
    """The estimator's configuration of `layer`'s maps: `base` (the node's defaults, one
    thread) with the layer's parameters, motion horizon and cost exponent, the network in
    this process."""
    base = base if base is not None else EstimatorConfig(threads=1)
    if layer.model in ("proxemics", "gaussian"):  # a Gaussian's own cost: linear in it
        base = replace(base, cost_shape="power")
    base = replace(base, **dict(layer.params))
    horizon = base.motion_horizon_s if layer.motion else 0.0
    infer = base.infer_interactions and layer.links != "none"
    return replace(base, inference_process=False, motion_horizon_s=horizon,
                   cost_exponent=layer.exponent, infer_interactions=infer)


class SocialMap:
    """One layer's costmaps through the estimator's code (see the module docstring)."""

    def __init__(self, layer: Layer, config: EstimatorConfig | None = None) -> None:
        from ...core.resources import default_model_path

        self.layer = layer
        self.config = layer_config(layer, config)
        self.inputs = SceneInputs(FRAME)
        self._est: Estimation | None = None
        if layer.model != "none":
            path = str(default_model_path()) if layer.model in MODELS else layer.model
            factory = (lambda cfg: ProxemicsScorer(_personal_spaces(layer.model))) \
                if layer.model in ("proxemics", "gaussian") else None
            self._est = Estimation(path, self.inputs, MapStats(), lambda: self.config,
                                   lambda: 0, lambda key, msg: None, lambda msg: None,
                                   scorer_factory=factory)

    def start(self, room: NDArray[np.float64], objects: tuple[Entity, ...] = (),
              links: tuple[InteractionRef, ...] | None = None) -> None:
        """A new episode in `room` (M, 2) [m], with `objects` standing in it and, for a layer
        that is given them (``links=given``), who interacts (`links`, by index)."""
        self.inputs.put(ROOM, Stamped(np.asarray(room, np.float64), FRAME, 0), now_ns=0)
        self.inputs.put(OBJECTS, Stamped(tuple(objects), FRAME, 0), now_ns=0)
        if links is not None and self.layer.links == "given":
            self.inputs.put(INTERACTIONS, Stamped(tuple(links), FRAME, 0), now_ns=0)

    def costs(self, people: NDArray[np.float64], robot: tuple[float, float, float]
              ) -> tuple[GridGeometry, NDArray[np.int8]] | None:
        """The published map (grid, costs -1..max_cost) for `people` (M, 5: x, y, vx, vy,
        yaw) and the robot pose; None for no social layer."""
        if self._est is None:
            return None
        with TALLY.part("map"):
            tracked = tuple(Entity(0, float(p[0]), float(p[1]), float(p[4]), float(p[2]),
                                   float(p[3])) for p in people)
            self.inputs.put(PEOPLE, Stamped(tracked, FRAME, 0), now_ns=0)
            self.inputs.put(ROBOT, Stamped(tuple(map(float, robot)), FRAME, 0), now_ns=0)
            made = self._est.make_map()
            out = made.grid, published(made.result.costmap, self.config).cost
        TALLY.add("scorer", made.result.compute_s)
        TALLY.count("maps")
        TALLY.count("poses", made.result.costmap.n_poses or 0)
        return out

    def close(self) -> None:
        if self._est is not None:
            self._est.close()
