"""Batched inference: one scene, thousands of candidate robot poses, one pass.

All P graphs of a scene share one topology, so everything structural is
planned once per scene (`ScenePlan`) and the forward pass runs over a
node-major feature tensor (N, P, F) in chunks of poses:

- only the robot node's output is read, so layer L needs the robot alone,
  layer L-1 only its in-neighbours, and so on (receptive-field pruning);
- a node whose only in-edge is its self-loop (walls, people in no
  interaction) has attention weight 1: its output is z_i + b, no softmax;
- the remaining destinations are grouped by in-degree, each group a dense
  (D, k) neighbour table, so attention is a handful of vector ops per group;
- the input standardisation is folded into the first layer's weights, and
  the attention projections a·Wx are folded into the same matmul as Wx.

The result equals the general edge-list forward of `sngnn_ros.model.GAT`
(one graph per pass) to float tolerance; tests check this.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor

from .graph import ROBOT, TYPE_COLUMNS, Topology, build_topology, featurize, featurize_blocks
from .model import ACTIVATIONS, GAT, load_checkpoint
from .resources import default_model_path
from .scene import Scene, poses_array

DEFAULT_CHUNK = 1024


@dataclass(frozen=True)
class _Group:
    """Destinations with the same in-degree k > 1, contiguous in the layer's output."""

    start: int  # first output row
    dst_in: Tensor  # (D,) the destinations as rows of this layer's input
    nbr: Tensor  # (D * k,) neighbour rows of this layer's input, destination-major
    k: int


@dataclass(frozen=True)
class _LayerPlan:
    n_out: int
    self_only_in: Tensor  # (S,) input rows of the output rows 0..S-1 (self-loop only)
    groups: tuple[_Group, ...]


@dataclass(frozen=True)
class ScenePlan:
    """Everything about one scene that does not depend on the robot pose."""

    topology: Topology
    input_nodes: Tensor  # (n0,) nodes whose layer-1 output is computed, in node order
    type_slices: tuple[tuple[int, int, int], ...]  # (node type, first row, end row) of inputs
    layers: tuple[_LayerPlan, ...]
    output_nodes: tuple[tuple[int, ...], ...]  # node of each output row, per layer


@dataclass(frozen=True)
class _FoldedLayer:
    weight: Tensor  # (in, H*C + 2H): [W | W a_src | W a_dst]
    bias: Tensor  # (H*C,)
    heads: int
    units: int
    alpha: float
    # first layer only: per node type, the rows of `weight` of its own columns and
    # the constant (one-hot row + folded standardisation) added to every node of it
    type_weight: dict[int, Tensor] | None = None
    type_const: dict[int, Tensor] | None = None


