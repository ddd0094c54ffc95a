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

from .graph import Topology, build_topology, featurize
from .model import GAT, load_checkpoint
from .resources import default_model_path
from .scene import Scene, poses_array

DEFAULT_CHUNK = 1024


@dataclass(frozen=True)
class _Group:
    dst: Tensor  # (D,) destination rows in this layer's output
    dst_in: Tensor  # (D,) the same nodes as rows of this layer's input
    nbr: Tensor  # (D, k) neighbour rows of this layer's input


@dataclass(frozen=True)
class _LayerPlan:
    n_out: int
    self_only_out: Tensor  # (S,) output rows whose only in-edge is the self-loop
    self_only_in: Tensor  # (S,) the same nodes as input rows
    groups: tuple[_Group, ...]


@dataclass(frozen=True)
class ScenePlan:
    """Everything about one scene that does not depend on the robot pose."""

    topology: Topology
    input_nodes: Tensor  # (n0,) nodes whose features layer 1 reads
    layers: tuple[_LayerPlan, ...]


@dataclass(frozen=True)
class _FoldedLayer:
    weight: Tensor  # (in, H*C + 2H): [W | W a_src | W a_dst]
    shift: Tensor  # (H*C + 2H,) constant added after the matmul (folded standardisation)
    bias: Tensor  # (H*C,)
    heads: int
    units: int
    alpha: float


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
                shift = torch.zeros(wcat.shape[1])
                if i == 0:  # fold (x - mean) / std into the first layer
                    inv = 1.0 / model.feat_std
                    shift = -(model.feat_mean * inv) @ wcat
                    wcat = wcat * inv[:, None]
                out.append(_FoldedLayer(wcat.contiguous(), shift, layer.bias.detach().clone(),
                                        h, c, layer.alpha))
        return tuple(out)

    def plan(self, scene: Scene) -> ScenePlan:
        """Plan the forward pass for `scene` (raises `SceneError` if it is invalid)."""
        topo = build_topology(scene, self.config.transform)
        n_layers = len(self._layers)
        in_nbrs: list[list[int]] = [[] for _ in range(topo.n_nodes)]
        for s, d in zip(topo.src.tolist(), topo.dst.tolist()):
            in_nbrs[d].append(s)
        needed = [[0]]
        for _ in range(n_layers):
            prev = sorted({s for d in needed[0] for s in in_nbrs[d]})
            needed.insert(0, prev)
        layers = []
        for li in range(1, n_layers + 1):
            rows_in = {node: r for r, node in enumerate(needed[li - 1])}
            outs = needed[li]
            self_only = [r for r, node in enumerate(outs) if in_nbrs[node] == [node]]
            by_degree: dict[int, list[int]] = {}
            for r, node in enumerate(outs):
                if in_nbrs[node] != [node]:
                    by_degree.setdefault(len(in_nbrs[node]), []).append(r)
            groups = []
            for rows in by_degree.values():
                groups.append(_Group(
                    dst=torch.tensor(rows),
                    dst_in=torch.tensor([rows_in[outs[r]] for r in rows]),
                    nbr=torch.tensor([[rows_in[s] for s in in_nbrs[outs[r]]] for r in rows]),
                ))
            layers.append(_LayerPlan(
                n_out=len(outs),
                self_only_out=torch.tensor(self_only, dtype=torch.long),
                self_only_in=torch.tensor([rows_in[outs[r]] for r in self_only], dtype=torch.long),
                groups=tuple(groups),
            ))
        return ScenePlan(topo, torch.tensor(needed[0]), tuple(layers))

    # ----------------------------------------------------------------- forward
    def _forward(self, plan: ScenePlan, x: Tensor) -> Tensor:
        """x: (n0, P, F) raw features of plan.input_nodes -> (P,) raw robot output."""
        h = x
        last = len(self._layers) - 1
        for li, (fl, lp) in enumerate(zip(self._layers, plan.layers)):
            n_in, n_p, _ = h.shape
            hc = fl.heads * fl.units
            zc = torch.addmm(fl.shift, h.reshape(n_in * n_p, -1), fl.weight)
            zc = zc.view(n_in, n_p, hc + 2 * fl.heads)
            z = zc[..., :hc]
            a_src = zc[..., hc : hc + fl.heads]
            a_dst = zc[..., hc + fl.heads :]
            out = torch.empty((lp.n_out, n_p, hc))
            if len(lp.self_only_out):
                out[lp.self_only_out] = z[lp.self_only_in]
            for g in lp.groups:
                # attention logits over each destination's k in-neighbours: (D, k, P, H)
                e = a_src[g.nbr] + a_dst[g.dst_in].unsqueeze(1)
                att = torch.softmax(F.leaky_relu(e, fl.alpha), dim=1)
                zz = z[g.nbr].view(*g.nbr.shape, n_p, fl.heads, fl.units)  # (D, k, P, H, C)
                agg = (att.unsqueeze(-1) * zz).sum(1)  # (D, P, H, C)
                out[g.dst] = agg.view(len(g.dst), n_p, hc)
            out += fl.bias
            h = F.elu(out) if li < last else out
        return h[0, :, 0]

    def score_plan(self, plan: ScenePlan, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Compliance (0..1) at each pose (P, 3) of a planned scene: (P,) float32."""
        poses = poses_array(poses) if len(poses) else np.zeros((0, 3))
        n_p = poses.shape[0]
        result = np.empty(n_p, dtype=np.float32)
        nodes = plan.input_nodes.numpy()
        with torch.inference_mode():
            for start in range(0, n_p, self.chunk):
                sl = slice(start, min(start + self.chunk, n_p))
                feats = featurize(plan.topology, poses[sl])[nodes]
                y = self._forward(plan, torch.from_numpy(feats))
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
