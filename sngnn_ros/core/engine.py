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

With the C backend (`sngnn_ros._gat_kernel`, built with the package, see
csrc/gat_kernel.c; its layouts are packed by `sngnn_ros.core.kernel`) a chunk
of poses is one call: features, every layer's matmul, attention, aggregation
and activation, with the GIL released, so the engine's threads run chunks side
by side. Where the extension is not built, each layer is one PyTorch matmul
followed by the attention step as tensor ops (`backend="torch"`), about 4x
slower.

A scene with more people or objects than the model learned from is scored at
each pose with only the nearest ones (`sngnn_ros.core.nearest`): the plan keeps
every row, and per pose the rows of the others are switched off (the C forward
neither computes nor reads them; the torch path gives them attention weight 0).

The result equals the general edge-list forward of `sngnn_ros.core.model.GAT`
(one graph per pass, on `Nearest.sub_scene`) to float tolerance; tests check
this for both backends.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor

from . import kernel as ckernel
from .graph import (
    HUMAN,
    INTERACTION,
    OBJECT,
    ROBOT,
    ROOM,
    TYPE_COLUMNS,
    WALL,
    Topology,
    build_topology,
    featurize,
    featurize_blocks,
)
from .kernel import KernelPlan, KernelWeights
from .model import ACTIVATIONS, GAT, load_checkpoint
from .nearest import Nearest
from .resources import default_model_path
from .scene import Scene, poses_array

try:  # the C forward pass; absent when the package was installed without a C compiler
    from .. import _gat_kernel
except ImportError:  # pragma: no cover - depends on how the package was built
    _gat_kernel = None

DEFAULT_CHUNK = 1024  # most poses per pass
# poses x first-layer rows per pass: keeps a pass's buffers (~3.5 MB) near the cache,
# so a 16-node scene runs 800 poses at a time and a 45-node one about 280
CHUNK_ROWS = 12_800
MIN_CHUNK = 32
MIN_SPLIT = 1024  # fewer pose-rows per worker than this are not worth a thread hand-off
# (64 poses of a 16-row scene, 10 of a 100-person crowd)
BACKENDS = ("auto", "c", "torch")
FEATURIZE_CHUNKS = 8  # chunks featurised together


@dataclass(frozen=True)
class _Group:
    """Destinations with the same in-degree k > 1 (rows of the layer's input and output)."""

    dst: Tensor  # (D,) rows of the destinations
    dst_span: tuple[int, int] | None  # (first, end) when `dst` is a contiguous range
    nbr: Tensor  # (D * k,) rows of their in-neighbours, destination-major
    nbr_span: tuple[int, int] | None  # (first, end) when D == 1 and `nbr` is contiguous
    k: int


@dataclass(frozen=True)
class _LayerPlan:
    n_in: int  # this layer reads rows 0..n_in-1 of the previous output
    n_out: int  # and produces rows 0..n_out-1
    # the torch path's (empty with the C backend, which reads indptr and indices):
    groups: tuple[_Group, ...]  # rows not in a group have only their self-loop
    self_runs: tuple[tuple[int, int], ...]  # those rows, as (first, end) ranges
    # in-neighbour rows of every output row (CSR, int64), sorted
    indptr: Tensor  # (n_out + 1,)
    indices: Tensor  # (indptr[-1],)
    max_degree: int


@dataclass(frozen=True)
class ScenePlan:
    """Everything about one scene that does not depend on the robot pose.

    Rows are the needed nodes ordered by how deep into the network they are
    needed (the robot first), so that every layer reads a prefix of the
    previous layer's rows and writes a shorter prefix.
    """

    topology: Topology
    rows: Tensor  # (n0,) node index of each row
    type_spans: tuple[tuple[int, int, int], ...]  # (node type, first row, end row)
    layers: tuple[_LayerPlan, ...]
    kernel: KernelPlan | None = None  # the C forward's layouts (backend "c")
    # set when each pose sees only its nearest people / objects: the scene (for the
    # architectures without the fast path) and the limits
    scene: Scene | None = None
    nearest: Nearest | None = None