class ComplianceEstimator:
    """Scores candidate robot poses of a scene with a trained GAT.

    Args:
        model: a trained `GAT` (see `load`).
        chunk: poses per inner pass; bounds memory (about
            chunk × nodes × width × 4 bytes per live tensor).
        threads: torch intra-op threads; None leaves torch's setting.
    """

    def __init__(self, model: GAT, chunk: int = DEFAULT_CHUNK, threads: int | None = None):
        if chunk < 1:
            raise ValueError("chunk must be >= 1")
        self.model = model.eval()
        self.config = model.config
        self.chunk = chunk
        if threads is not None:
            torch.set_num_threads(threads)
        self._layers = self._fold(model)

    @classmethod
    def load(cls, path: str | Path | None = None, **kwargs) -> ComplianceEstimator:
        """Load a checkpoint (default: the model shipped with the package)."""
        model, _ = load_checkpoint(path if path is not None else default_model_path())
        return cls(model, **kwargs)

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _fold(model: GAT) -> tuple[_FoldedLayer, ...]:
        out = []
        with torch.no_grad():
            for i, layer in enumerate(model.layers):
                w = layer.weight.detach().clone()  # (in, H*C)
                h, c = layer.heads, layer.units
                w3 = w.view(-1, h, c)
                w_src = torch.einsum("fhc,hc->fh", w3, layer.att_src)
                w_dst = torch.einsum("fhc,hc->fh", w3, layer.att_dst)
                wcat = torch.cat([w, w_src, w_dst], dim=1)
                tw = tc = None
                if i == 0:  # fold (x - mean) / std and the one-hot columns into per-type terms
                    inv = 1.0 / model.feat_std
                    shift = -(model.feat_mean * inv) @ wcat
                    scaled = wcat * inv[:, None]
                    tw, tc = {}, {}
                    for t, cols in TYPE_COLUMNS.items():
                        tw[t] = scaled[list(cols)].contiguous()
                        tc[t] = (scaled[t] + shift).contiguous()
                out.append(_FoldedLayer(wcat.contiguous(), layer.bias.detach().clone(),
                                        h, c, layer.alpha, tw, tc))
        return tuple(out)

    def plan(self, scene: Scene) -> ScenePlan:
        """Plan the forward pass for `scene` (raises `SceneError` if it is invalid)."""
        topo = build_topology(scene, self.config.transform)
        n_layers = len(self._layers)
        in_nbrs: list[list[int]] = [[] for _ in range(topo.n_nodes)]
        for s, d in zip(topo.src.tolist(), topo.dst.tolist(), strict=True):
            in_nbrs[d].append(s)
        # nodes whose output each layer must produce, from the robot backwards
        needed: list[set[int]] = [{0}]
        for _ in range(n_layers):
            needed.insert(0, {s for d in needed[0] for s in in_nbrs[d]})
        inputs = sorted(needed[0])
        order = list(inputs)  # row order of layer 1's input
        layers, outputs = [], []
        for li in range(1, n_layers + 1):
            rows_in = {node: r for r, node in enumerate(order)}
            dsts = sorted(needed[li])
            self_only = [n for n in dsts if in_nbrs[n] == [n]]
            by_degree: dict[int, list[int]] = {}
            for n in dsts:
                if in_nbrs[n] != [n]:
                    by_degree.setdefault(len(in_nbrs[n]), []).append(n)
            out_order = list(self_only)
            groups = []
            for k, nodes in sorted(by_degree.items()):
                groups.append(_Group(
                    start=len(out_order),
                    dst_in=torch.tensor([rows_in[n] for n in nodes]),
                    nbr=torch.tensor([rows_in[s] for n in nodes for s in in_nbrs[n]]),
                    k=k,
                ))
                out_order += nodes
            layers.append(_LayerPlan(
                n_out=len(out_order),
                self_only_in=torch.tensor([rows_in[n] for n in self_only], dtype=torch.long),
                groups=tuple(groups),
            ))
            outputs.append(tuple(out_order))
            order = out_order
        types = topo.node_type[inputs]
        slices = []
        for t in np.unique(types):
            rows = np.flatnonzero(types == t)
            slices.append((int(t), int(rows[0]), int(rows[-1]) + 1))
        return ScenePlan(topo, torch.tensor(inputs), tuple(slices), tuple(layers), tuple(outputs))

    # ----------------------------------------------------------------- forward
    def _first_projection(self, plan: ScenePlan, poses: NDArray[np.float64]) -> Tensor:
        """Layer 1's [Wx | a_src·Wx | a_dst·Wx] for every input node: (n0, P, H*C + 2H)."""
        fl = self._layers[0]
        assert fl.type_weight is not None and fl.type_const is not None
        blocks = featurize_blocks(plan.topology, poses)
        inputs = plan.input_nodes.numpy()
        first = {t: int(np.flatnonzero(plan.topology.node_type == t)[0]) for t, _, _ in
                 plan.type_slices}
        n_p = poses.shape[0]
        zc = torch.empty((len(inputs), n_p, fl.weight.shape[1]))
        for t, r0, r1 in plan.type_slices:
            const = fl.type_const[t]
            if t == ROBOT:
                zc[r0:r1] = const
                continue
            off = first[t]
            feats = blocks[t][inputs[r0:r1] - off].astype(np.float32)  # (n_t, P, k_t)
            x = torch.from_numpy(feats.reshape(-1, feats.shape[-1]))
            torch.addmm(const, x, fl.type_weight[t], out=zc[r0:r1].view(-1, zc.shape[-1]))
        return zc

    def _forward(self, plan: ScenePlan, poses: NDArray[np.float64]) -> Tensor:
        """Raw robot output (P,) for poses (P, 3)."""
        zc = self._first_projection(plan, poses)
        n_p = poses.shape[0]
        h = zc  # replaced by each layer's output
        last = len(self._layers) - 1
        act = ACTIVATIONS[self.config.activation]
        for li, (fl, lp) in enumerate(zip(self._layers, plan.layers, strict=True)):
            hc = fl.heads * fl.units
            if li > 0:
                n_in = h.shape[0]
                zc = (h.view(n_in * n_p, -1) @ fl.weight).view(n_in, n_p, -1)
            z = zc[..., :hc]
            a_src = zc[..., hc : hc + fl.heads]
            a_dst = zc[..., hc + fl.heads :]
            out = torch.empty((lp.n_out, n_p, hc))
            n_self = len(lp.self_only_in)
            if n_self:
                torch.index_select(z, 0, lp.self_only_in, out=out[:n_self])
            for g in lp.groups:
                d = len(g.dst_in)
                # attention logits over each destination's k in-neighbours: (D, k, P, H)
                e = a_src.index_select(0, g.nbr).view(d, g.k, n_p, fl.heads)
                e = e + a_dst.index_select(0, g.dst_in).unsqueeze(1)
                att = torch.softmax(F.leaky_relu_(e, fl.alpha), dim=1).unsqueeze(-1)
                zz = z.index_select(0, g.nbr).view(d, g.k, n_p, fl.heads, fl.units)
                agg = out[g.start : g.start + d].view(d, n_p, fl.heads, fl.units)
                torch.sum(zz.mul_(att), dim=1, out=agg)
            out += fl.bias
            h = act(out) if li < last else out
        return h[0, :, 0]

    def score_plan(self, plan: ScenePlan, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Compliance (0..1) at each pose (P, 3) of a planned scene: (P,) float32."""
        poses = poses_array(poses) if len(poses) else np.zeros((0, 3))
        n_p = poses.shape[0]
        result = np.empty(n_p, dtype=np.float32)
        with torch.inference_mode():
            for start in range(0, n_p, self.chunk):
                sl = slice(start, min(start + self.chunk, n_p))
                y = self._forward(plan, poses[sl])
                result[sl] = y.clamp_(0.0, 1.0).numpy()
        return result

    def score(self, scene: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Compliance (0..1) of `scene` at each robot pose (P, 3) [m, m, rad]."""
        return self.score_plan(self.plan(scene), poses)

    def score_reference(self, scene: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """The same scores, one graph per forward pass through the general edge-list GAT.

        This is how a per-pose API would do it; kept as the reference that the
        batched path is tested and benchmarked against.
        """
        poses = poses_array(poses)
        topo = build_topology(scene, self.config.transform)
        src = torch.from_numpy(topo.src)
        dst = torch.from_numpy(topo.dst)
        robot = torch.zeros(1, dtype=torch.long)
        out = np.empty(len(poses), dtype=np.float32)
        with torch.inference_mode():
            for i, pose in enumerate(poses):
                x = torch.from_numpy(featurize(topo, pose[None])[:, 0, :])
                out[i] = float(self.model(x, src, dst, robot).clamp(0.0, 1.0))
        return out
