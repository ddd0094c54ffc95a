"""The other architectures of the paper's comparison: GCN, RGCN, GG-NN and RGCN+GAT.

Every layer here works on a batch of graphs given as one disjoint union: node
features ``x`` (n, F) and directed edges ``src -> dst`` (E,) with self-loops
already in the list (both transforms of `sngnn_ros.core.graph` add them), plus, for
the relational layers, an ``edge_type`` (E,) per edge. The graph is always an
argument of ``forward``; no layer stores it.

Models (``ARCH`` = registry name; `ArchConfig.arch` picks one)::

    gcn                   GCN layers                       (paper: transform 1)
    rgcn                  RGCN layers                      (paper: transform 2)
    ggnn                  one gated graph layer, T steps   (paper: transform 2)
    rgcn_gat_stacked      ceil(L/2) RGCN, then floor(L/2) GAT layers, one width
    rgcn_gat_interleaved  RGCN, GAT, RGCN, GAT, ... (L in all), one width
    rgcn_gat_decreasing   as stacked, widths decreasing linearly to the 1-unit output

(``gat`` is `sngnn_ros.core.model.GAT`.) Any of them runs on either transform
(`ArchConfig.transform`). Transform 1 has no edge labels (``edge_type`` is -1
everywhere): relational layers then see one relation, i.e. every edge is
relation 0 — RGCN becomes a mean-aggregating GCN with a root weight and GG-NN
its untyped form. GCN and GAT ignore edge types on transform 2.

Hidden layers are followed by ELU (or ReLU); the last layer has one unit and
the output is that unit at each graph's robot node, raw (not clamped), on the
0..1 compliance scale. Inputs are standardised first with the training set's
feature mean and std (buffers ``feat_mean``/``feat_std``, set by
`sngnn_ros.offline.train.train` and saved in the checkpoint).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .graph import EDGE_TYPES, N_FEATURES
from .model import ARCHITECTURES, GATLayer, register_architecture

ARCHS = (
    "gcn", "rgcn", "ggnn", "rgcn_gat_stacked", "rgcn_gat_interleaved", "rgcn_gat_decreasing",
)  # fmt: skip
_ACT = {"elu": F.elu, "relu": F.relu}


def paper_transform(arch: str) -> int:
    """The transform the paper ran `arch` on: 1 ("Alg. 1") for gat and gcn, else 2."""
    return 1 if arch in ("gat", "gcn") else 2


def _glorot(t: Tensor) -> Tensor:
    """Glorot-uniform over the last two dimensions (PyG's `inits.glorot`)."""
    a = (6.0 / (t.size(-2) + t.size(-1))) ** 0.5
    return nn.init.uniform_(t, -a, a)


def _check_graph(n: int, src: Tensor, dst: Tensor) -> None:
    if src.shape != dst.shape or src.dim() != 1:
        raise ValueError(f"src and dst must be (E,), got {tuple(src.shape)}, {tuple(dst.shape)}")
    if len(src) and (int(src.min()) < 0 or int(dst.min()) < 0
                     or int(src.max()) >= n or int(dst.max()) >= n):
        raise ValueError(f"edge endpoints outside 0..{n - 1}")


def _check_relations(edge_type: Tensor, src: Tensor, relations: int) -> None:
    if edge_type.shape != src.shape:
        raise ValueError(f"edge_type must be (E,) like src, got {tuple(edge_type.shape)}")
    if len(edge_type) and (int(edge_type.min()) < 0 or int(edge_type.max()) >= relations):
        raise ValueError(f"edge types must lie in 0..{relations - 1} (got "
                         f"{int(edge_type.min())}..{int(edge_type.max())}); transform-1 graphs "
                         "have no edge labels: give the model transform=1")


def _sum_per_relation(
    x: Tensor, src: Tensor, dst: Tensor, edge_type: Tensor, relations: int
) -> tuple[Tensor, Tensor]:
    """Σ_{j -r-> i} x_j for every node i and relation r, and the edge counts.

    Shapes: x (n, C) -> sums (n, R, C), counts (n, R).
    """
    n, c = x.shape
    slot = dst * relations + edge_type  # (E,) row of (i, r) in an (n*R) table
    sums = x.new_zeros(n * relations, c).index_add_(0, slot, x[src])
    counts = x.new_zeros(n * relations).index_add_(0, slot, x.new_ones(len(src)))
    return sums.view(n, relations, c), counts.view(n, relations)


# ---------------------------------------------------------------------- layers
class GCNLayer(nn.Module):
    """Graph convolution (Kipf & Welling) with symmetric normalisation.

    With in-degrees d_i counted over the edge list as given (self-loops
    included, none added)::

        x'_i = Σ_{j -> i} x_j W / sqrt(d_j d_i) + b

    i.e. D^-1/2 A D^-1/2 X W + b. This equals PyG's
    ``GCNConv(add_self_loops=False, normalize=True)``: ``weight`` is its
    ``lin.weight`` transposed. On a directed graph d_j is node j's in-degree,
    as in PyG; a node with no in-edges outputs b.

    Shapes:
        x: (n, in_width), src/dst: (E,) -> (n, out_width)
    """

    def __init__(self, in_width: int, out_width: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(_glorot(torch.empty(in_width, out_width)))
        self.bias = nn.Parameter(torch.zeros(out_width))

    def forward(self, x: Tensor, src: Tensor, dst: Tensor) -> Tensor:
        n = x.shape[0]
        deg = x.new_zeros(n).index_add_(0, dst, x.new_ones(len(dst)))  # (n,) in-degree
        inv = deg.pow(-0.5).masked_fill_(deg == 0, 0.0)
        norm = inv[src] * inv[dst]  # (E,)
        z = x @ self.weight  # (n, out)
        out = torch.zeros_like(z).index_add_(0, dst, z[src] * norm[:, None])
        return out + self.bias


class RGCNLayer(nn.Module):
    """Relational graph convolution (Schlichtkrull et al.), mean per relation::

        x'_i = x_i Θ_root + Σ_r  (1 / |N_r(i)|) Σ_{j ∈ N_r(i)} x_j Θ_r  + b

    where N_r(i) are the in-neighbours of i over edges of relation r (a term is
    0 when N_r(i) is empty). With ``bases`` > 0, Θ_r = Σ_b comp[r, b] V_b (basis
    decomposition). Equals PyG's ``RGCNConv(num_relations=R, num_bases=B or
    None, aggr='mean', root_weight=True, bias=True)`` with the same parameter
    names and shapes: ``weight`` (R or B, in, out), ``comp`` (R, B), ``root``
    (in, out), ``bias`` (out,).

    Shapes:
        x: (n, in_width), src/dst/edge_type: (E,) with edge_type in 0..R-1
        -> (n, out_width)
    """

    def __init__(self, in_width: int, out_width: int, relations: int, bases: int = 0) -> None:
        super().__init__()
        if relations < 1 or bases < 0:
            raise ValueError(f"need relations >= 1 and bases >= 0, got {relations}, {bases}")
        self.relations, self.bases = relations, bases
        self.weight = nn.Parameter(_glorot(torch.empty(bases or relations, in_width, out_width)))
        if bases:
            self.comp = nn.Parameter(_glorot(torch.empty(relations, bases)))
        else:
            self.register_parameter("comp", None)
        self.root = nn.Parameter(_glorot(torch.empty(in_width, out_width)))
        self.bias = nn.Parameter(torch.zeros(out_width))

    def relation_weights(self) -> Tensor:
        """Θ_r for every relation: (R, in, out)."""
        if self.comp is None:
            return self.weight
        b, i, o = self.weight.shape
        return (self.comp @ self.weight.view(b, -1)).view(self.relations, i, o)

    def forward(self, x: Tensor, src: Tensor, dst: Tensor, edge_type: Tensor) -> Tensor:
        _check_relations(edge_type, src, self.relations)
        n, c = x.shape
        sums, counts = _sum_per_relation(x, src, dst, edge_type, self.relations)  # (n, R, C)
        means = sums / counts.clamp_min(1.0)[..., None]
        w = self.relation_weights().reshape(self.relations * c, -1)  # (R*C, out)
        return means.reshape(n, -1) @ w + x @ self.root + self.bias


class GGNNLayer(nn.Module):
    """Gated graph network (Li et al.) with typed edges, T propagation steps::

        h_i^(0)   = x_i || 0                              (zero-padded to `width`)
        m_i^(t+1) = Σ_{j -> i} h_j^(t) W_{t, type(j->i)}
        h_i^(t+1) = GRU(m_i^(t+1), h_i^(t))

    One (width × width) weight per step and edge type, summed messages (no
    normalisation, no message bias), one GRU cell shared by all steps. With a
    single edge type this is exactly PyG's ``GatedGraphConv(width, steps,
    aggr='add')``: ``weight[:, 0]`` is its ``weight`` and ``gru`` its ``rnn``.
    (PyG's layer has no edge types; this typed variant is what the paper's
    GG-NN on labelled edges needs.)

    Shapes:
        x: (n, in_width <= width), src/dst/edge_type: (E,) -> (n, width)
    """

    def __init__(self, width: int, steps: int, relations: int) -> None:
        super().__init__()
        if steps < 1 or relations < 1:
            raise ValueError(f"need steps >= 1 and relations >= 1, got {steps}, {relations}")
        self.width, self.steps, self.relations = width, steps, relations
        bound = 1.0 / width**0.5  # PyG's `inits.uniform(width, weight)`
        self.weight = nn.Parameter(
            nn.init.uniform_(torch.empty(steps, relations, width, width), -bound, bound)
        )
        self.gru = nn.GRUCell(width, width)

    def forward(self, x: Tensor, src: Tensor, dst: Tensor, edge_type: Tensor) -> Tensor:
        _check_relations(edge_type, src, self.relations)
        n, c = x.shape
        if c > self.width:
            raise ValueError(f"input width {c} exceeds the gated layer's width {self.width}")
        h = F.pad(x, (0, self.width - c))  # (n, W)
        for t in range(self.steps):
            sums, _ = _sum_per_relation(h, src, dst, edge_type, self.relations)  # (n, R, W)
            m = sums.reshape(n, -1) @ self.weight[t].reshape(-1, self.width)  # (n, W)
            h = self.gru(m, h)
        return h


# ---------------------------------------------------------------------- models
@dataclass(frozen=True)
class ArchConfig:
    """Size and kind of one of this module's models (`ARCHS`)."""

    arch: str = "gcn"  # registry name, one of ARCHS
    in_features: int = N_FEATURES  # node feature width (graph.FEATURES)
    hidden: int = 64  # width of every hidden layer (decreasing: of the first)
    layers: int = 4  # layers in total, the 1-unit output layer included (ggnn: steps + readout)
    heads: int = 2  # attention heads of the GAT layers (rgcn_gat_*); others ignore it
    alpha: float = 0.2  # LeakyReLU slope of the GAT attention logits (rgcn_gat_*)
    transform: int = 2  # scene-to-graph transform (1: edge types all map to one relation)
    bases: int = 0  # RGCN basis decomposition: number of bases (0 = one weight per relation)
    activation: str = "elu"  # between layers: "elu" or "relu"

    def __post_init__(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"arch must be one of {ARCHS}, got {self.arch!r}")
        if self.transform not in (1, 2):
            raise ValueError(f"transform must be 1 or 2, got {self.transform}")
        if self.layers < 1 or self.hidden < 1 or self.heads < 1 or self.bases < 0:
            raise ValueError(f"invalid size: {self}")
        if self.arch.startswith("rgcn_gat") and self.layers < 2:
            raise ValueError(f"{self.arch} needs layers >= 2 (one RGCN and one GAT at least)")
        if self.arch == "ggnn" and (self.layers < 2 or self.hidden < self.in_features):
            raise ValueError("ggnn needs layers >= 2 (steps + readout) and "
                             f"hidden >= in_features ({self.in_features}), got {self}")
        if self.activation not in _ACT:
            raise ValueError(f"activation must be one of {sorted(_ACT)}")

    @property
    def relations(self) -> int:
        """Edge relations the relational layers distinguish: 8 (`EDGE_TYPES`) or 1."""
        return len(EDGE_TYPES) if self.transform == 2 else 1

    def plan(self) -> list[tuple[str, int, int]]:
        """(kind 'gcn'|'rgcn'|'gat', in_width, out_width) of each layer of a non-ggnn model.

        GAT layers have `heads` heads of out_width // heads units (concatenated,
        so out_width is rounded down to a multiple of heads); the last layer of
        any kind has 1 unit (a GAT one: 1 head).
        """
        n = self.layers
        if self.arch in ("gcn", "rgcn"):
            kinds = [self.arch] * n
        elif self.arch == "rgcn_gat_interleaved":
            kinds = ["rgcn" if k % 2 == 0 else "gat" for k in range(n)]
        else:  # stacked / decreasing: the RGCN layers first
            kinds = ["rgcn"] * (n - n // 2) + ["gat"] * (n // 2)
        out, width = [], self.in_features
        for k, kind in enumerate(kinds):
            if k == n - 1:
                w = 1
            elif self.arch == "rgcn_gat_decreasing":  # hidden, ..., linearly towards 1
                w = max(1, round(self.hidden - (self.hidden - 1) * k / (n - 1)))
            else:
                w = self.hidden
            if kind == "gat" and w > 1:
                w = max(1, w // self.heads) * self.heads
            out.append((kind, width, w))
            width = w
        return out


class _ArchBase(nn.Module):
    """What every model here shares: the config, input standardisation, relations per edge."""

    ARCH = ""  # registry name, set by each model class

    def __init__(self, config: ArchConfig) -> None:
        super().__init__()
        if config.arch != self.ARCH:
            raise ValueError(f"{type(self).__name__} builds {self.ARCH!r}, not {config.arch!r}")
        self.config = config
        self.register_buffer("feat_mean", torch.zeros(config.in_features))
        self.register_buffer("feat_std", torch.ones(config.in_features))

    def normalise(self, x: Tensor) -> Tensor:
        return (x - self.feat_mean) / self.feat_std

    def relation_of(self, src: Tensor, edge_type: Tensor | None) -> Tensor:
        """Relation index per edge: the edge type (transform 2) or 0 (transform 1)."""
        if self.config.transform == 1:
            return torch.zeros_like(src)
        if edge_type is None:
            raise ValueError(f"{self.ARCH} on transform 2 needs edge_type")
        return edge_type


class LayerStack(_ArchBase):
    """GCN / RGCN / GAT layers as `ArchConfig.plan` lists them, ELU between, robot read-out."""

    def __init__(self, config: ArchConfig) -> None:
        super().__init__(config)
        self.kinds: list[str] = []
        layers: list[nn.Module] = []
        for kind, w_in, w_out in config.plan():
            if kind == "gcn":
                layers.append(GCNLayer(w_in, w_out))
            elif kind == "rgcn":
                layers.append(RGCNLayer(w_in, w_out, config.relations, config.bases))
            else:
                heads = config.heads if w_out > 1 else 1
                layers.append(GATLayer(w_in, heads, w_out // heads, config.alpha))
            self.kinds.append(kind)
        self.layers = nn.ModuleList(layers)

    def forward(
        self, x: Tensor, src: Tensor, dst: Tensor, robot: Tensor, edge_type: Tensor | None = None
    ) -> Tensor:
        """Raw compliance at the nodes `robot` of a disjoint union.

        Shapes: x (n, F), src/dst/edge_type (E,), robot (B,) -> (B,).
        """
        _check_graph(x.shape[0], src, dst)
        rel = self.relation_of(src, edge_type) if "rgcn" in self.kinds else None
        act = _ACT[self.config.activation]
        h = self.normalise(x)
        last = len(self.layers) - 1
        for i, (kind, layer) in enumerate(zip(self.kinds, self.layers, strict=True)):
            h = layer(h, src, dst, rel) if kind == "rgcn" else layer(h, src, dst)  # (n, w_out)
            if i < last:
                h = act(h)
        return h[robot, 0]


class GCN(LayerStack):
    """GCN layers (`GCNLayer`); ignores edge types."""

    ARCH = "gcn"


class RGCN(LayerStack):
    """RGCN layers (`RGCNLayer`), one relation per edge type (transform 1: one relation)."""

    ARCH = "rgcn"


class RGCNGATStacked(LayerStack):
    """ceil(L/2) RGCN layers, then floor(L/2) GAT layers, all hidden layers `hidden` wide."""

    ARCH = "rgcn_gat_stacked"


class RGCNGATInterleaved(LayerStack):
    """RGCN and GAT layers alternating (RGCN first), all hidden layers `hidden` wide."""

    ARCH = "rgcn_gat_interleaved"


class RGCNGATDecreasing(LayerStack):
    """As `RGCNGATStacked`, the widths falling linearly from `hidden` towards the 1-unit output."""

    ARCH = "rgcn_gat_decreasing"


class GGNN(_ArchBase):
    """One typed `GGNNLayer` of ``layers - 1`` steps at width ``hidden``, then a
    linear 1-unit readout at the robot node: y = h_robot^(T) · w + b.

    The GRU is the layer's non-linearity; no ELU between steps (as in PyG).
    """

    ARCH = "ggnn"

    def __init__(self, config: ArchConfig) -> None:
        super().__init__(config)
        self.gated = GGNNLayer(config.hidden, config.layers - 1, config.relations)
        self.readout = nn.Linear(config.hidden, 1)

    def forward(
        self, x: Tensor, src: Tensor, dst: Tensor, robot: Tensor, edge_type: Tensor | None = None
    ) -> Tensor:
        """Shapes: x (n, F), src/dst/edge_type (E,), robot (B,) -> (B,)."""
        _check_graph(x.shape[0], src, dst)
        h = self.gated(self.normalise(x), src, dst, self.relation_of(src, edge_type))  # (n, W)
        return self.readout(h[robot])[:, 0]


MODELS: dict[str, type[_ArchBase]] = {
    cls.ARCH: cls
    for cls in (GCN, RGCN, GGNN, RGCNGATStacked, RGCNGATInterleaved, RGCNGATDecreasing)
}
assert tuple(MODELS) == ARCHS
for _name, _cls in MODELS.items():
    register_architecture(_name, ArchConfig, _cls)


def make_config(arch: str, **values: object) -> object:
    """The config of any registered architecture by name ('gat' gives a `model.GATConfig`).

    Fields the architecture's config does not have are dropped (e.g. `bases`
    for 'gat'), so one set of hyper-parameters can be applied to every arch.
    """
    if arch not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {arch!r} (known: {sorted(ARCHITECTURES)})")
    cfg_cls, _ = ARCHITECTURES[arch]
    names = {f.name for f in fields(cfg_cls)}
    kwargs = {k: v for k, v in values.items() if k in names}
    if "arch" in names:
        kwargs["arch"] = arch
    return cfg_cls(**kwargs)
