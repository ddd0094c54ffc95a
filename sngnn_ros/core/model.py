"""The graph attention network (GAT) that regresses social compliance from the robot node.

One GAT layer (Veličković et al.; the form used by SNGNN) for a destination
node i with in-neighbours N(i) (self-loop included), per head h::

    z_j      = W_h x_j
    e_ij     = LeakyReLU_alpha(a_dst_h · z_i + a_src_h · z_j)
    α_ij     = softmax_{j in N(i)} e_ij
    x'_i     = || _h  Σ_j α_ij z_j   + b          (heads concatenated)

Hidden layers are followed by ELU (or ReLU, `GATConfig.activation`); the last
layer has one head and one unit, and the network's output is that unit at the
robot node (node 0 of every graph): the compliance score on the 0..1 scale
(1 = nobody disturbed).

This module holds the parameters and a general edge-list forward for a batch
of graphs of any topology (training, evaluation, the per-pose reference).
`sngnn_ros.core.engine` runs the same parameters over thousands of poses of one
scene, exploiting the shared topology.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .graph import FEATURES, N_FEATURES

CHECKPOINT_FORMAT = "sngnn_ros.gat/1"
# in-place activations between layers, by name
ACTIVATIONS = {"elu": F.elu_, "relu": F.relu_}


@dataclass(frozen=True)
class GATConfig:
    in_features: int = N_FEATURES  # node feature width (graph.FEATURES)
    hidden: int = 32  # units per head in hidden layers
    heads: int = 2  # attention heads in hidden layers (concatenated)
    layers: int = 5  # GAT layers in total, the 1-unit output layer included
    alpha: float = 0.2  # negative slope of the LeakyReLU in the attention logits
    dropout: float = 0.0  # feature dropout before each layer (training only)
    transform: int = 1  # scene-to-graph transform the model was trained on
    activation: str = "elu"  # between layers: "elu" (as in the GAT paper) or "relu" (cheaper)

    def __post_init__(self) -> None:
        if self.layers < 1 or self.hidden < 1 or self.heads < 1:
            raise ValueError(f"invalid GAT size: {self}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}")

    def widths(self) -> list[tuple[int, int, int]]:
        """(in_width, heads, units_per_head) of each layer."""
        out = []
        width = self.in_features
        for _ in range(self.layers - 1):
            out.append((width, self.heads, self.hidden))
            width = self.heads * self.hidden
        out.append((width, 1, 1))
        return out


class GATLayer(nn.Module):
    """One multi-head GAT layer; the graph is an argument of `forward`.

    Parameters mirror PyTorch Geometric's `GATConv` (lin weight, att_src,
    att_dst, bias) so the two can be compared with the same weights.

    Shapes:
        x: (n, in_width), src/dst: (E,) -> (n, heads * units)
    """

    def __init__(self, in_width: int, heads: int, units: int, alpha: float) -> None:
        super().__init__()
        self.heads, self.units, self.alpha = heads, units, alpha
        self.weight = nn.Parameter(torch.empty(in_width, heads * units))
        self.att_src = nn.Parameter(torch.empty(heads, units))
        self.att_dst = nn.Parameter(torch.empty(heads, units))
        self.bias = nn.Parameter(torch.zeros(heads * units))
        nn.init.xavier_uniform_(self.weight)
        nn.init.xavier_uniform_(self.att_src)
        nn.init.xavier_uniform_(self.att_dst)

    def forward(self, x: Tensor, src: Tensor, dst: Tensor) -> Tensor:
        n = x.shape[0]
        z = (x @ self.weight).view(n, self.heads, self.units)  # (n, H, C)
        s_src = (z * self.att_src).sum(-1)  # (n, H)
        s_dst = (z * self.att_dst).sum(-1)
        e = F.leaky_relu(s_src[src] + s_dst[dst], self.alpha)  # (E, H)
        e_max = torch.full((n, self.heads), -torch.inf, dtype=e.dtype, device=e.device)
        e_max = e_max.scatter_reduce(0, dst[:, None].expand_as(e), e, "amax")
        w = torch.exp(e - e_max[dst])
        denom = torch.zeros((n, self.heads), dtype=e.dtype, device=e.device).index_add_(0, dst, w)
        att = w / denom[dst]  # (E, H)
        out = torch.zeros_like(z).index_add_(0, dst, z[src] * att[..., None])
        return out.reshape(n, -1) + self.bias


class GAT(nn.Module):
    """Stack of GAT layers with ELU, read out at each graph's robot node.

    Inputs are standardised with the training set's feature mean and std
    (stored buffers, part of the checkpoint).
    """

    ARCH = "gat"

    def __init__(self, config: GATConfig) -> None:
        super().__init__()
        self.config = config
        self.layers = nn.ModuleList(
            GATLayer(w, h, c, config.alpha) for (w, h, c) in config.widths()
        )
        self.register_buffer("feat_mean", torch.zeros(config.in_features))
        self.register_buffer("feat_std", torch.ones(config.in_features))

    def normalise(self, x: Tensor) -> Tensor:
        return (x - self.feat_mean) / self.feat_std

    def forward(
        self, x: Tensor, src: Tensor, dst: Tensor, robot: Tensor, edge_type: Tensor | None = None
    ) -> Tensor:
        """Raw (unclamped) compliance at the nodes `robot` (B,) of a disjoint union.

        Shapes: x (n, F), src/dst (E,), robot (B,) -> (B,). `edge_type` is unused
        (transform 1 has no edge labels); it is accepted so all architectures
        share one signature.
        """
        h = self.normalise(x)
        last = len(self.layers) - 1
        act = F.elu if self.config.activation == "elu" else F.relu
        for i, layer in enumerate(self.layers):
            if self.config.dropout and self.training:
                h = F.dropout(h, self.config.dropout)
            h = layer(h, src, dst)
            if i < last:
                h = act(h)
        return h[robot, 0]


# --------------------------------------------------------------- architectures
# name -> (config dataclass, model class); every model class has ARCH, .config
# (with .transform), feat_mean/feat_std buffers and
# forward(x, src, dst, robot, edge_type) -> (B,)
ARCHITECTURES: dict[str, tuple[type, type]] = {"gat": (GATConfig, GAT)}


def register_architecture(name: str, config_cls: type, model_cls: type) -> None:
    ARCHITECTURES[name] = (config_cls, model_cls)


def _load_registry() -> None:
    from . import archs  # noqa: F401  registers the other architectures


def build_model(config: Any) -> nn.Module:
    """The model for a config dataclass of any registered architecture."""
    _load_registry()
    for _name, (cfg_cls, model_cls) in ARCHITECTURES.items():
        if type(config) is cfg_cls and getattr(config, "arch", _name) == _name:
            return model_cls(config)
    raise ValueError(f"no architecture for config {config!r}")


# ------------------------------------------------------------------ checkpoints
class CheckpointError(RuntimeError):
    """A model file that is missing, corrupt or incompatible with this code."""


def save_checkpoint(model: nn.Module, path: str | Path, meta: dict[str, Any] | None = None) -> None:
    """Write a versioned checkpoint: format, config, feature schema, weights, metadata."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "arch": model.ARCH,
        "config": dataclasses.asdict(model.config),
        "features": list(FEATURES),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "meta": meta or {},
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """Load a checkpoint written by `save_checkpoint`, checking format, schema and shapes."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"model file not found: {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise CheckpointError(f"cannot read model file {path}: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        fmt = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f"{path}: not a {CHECKPOINT_FORMAT} checkpoint (format {fmt!r})")
    _load_registry()
    arch = payload.get("arch")
    if arch not in ARCHITECTURES:
        raise CheckpointError(f"{path}: architecture {arch!r} is not supported "
                              f"(known: {sorted(ARCHITECTURES)})")
    config_cls, model_cls = ARCHITECTURES[arch]
    if list(payload.get("features", [])) != list(FEATURES):
        raise CheckpointError(f"{path}: feature schema differs from this version's")
    try:
        config = config_cls(**payload["config"])
        model = model_cls(config)
        state = payload["state_dict"]
        expected = model.state_dict()
        if set(state) != set(expected):
            raise CheckpointError(f"{path}: parameters {sorted(set(state) ^ set(expected))}")
        for k, v in state.items():
            if tuple(v.shape) != tuple(expected[k].shape):
                raise CheckpointError(
                    f"{path}: {k} has shape {tuple(v.shape)}, config needs "
                    f"{tuple(expected[k].shape)}"
                )
        model.load_state_dict(state)
    except (TypeError, KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: incompatible checkpoint: {exc}") from exc
    model.eval()
    return model, dict(payload.get("meta", {}))


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def describe(model: nn.Module) -> str:
    return json.dumps(dataclasses.asdict(model.config))