@dataclass(frozen=True)
class _FoldedLayer:
    weight: Tensor  # (in, H*C + 2H): [W | W a_src | W a_dst]
    bias: Tensor  # (H*C + 2H,): [b | 0 | 0] — attention weights sum to 1, so the layer's
    # bias can be added to every z_j before the weighted sum instead of after it
    heads: int
    units: int
    alpha: float
    # first layer only: per node type, the rows of `weight` of its own columns and
    # the constant (one-hot row + folded standardisation) added to every node of it
    type_weight: dict[int, Tensor] | None = None
    type_const: dict[int, Tensor] | None = None
    # the attention vectors (H, C) themselves, for the C forward's logits from z
    att_src: Tensor | None = None
    att_dst: Tensor | None = None


def union_edges(topo: Topology, n_graphs: int) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Edges of `n_graphs` copies of one topology as a disjoint union.

    Returns (robot (B,), src (B*E,), dst (B*E,), edge_type (B*E,)); copy b's
    nodes are b*N .. b*N+N-1, its robot node b*N.
    """
    robot = torch.arange(n_graphs) * topo.n_nodes
    src = (torch.from_numpy(topo.src)[None] + robot[:, None]).reshape(-1)
    dst = (torch.from_numpy(topo.dst)[None] + robot[:, None]).reshape(-1)
    return robot, src, dst, torch.from_numpy(topo.edge_type).repeat(n_graphs)


def union_features(topo: Topology, poses: NDArray[np.float64]) -> Tensor:
    """Node features of the union of `union_edges`, one copy per pose: (P*N, F)."""
    n_p = poses.shape[0]
    return torch.from_numpy(featurize(topo, poses)).transpose(0, 1).reshape(n_p * topo.n_nodes, -1)


def _spatial_order(poses: NDArray[np.float64], cell_m: float = 0.1) -> NDArray[np.int64]:
    """An order of poses (P, 3) along a Z-order curve over `cell_m` cells, so that poses
    consecutive in it are near each other."""
    xy = np.floor((poses[:, :2] - poses[:, :2].min(axis=0)) / cell_m).astype(np.uint32)
    v = np.minimum(xy, np.uint32(0xFFFF))
    for shift, mask in ((8, 0x00FF00FF), (4, 0x0F0F0F0F), (2, 0x33333333), (1, 0x55555555)):
        v = (v | (v << np.uint32(shift))) & np.uint32(mask)  # bits spread to even places
    return np.argsort(v[:, 0] | (v[:, 1] << np.uint32(1)), kind="stable")


def _one_torch_thread_pool(n: int, name: str) -> ThreadPoolExecutor:
    """n threads, each running torch on one thread."""
    return ThreadPoolExecutor(n, thread_name_prefix=name, initializer=torch.set_num_threads,
                              initargs=(1,))


class ComplianceEstimator:
    """Scores candidate robot poses of a scene with a trained GAT.

    Args:
        model: a trained `GAT` (see `load`).
        chunk: the most poses per inner pass; bounds memory (about
            chunk × nodes × width × 4 bytes per live tensor). Scenes with many
            nodes use fewer (`chunk_size`).
        threads: torch intra-op threads; None leaves torch's setting.
        workers: threads that score chunks in parallel (default: one per core,
            at most 4); 1 scores them in the caller's thread.
        backend: how each GAT layer's attention and aggregation run: "c" (the
            fused kernel `sngnn_ros._gat_kernel`), "torch" (tensor ops), or
            "auto" (the kernel when it was built, else torch).
        nearest: how many people and objects the network sees at each pose
            (default SocNav1's most, 20 and 9; `Nearest(0, 0)`: all of them).
    """

    def __init__(self, model: GAT, chunk: int = DEFAULT_CHUNK, threads: int | None = None,
                 workers: int | None = None, backend: str = "auto",
                 nearest: Nearest | None = None):
        if chunk < 1:
            raise ValueError("chunk must be >= 1")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, not {backend!r}")
        if backend == "c" and _gat_kernel is None:
            raise RuntimeError("backend 'c' asked for, but sngnn_ros._gat_kernel was not built "
                               "(install the package with a C compiler present)")
        self.backend = "torch" if backend == "torch" or _gat_kernel is None else "c"
        self._local = threading.local()  # per-thread work buffers of the C path
        self.nearest = Nearest() if nearest is None else nearest
        self.model = model.eval()
        self.config = model.config
        self.chunk = chunk
        if threads is not None:
            torch.set_num_threads(threads)
        self.workers = min(4, os.cpu_count() or 1) if workers is None else workers
        if self.workers < 1:
            raise ValueError("workers must be >= 1")
        self._pool: ThreadPoolExecutor | None = None
        self._solo: ThreadPoolExecutor | None = None
        self._pool_lock = threading.Lock()
        # the shared-topology fast path is specific to the GAT; other architectures
        # run through their own edge-list forward on a disjoint union of the P graphs
        self._layers = self._fold(model) if isinstance(model, GAT) else ()
        self._kweights = (KernelWeights.pack(self._layers, self.config.activation,
                                             _gat_kernel.pad_floats())
                          if self._layers and self.backend == "c" else None)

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
                bias = torch.cat([layer.bias.detach(), torch.zeros(2 * h)])
                tw = tc = None
                if i == 0:  # fold (x - mean) / std and the one-hot columns into per-type terms
                    inv = 1.0 / model.feat_std
                    shift = -(model.feat_mean * inv) @ wcat
                    scaled = wcat * inv[:, None]
                    tw, tc = {}, {}
                    for t, cols in TYPE_COLUMNS.items():
                        tw[t] = scaled[list(cols)].contiguous()
                        tc[t] = (scaled[t] + shift + bias).contiguous()
                out.append(_FoldedLayer(wcat.contiguous(), bias, h, c, layer.alpha, tw, tc,
                                        layer.att_src.detach().clone(),
                                        layer.att_dst.detach().clone()))
        return tuple(out)

    def plan(self, scene: Scene) -> ScenePlan:
        """Plan the forward pass for `scene` (raises `SceneError` if it is invalid)."""
        topo = build_topology(scene, self.config.transform)
        limited = self.nearest.applies(topo.n_humans, topo.ent_xy.shape[0] - topo.n_humans)
        nearest, kept_from = (self.nearest, scene) if limited else (None, None)
        if not self._layers:
            return ScenePlan(topo, torch.arange(topo.n_nodes), (), (), scene=kept_from,
                             nearest=nearest)
        n_layers = len(self._layers)
        in_nbrs: list[list[int]] = [[] for _ in range(topo.n_nodes)]
        for s, d in zip(topo.src.tolist(), topo.dst.tolist(), strict=True):
            in_nbrs[d].append(s)
        # depth[n]: the last layer whose output at node n is read (robot: the last layer)
        depth = {0: n_layers}
        frontier = {0}
        for li in range(n_layers, 0, -1):
            frontier = {s for d in frontier for s in in_nbrs[d]}
            for n in frontier:
                depth.setdefault(n, li - 1)
        # Rows by depth (deepest first). Within a depth, humans and objects come before
        # the room and walls first, so that the robot's in-neighbours (robot, humans,
        # objects, room) and the room's (room, walls) are each one contiguous range.
        type_rank = {ROBOT: 0, HUMAN: 1, OBJECT: 2, ROOM: 3, WALL: 4, INTERACTION: 5}
        rows = sorted(depth, key=lambda n: (-depth[n], type_rank[int(topo.node_type[n])], n))
        row_of = {n: r for r, n in enumerate(rows)}

        def span(idx: list[int]) -> tuple[int, int] | None:
            return (idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[-1] + 1)) else None

        # every row's in-neighbour rows, sorted: layer l's are those of its first n_out rows
        nbr_rows = [sorted(row_of[s] for s in in_nbrs[n]) for n in rows]
        degree = np.array([len(nb) for nb in nbr_rows], dtype=np.int64)
        indptr_all = np.concatenate([[0], np.cumsum(degree)]).astype(np.int64)
        indices_all = np.array([r for nb in nbr_rows for r in nb], dtype=np.int64)
        depth_of_row = np.array([depth[n] for n in rows], dtype=np.int64)
        torch_path = self._kweights is None  # the groups and runs are the torch path's only
        attention: dict[int, tuple[tuple[_Group, ...], tuple[tuple[int, int], ...]]] = {}
        layers = []
        for li in range(1, n_layers + 1):
            n_in = int((depth_of_row >= li - 1).sum())
            n_out = int((depth_of_row >= li).sum())
            if torch_path and n_out not in attention:
                attention[n_out] = self._attention_groups(rows[:n_out], in_nbrs, row_of, span)
            groups, runs = attention.get(n_out, ((), ()))
            layers.append(_LayerPlan(
                n_in, n_out, groups, runs,
                indptr=torch.from_numpy(indptr_all[: n_out + 1]),
                indices=torch.from_numpy(indices_all[: indptr_all[n_out]]),
                max_degree=int(degree[:n_out].max()),
            ))
        types = topo.node_type[rows]
        spans = []
        for t in np.unique(types):
            r = np.flatnonzero(types == t)
            assert r[-1] - r[0] + 1 == len(r), "nodes of one type share a depth"
            spans.append((int(t), int(r[0]), int(r[-1]) + 1))
        kplan = None
        if self._kweights is not None:
            kplan = KernelPlan.build(self._kweights, topo, np.asarray(rows), layers,
                                     None if nearest is None else
                                     (nearest.people, nearest.objects))
        return ScenePlan(topo, torch.tensor(rows), tuple(spans), tuple(layers), kplan,
                         scene=kept_from, nearest=nearest)

    @staticmethod
    def _attention_groups(out_nodes: list[int], in_nbrs: list[list[int]], row_of: dict[int, int],
                          span) -> tuple[tuple[_Group, ...], tuple[tuple[int, int], ...]]:
        """The torch path's destinations grouped by in-degree, and the runs of rows with
        only their self-loop, for output rows `out_nodes` (their nodes, in row order)."""
        by_degree: dict[int, list[int]] = {}
        for n in out_nodes:
            if in_nbrs[n] != [n]:
                by_degree.setdefault(len(in_nbrs[n]), []).append(n)
        groups = []
        for k, nodes in sorted(by_degree.items()):
            dst = [row_of[n] for n in nodes]
            nbr = [row_of[s] for n in nodes for s in in_nbrs[n]]
            if len(nodes) == 1:
                nbr.sort()  # attention is order-free; sorted rows are often one range
            groups.append(_Group(
                dst=torch.tensor(dst), dst_span=span(dst), nbr=torch.tensor(nbr),
                nbr_span=span(nbr) if len(nodes) == 1 else None, k=k,
            ))
        in_group = {row_of[n] for nodes in by_degree.values() for n in nodes}
        runs: list[tuple[int, int]] = []
        for r in range(len(out_nodes)):
            if r in in_group:
                continue
            if runs and runs[-1][1] == r:
                runs[-1] = (runs[-1][0], r + 1)
            else:
                runs.append((r, r + 1))
        return tuple(groups), tuple(runs)

    # ----------------------------------------------------------------- forward
    def _first_projection(self, plan: ScenePlan, poses: NDArray[np.float64],
                          blocks: dict[int, NDArray[np.float64]] | None = None) -> Tensor:
        """Layer 1's [Wx | a_src·Wx | a_dst·Wx] for every row: (n0, P, H*C + 2H).

        `blocks`: `featurize_blocks` of these poses, if already computed.
        """
        fl = self._layers[0]
        assert fl.type_weight is not None and fl.type_const is not None
        if blocks is None:
            blocks = featurize_blocks(plan.topology, poses)
        rows = plan.rows.numpy()
        node_type = plan.topology.node_type
        n_p = poses.shape[0]
        zc = torch.empty((len(rows), n_p, fl.weight.shape[1]))
        for t, r0, r1 in plan.type_spans:
            const = fl.type_const[t]
            if t == ROBOT:
                zc[r0:r1] = const
                continue
            first_node = int(np.flatnonzero(node_type == t)[0])
            feats = blocks[t][rows[r0:r1] - first_node].astype(np.float32)  # (n_t, P, k_t)
            x = torch.from_numpy(feats.reshape(-1, feats.shape[-1]))
            torch.addmm(const, x, fl.type_weight[t], out=zc[r0:r1].view(-1, zc.shape[-1]))
        return zc

    def _forward_union(self, plan: ScenePlan, poses: NDArray[np.float64]) -> Tensor:
        """Any architecture: its edge-list forward over the disjoint union of P graphs
        (with the nearest entities only: one union per set of entities kept)."""
        if plan.nearest is not None:
            assert plan.scene is not None
            topo = plan.topology
            keep = plan.nearest.keep(topo.ent_xy, topo.n_humans, poses)
            out = torch.empty(poses.shape[0])
            kinds, which = np.unique(keep.T, axis=0, return_inverse=True)
            for i in range(len(kinds)):
                idx = np.flatnonzero(which.ravel() == i)
                sub = plan.nearest.sub_scene(plan.scene, poses[idx[0]])
                out[idx] = self._forward_union(
                    ScenePlan(build_topology(sub, self.config.transform), torch.empty(0), (), ()),
                    poses[idx])
            return out
        robot, src, dst, etype = union_edges(plan.topology, poses.shape[0])
        return self.model(union_features(plan.topology, poses), src, dst, robot, etype)

    def _workspace(self, n: int) -> NDArray[np.float32]:
        """This thread's work buffer for the C forward, at least n floats.

        Reused from chunk to chunk: a fresh multi-megabyte buffer per call costs
        page faults that are a sizeable part of a chunk's time.
        """
        ws = getattr(self._local, "ws", None)
        if ws is None or ws.size < n:
            ws = ckernel.aligned_empty(n)
            self._local.ws = ws
        return ws

    def _forward(self, plan: ScenePlan, poses: NDArray[np.float64],
                 blocks: dict[int, NDArray[np.float64]] | None = None,
                 ) -> Tensor | NDArray[np.float32]:
        """Raw robot output (P,) for poses (P, 3); with the C backend a NumPy array (no
        torch on that path at all)."""
        if not self._layers:
            return self._forward_union(plan, poses)
        if plan.kernel is not None:  # the C backend: features and every layer in one call
            out = np.empty(poses.shape[0], dtype=np.float32)
            ckernel.forward(_gat_kernel, self._kweights, plan.kernel, poses, out,
                            self._workspace(plan.kernel.workspace))
            return out
        on = None
        if plan.nearest is not None:  # the room counts only the present people kept
            blocks = dict(featurize_blocks(plan.topology, poses) if blocks is None else blocks)
            blocks[ROOM], on_rows = plan.nearest.switches(plan.topology, plan.rows.numpy(), poses)
            on = torch.from_numpy(on_rows)
        zc = self._first_projection(plan, poses, blocks)
        n_p = poses.shape[0]
        h = zc  # each layer's output, rows 0..n_out-1
        last = len(self._layers) - 1
        act = ACTIVATIONS[self.config.activation]
        for li, (fl, lp) in enumerate(zip(self._layers, plan.layers, strict=True)):
            hc, nh = fl.heads * fl.units, fl.heads
            if li > 0:
                x = h[: lp.n_in].view(lp.n_in * n_p, -1)
                zc = torch.addmm(fl.bias, x, fl.weight).view(lp.n_in, n_p, -1)
            # z (+ bias), a_src, a_dst: strided views of one buffer, (n_in, P, H*C), (n_in, P, H)
            z, a_src, a_dst = zc[..., :hc], zc[..., hc : hc + nh], zc[..., hc + nh :]
            # rows with only a self-loop (attention weight 1) output z itself; the output
            # is made contiguous for the next matmul
            h = z[: lp.n_out].contiguous()
            if li < last:
                for r0, r1 in lp.self_runs:
                    act(h[r0:r1])
            for g in lp.groups:
                d = len(g.dst)
                if g.nbr_span is not None:  # one destination over a range of rows: no gather
                    e = a_src[g.nbr_span[0] : g.nbr_span[1]].unsqueeze(0)
                else:
                    e = a_src.index_select(0, g.nbr).view(d, g.k, n_p, nh)
                if g.dst_span is not None:
                    e_dst = a_dst[g.dst_span[0] : g.dst_span[1]]
                else:
                    e_dst = a_dst.index_select(0, g.dst)
                # attention logits over each destination's k in-neighbours: (D, k, P, H)
                e = F.leaky_relu_(e + e_dst.unsqueeze(1), fl.alpha)
                if on is not None:  # in-neighbours switched off at a pose weigh nothing
                    nbr_on = (on[g.nbr_span[0] : g.nbr_span[1]].unsqueeze(0)
                              if g.nbr_span is not None else on[g.nbr].view(d, g.k, n_p))
                    e = e.masked_fill(~nbr_on.unsqueeze(-1), -torch.inf)
                    att = torch.nan_to_num_(torch.softmax(e, dim=1), nan=0.0).unsqueeze(-1)
                else:
                    att = torch.softmax(e, dim=1).unsqueeze(-1)
                # Σ_j α_ij z_j as k fused multiply-adds over (D, P, H, C) slices
                agg = torch.empty((d, n_p, nh, fl.units))
                for j in range(g.k):
                    if g.nbr_span is not None:
                        zj = z[g.nbr_span[0] + j].view(1, n_p, nh, fl.units)
                    else:
                        zj = z.index_select(0, g.nbr[j :: g.k]).view(d, n_p, nh, fl.units)
                    if j == 0:
                        torch.mul(zj, att[:, 0], out=agg)
                    else:
                        agg.addcmul_(zj, att[:, j])
                agg = agg.view(d, n_p, hc)  # (D, P, H*C)
                if li < last:
                    act(agg)
                if g.dst_span is not None:
                    h[g.dst_span[0] : g.dst_span[1]] = agg
                else:
                    h.index_copy_(0, g.dst, agg)
        return h[0, :, 0]

    def _executor(self, solo: bool = False) -> ThreadPoolExecutor:
        """The pool of `workers` threads for split passes, or (`solo`) the one thread
        for passes of one chunk; every thread of both runs torch on one thread."""
        with self._pool_lock:
            if solo:
                self._solo = self._solo or _one_torch_thread_pool(1, "sngnn-engine-solo")
                return self._solo
            self._pool = self._pool or _one_torch_thread_pool(self.workers, "sngnn-engine")
            return self._pool

    def chunk_size(self, plan: ScenePlan, n_poses: int) -> int:
        """Poses per pass for this scene: at most `chunk`, fewer for scenes with many
        nodes (CHUNK_ROWS), and evened out so every worker gets as many passes."""
        rows = plan.layers[0].n_in if plan.layers else plan.topology.n_nodes
        if plan.kernel is not None:  # the rows a pose computes, without those switched off
            rows = plan.kernel.rows_on
        size = min(self.chunk, max(MIN_CHUNK, CHUNK_ROWS // rows))  # chunk >= 1
        n_chunks = -(-n_poses // size)
        if self.workers > 1 and (n_chunks > 1 or n_poses * rows >= self.workers * MIN_SPLIT):
            # a pass that fits one chunk is still split when each worker gets MIN_SPLIT
            # pose-rows: the adaptive evaluation's refinement passes are a few hundred poses
            n_chunks = -(-n_chunks // self.workers) * self.workers
        return max(1, -(-n_poses // max(1, n_chunks)))

    def _score_range(self, plan: ScenePlan, poses: NDArray[np.float64], result: NDArray,
                     b0: int, b1: int, chunk: int) -> None:
        """Score poses[b0:b1] into result[b0:b1], chunk by chunk (the torch path
        featurises the whole range in one NumPy pass; the C forward does its own)."""
        if plan.kernel is not None:  # NumPy in and out: no torch call per chunk
            for start in range(b0, b1, chunk):
                sl = slice(start, min(start + chunk, b1))
                np.clip(self._forward(plan, poses[sl]), 0.0, 1.0, out=result[sl])
            return
        with torch.inference_mode():
            feats = (featurize_blocks(plan.topology, poses[b0:b1])
                     if self._layers and plan.kernel is None else None)
            for start in range(b0, b1, chunk):
                sl = slice(start, min(start + chunk, b1))
                blocks = None if feats is None else {
                    t: f[:, sl.start - b0 : sl.stop - b0] for t, f in feats.items()}
                y = self._forward(plan, poses[sl], blocks)
                result[sl] = y.clamp_(0.0, 1.0).numpy()

    def score_plan(self, plan: ScenePlan, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Compliance (0..1) at each pose (P, 3) of a planned scene: (P,) float32.

        With the C backend each chunk is one call of the C forward, which holds
        no torch threads and releases the GIL throughout: the calling thread
        and `workers` - 1 pool threads take chunks from one queue until it is
        empty (`_score_shared`).

        With the torch backend and `workers` > 1, chunks run on a pool of threads
        with one torch thread each (on 2 cores this beats torch's own two-thread
        ops: the tensors of a chunk are too small for intra-op threading to pay
        off). A pass of one chunk runs on one more such thread, never in the
        caller's: there torch's intra-op threads wait for a core that another
        process holds, which on a loaded 2-core machine made maps of many small
        refinement passes about twice as slow at the 95th percentile
        (`tools/soak_scene_maps.py --hog 1`, docs/node.md).
        """
        poses = poses_array(poses) if len(poses) else np.zeros((0, 3))
        if plan.nearest is not None and plan.kernel is not None and len(poses) > 1:
            # neighbouring poses share most of their nearest entities: scored side by
            # side, a block's rows are switched on for long runs of poses
            order = _spatial_order(poses)
            result = np.empty(len(poses), dtype=np.float32)
            result[order] = self._score_ordered(plan, poses[order])
            return result
        return self._score_ordered(plan, poses)

    def _score_ordered(self, plan: ScenePlan, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        n_p = poses.shape[0]
        result = np.empty(n_p, dtype=np.float32)
        chunk = self.chunk_size(plan, n_p)
        if plan.kernel is not None:
            self._score_shared(plan, poses, result, chunk)
        elif self.workers > 1 and n_p > chunk:
            starts = range(0, n_p, chunk)
            jobs = [self._executor().submit(self._score_range, plan, poses, result, s,
                                            min(s + chunk, n_p), chunk) for s in starts]
            for job in jobs:
                job.result()
        elif self.workers > 1 and n_p:
            self._executor(solo=True).submit(self._score_range, plan, poses, result, 0, n_p,
                                             chunk).result()
        else:
            block = chunk * FEATURIZE_CHUNKS  # several chunks per NumPy call
            for b0 in range(0, n_p, block):
                self._score_range(plan, poses, result, b0, min(b0 + block, n_p), chunk)
        return result

    def _score_shared(self, plan: ScenePlan, poses: NDArray[np.float64], result: NDArray,
                      chunk: int) -> None:
        """The C backend's passes: the caller and up to `workers` - 1 pool threads score
        chunks taken from one queue until none is left.

        The caller works instead of waiting, so a pass of one chunk (the robot's
        own pose, a service request, most refinement passes of a small map) is
        no thread hand-off at all, and a pool thread whose core was idle
        (waking one can take a millisecond on a virtual machine) leaves its
        share to the caller instead of holding up the pass: once the queue is
        empty, a helper that has not started yet is cancelled, not waited for
        (only one scoring a chunk is).
        """
        n_p = poses.shape[0]
        starts = iter(range(0, n_p, chunk))  # next() on it is atomic under the GIL

        def drain() -> None:
            for s in starts:
                self._score_range(plan, poses, result, s, min(s + chunk, n_p), chunk)

        n_helpers = min(self.workers, -(-n_p // chunk) if n_p else 0) - 1
        helpers = [self._executor().submit(drain) for _ in range(max(0, n_helpers))]
        try:
            drain()
        finally:
            for h in helpers:
                if not h.cancel():  # it started: it may be scoring a chunk
                    h.result()

    def score(self, scene: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Compliance (0..1) of `scene` at each robot pose (P, 3) [m, m, rad]."""
        return self.score_plan(self.plan(scene), poses)

    def score_reference(self, scene: Scene, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """The same scores, one graph per forward pass through the general edge-list GAT.

        This is how a per-pose API would do it; kept as the reference that the
        batched path is tested and benchmarked against.
        """
        poses = poses_array(poses)
        robot = torch.zeros(1, dtype=torch.long)
        out = np.empty(len(poses), dtype=np.float32)
        limited = self.nearest.applies(len(scene.humans), len(scene.objects))
        topo = build_topology(scene, self.config.transform)
        with torch.inference_mode():
            for i, pose in enumerate(poses):
                if limited:  # this pose's own graph: its nearest entities
                    topo = build_topology(self.nearest.sub_scene(scene, pose),
                                          self.config.transform)
                x = torch.from_numpy(featurize(topo, pose[None])[:, 0, :])
                out[i] = float(self.model(x, torch.from_numpy(topo.src),
                                          torch.from_numpy(topo.dst), robot,
                                          torch.from_numpy(topo.edge_type)).clamp(0.0, 1.0))
        return out
