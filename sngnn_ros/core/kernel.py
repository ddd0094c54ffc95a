"""The layouts that the C forward pass (`sngnn_ros._gat_kernel.forward`) reads.

`ComplianceEstimator` with the C backend runs a chunk of poses through the
whole network in one call of the extension: the features, every layer's
projection, attention and aggregation, with the GIL released for all of it.
This module packs what that call reads:

- `KernelWeights`, once per model: every layer's folded projection (its H*C
  columns, without the attention logits), zero-padded to whole vectors (`zpad`
  columns; the widest vector this CPU's builds use, `pad_floats`), and its
  attention vectors, in one float32 pool;
- `KernelPlan`, once per scene plan: the kind and geometry of each first-layer
  row (robot, entity, wall / interaction, room), the people's positions for the
  room's closest-person feature, each layer's in-neighbour lists, a table
  of sizes and offsets per layer and, for a scene scored with only the
  entities nearest each pose (`sngnn_ros.core.nearest`), the rows that take
  part in that choice (`selection`).

The layouts themselves are documented beside `forward()` in csrc/gat_forward.h.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .graph import HUMAN, INTERACTION, OBJECT, ROBOT, ROOM, WALL, Topology
from .nearest import entity_rows

ROW_CONST, ROW_ENTITY, ROW_POINT_ANGLE, ROW_ROOM = range(4)
LAYER_META = 17  # int64s per layer in KernelPlan.meta
BLOCK = 32  # the kernel's attention block of poses (csrc/gat_kernel.c)
ROW_POSES = 2048  # first-layer rows x poses per block: one block's buffers stay in L2
_ACT = {"elu": 1, "relu": 2}
_ROW_KIND = {ROBOT: ROW_CONST, HUMAN: ROW_ENTITY, OBJECT: ROW_ENTITY, WALL: ROW_POINT_ANGLE,
             INTERACTION: ROW_POINT_ANGLE, ROOM: ROW_ROOM}


def _pad(n: int, lanes: int) -> int:
    return -(-n // lanes) * lanes


ALIGN = 64  # bytes: a cache line, and whole AVX-512 vectors


def aligned_empty(n: int) -> NDArray[np.float32]:
    """An uninitialised float32 array of n whose first element starts a cache line.

    The kernel's rows are whole vectors (of 16, 8 or 4 floats, at offsets that are
    multiples of their size), so from such a base no vector
    load or store straddles two cache lines. numpy's buffers are only 16-byte
    aligned: the same map took up to 1.4x as long, depending on where the
    workspace and the weights happened to lie (docs/speed.md, "Buffers aligned to
    cache lines").
    """
    raw = np.empty(n + ALIGN // 4, dtype=np.float32)
    skip = (-raw.ctypes.data % ALIGN) // 4
    return raw[skip : skip + n]


@dataclass(frozen=True)
class KernelWeights:
    """A model's folded layers, padded and pooled for the C forward."""

    pool: NDArray[np.float32]  # every weight and bias
    zpad: tuple[int, ...]  # padded projection width of each layer (its z, H*C columns)
    heads: tuple[int, ...]
    units: tuple[int, ...]
    acts: tuple[int, ...]  # the kernel's activation code per layer (0 on the last)
    alphas: NDArray[np.float32]  # LeakyReLU slope of each layer's attention
    weight_offset: tuple[int, ...]  # layers 2..L: offset of the (k_in x zpad) weight
    bias_offset: tuple[int, ...]  # and of its (zpad,) bias; 0 for layer 1
    type_offsets: dict[int, tuple[int, int]]  # layer 1: node type -> (weight, constant)
    att_offset: tuple[int, ...]  # each layer's attention vectors (csrc/gat_forward.h, logits)
    # for a layer run in h-space (gat_forward.h, hspace_layer; layers 2..L, else 0): a
    # head's projection width (units padded), the offsets of the heads' (k_in x upad)
    # weights, of their (upad,) biases and of the folded logit columns (2H x k_in)
    upad: tuple[int, ...] = ()
    head_weight_offset: tuple[int, ...] = ()
    head_bias_offset: tuple[int, ...] = ()
    logit_offset: tuple[int, ...] = ()
    # forward()'s arguments from these arrays, taken once (each `.ctypes` costs a
    # microsecond or two, a dozen of them a sizeable part of a small pass)
    args: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", (self.alphas.ctypes.data, self.pool.ctypes.data,
                                          self.max_zpad, self.max_hc))

    def hspace_stride(self, layer: int) -> int:
        """Floats between zc's rows when `layer` runs in h-space (csrc/gat_kernel.c)."""
        h, c, zp, up = self.heads[layer], self.units[layer], self.zpad[layer], self.upad[layer]
        return max(zp, _pad((h - 1) * c + up, 8))

    @property
    def max_zpad(self) -> int:
        """The widest row of zc: a padded projection, or an h-space layer's."""
        return max(list(self.zpad) + [self.hspace_stride(i) for i in range(1, len(self.zpad))])

    @property
    def max_hc(self) -> int:
        """The widest layer output (heads x units)."""
        return max(h * u for h, u in zip(self.heads, self.units, strict=True))

    @classmethod
    def pack(cls, layers: Sequence, activation: str, lanes: int) -> KernelWeights:
        """From the engine's folded layers (`ComplianceEstimator._fold`), each layer's
        z columns padded to whole vectors of `lanes` floats (the kernel's `pad_floats()`:
        8 on an AVX2 CPU, 16 with AVX-512), and its attention vectors: the kernel
        computes the logits from z (a hidden layer's 48 columns, where its 52 with the
        logits were computed as 56 or 64)."""
        parts: list[NDArray[np.float32]] = []
        size = 0

        def put(a: NDArray[np.float32]) -> int:
            nonlocal size
            parts.append(a.ravel())
            size += a.size
            return size - a.size

        zpad, w_off, b_off, att_off = [], [], [], []
        upad, hw_off, hb_off, lo_off = [], [], [], []
        type_offsets: dict[int, tuple[int, int]] = {}
        for i, fl in enumerate(layers):
            h, c = fl.heads, fl.units
            c8 = _pad(c, 8)
            # logits() reads C8 columns from each head's start: the last head's too
            zp = _pad(max(h * c, (h - 1) * c + c8), lanes)
            zpad.append(zp)

            def padded(m: NDArray[np.float32], zp: int = zp,
                       hc: int = h * c) -> NDArray[np.float32]:
                out = np.zeros(m.shape[:-1] + (zp,), dtype=np.float32)
                out[..., :hc] = m[..., :hc]
                return out

            if i == 0:
                for t in fl.type_weight:
                    type_offsets[t] = (put(padded(fl.type_weight[t].numpy())),
                                       put(padded(fl.type_const[t].numpy())))
                w_off.append(0)
                b_off.append(0)
            else:
                w_off.append(put(padded(fl.weight.numpy())))
                b_off.append(put(padded(fl.bias.numpy())))
            if i == 0:
                upad.append(0)
                hw_off.append(0)
                hb_off.append(0)
                lo_off.append(0)
            else:  # for h-space: each head's own columns, and the folded logit columns
                up = _pad(c, lanes)
                upad.append(up)
                wz, bz = fl.weight.numpy(), fl.bias.numpy()
                hw = np.zeros((h, wz.shape[0], up), dtype=np.float32)
                hb = np.zeros((h, up), dtype=np.float32)
                for k in range(h):
                    hw[k, :, :c] = wz[:, k * c : (k + 1) * c]
                    hb[k, :c] = bz[k * c : (k + 1) * c]
                hw_off.append(put(hw))
                hb_off.append(put(hb))
                lo_off.append(put(np.ascontiguousarray(wz[:, h * c : h * c + 2 * h].T)))
            att = np.zeros((2 * h, c8), dtype=np.float32)  # a_src of each head, then a_dst
            att[:h, :c] = fl.att_src.numpy()
            att[h:, :c] = fl.att_dst.numpy()
            b = fl.bias.numpy()[: h * c].astype(np.float64).reshape(h, c)
            ab = np.concatenate([(b * fl.att_src.numpy()).sum(1), (b * fl.att_dst.numpy()).sum(1)])
            att_off.append(put(np.concatenate([att.ravel(), ab.astype(np.float32)])))
        last = len(layers) - 1
        pool = aligned_empty(size)
        if parts:
            np.concatenate(parts, out=pool, casting="same_kind")
        return cls(
            pool=pool,
            zpad=tuple(zpad), heads=tuple(fl.heads for fl in layers),
            units=tuple(fl.units for fl in layers),
            acts=tuple(0 if i == last else _ACT[activation] for i in range(len(layers))),
            alphas=np.array([fl.alpha for fl in layers], dtype=np.float32),
            weight_offset=tuple(w_off), bias_offset=tuple(b_off), type_offsets=type_offsets,
            att_offset=tuple(att_off), upad=tuple(upad), head_weight_offset=tuple(hw_off),
            head_bias_offset=tuple(hb_off), logit_offset=tuple(lo_off),
        )


@dataclass(frozen=True)
class KernelPlan:
    """One scene's rows, geometry and graph for the C forward."""

    meta: NDArray[np.int64]  # (L, LAYER_META)
    graph: NDArray[np.int64]  # every layer's indptr and indices
    rmeta: NDArray[np.int64]  # (n0, 3): kind, weight offset, constant offset
    geom: NDArray[np.float64]  # (n0, 4): x, y, sin, cos of the row's angle
    humans: NDArray[np.float64]  # (H, 2)
    block: int  # poses per block
    workspace: int  # floats of work buffer a call needs
    sel: NDArray[np.int64] | None = None  # `selection`, or None: every row at every pose
    rows_on: int = 0  # first-layer rows a pose computes (all but those switched off)
    args: tuple[int, ...] = field(init=False, repr=False, compare=False)  # see KernelWeights

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", (
            len(self.meta), self.meta.ctypes.data, self.graph.ctypes.data,
            self.rmeta.ctypes.data, self.geom.ctypes.data, self.humans.ctypes.data,
            len(self.humans), self.block, 0 if self.sel is None else self.sel.ctypes.data))

    @classmethod
    def build(cls, weights: KernelWeights, topo: Topology, rows: NDArray[np.int64],
              layers: Sequence, nearest: tuple[int, int] | None = None) -> KernelPlan:
        """From a scene's topology, its row order and the engine's `_LayerPlan`s;
        `nearest` = (people, objects) when each pose sees only its nearest ones."""
        n0 = len(rows)
        rmeta = np.zeros((n0, 3), dtype=np.int64)
        first_ent, n_e = topo.first_entity, topo.ent_xy.shape[0]
        types = topo.node_type[rows]
        for t in np.unique(types).tolist():
            rmeta[types == t] = (_ROW_KIND[t], *weights.type_offsets[t])
        # every node's point and angle (robot and room: none), then the rows'
        xy = np.zeros((len(topo.node_type), 2), dtype=np.float64)
        ang = np.zeros(len(topo.node_type), dtype=np.float64)
        n_w = len(topo.wall_mid)
        xy[2 : 2 + n_w], ang[2 : 2 + n_w] = topo.wall_mid, topo.wall_dir
        ents = slice(first_ent, first_ent + n_e)
        xy[ents], ang[ents] = topo.ent_xy, topo.ent_yaw
        n_int = len(topo.node_type) - first_ent - n_e  # interaction nodes (transform 1)
        if n_int:
            ends = topo.int_ends[:n_int]
            a, b = topo.ent_xy[ends[:, 0]], topo.ent_xy[ends[:, 1]]
            k = first_ent + n_e + np.arange(n_int)
            xy[k], ang[k] = 0.5 * (a + b), np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])
        has_point = np.isin(types, (HUMAN, OBJECT, WALL, INTERACTION))
        geom = np.zeros((n0, 4), dtype=np.float64)
        rp = rows[has_point]
        geom[has_point] = np.column_stack([xy[rp], np.sin(ang[rp]), np.cos(ang[rp])])
        graph: list[NDArray[np.int64]] = []
        at = 0
        meta = np.zeros((len(layers), LAYER_META), dtype=np.int64)
        for li, lp in enumerate(layers):
            indptr, indices = lp.indptr.numpy(), lp.indices.numpy()
            hs = nearest is None and hspace_pays(weights, li, lp)
            meta[li] = (lp.n_in, lp.n_out, weights.heads[li], weights.units[li],
                        0 if li == 0 else weights.heads[li - 1] * weights.units[li - 1],
                        weights.zpad[li], weights.acts[li], weights.weight_offset[li],
                        weights.bias_offset[li], at, at + len(indptr), lp.max_degree,
                        weights.att_offset[li], *((weights.upad[li],
                        weights.head_weight_offset[li], weights.head_bias_offset[li],
                        weights.logit_offset[li]) if hs else (0, 0, 0, 0)))
            graph += [indptr, indices]
            at += len(indptr) + len(indices)
        n_on = n0  # rows a pose computes: without the entities of others nearer to it
        if nearest is not None:
            n_o = topo.ent_xy.shape[0] - topo.n_humans
            n_on -= sum(max(0, n - k) for n, k in ((topo.n_humans, nearest[0]), (n_o, nearest[1]))
                        if k > 0)
        block = max(16, min(256, ROW_POSES // max(n_on, 1)))
        max_h, max_deg = max(weights.heads), max(lp.max_degree for lp in layers)
        # the layout of forward()'s workspace (csrc/gat_kernel.c checks the size)
        workspace = (n0 * block * (weights.max_zpad + weights.max_hc)
                     + n0 * 2 * max_h * _pad(block, 8)  # the logits
                     + block * max_h * weights.max_hc  # hspace_layer's sums
                     + (max_h * max_deg + 2 + max_h) * BLOCK + max_deg + 4 * block + 1)
        sel = None
        if nearest is not None:
            sel = selection(topo, rows, *nearest)
            n = max(int(sel[2]), int(sel[3]))
            workspace += ((n0 * block + 7) // 8 * 8 + 4 * (n0 * block + n0 + 1) + 8 + 32 * n
                          + 3) // 4 + 1
        return cls(meta=meta, graph=np.concatenate(graph).astype(np.int64), rmeta=rmeta,
                   geom=geom, humans=np.ascontiguousarray(topo.ent_xy[: topo.n_present]),
                   block=block, workspace=workspace, sel=sel, rows_on=n_on)


def hspace_pays(weights: KernelWeights, layer: int, lp) -> bool:
    """Whether `layer` (its `_LayerPlan`) costs less in h-space (csrc/gat_forward.h,
    hspace_layer: each row with attention projects its own weighted sum of the input
    rows, head by head, instead of every input row being projected): multiply-adds of
    the projections, the logits and the sums, against those of projecting every input
    row (its logits from z: 2H units each). The layer before the robot's, whose inputs'
    walls and interactions only the room and the people read, with the shipped model
    and 8-float vectors (16): 0.46 (0.58) of the work in the typical dev scene, 0.66
    (0.83) in the largest; the robot's layer 0.43 (0.30) and 0.29 (0.17)."""
    if layer == 0 or lp.n_out >= lp.n_in:
        return False
    k_in = weights.heads[layer - 1] * weights.units[layer - 1]
    if k_in % 8:  # the logits read the input rows in 8-float pieces
        return False
    h, c = weights.heads[layer], weights.units[layer]
    indptr, indices = lp.indptr.numpy(), lp.indices.numpy()
    deg = np.diff(indptr)
    self_only = (deg == 1) & (indices[indptr[:-1]] == np.arange(lp.n_out))
    z_space = lp.n_in * k_in * weights.zpad[layer] + lp.n_in * 2 * h * c + deg.sum() * h * c
    h_space = (self_only.sum() * k_in * weights.zpad[layer]
               + (~self_only).sum() * h * k_in * weights.upad[layer]
               + (lp.n_in + lp.n_out) * h * k_in + deg[~self_only].sum() * h * k_in)
    return bool(h_space < 0.85 * z_space)


def selection(topo: Topology, rows: NDArray[np.int64], people: int,
              objects: int) -> NDArray[np.int64]:
    """The C forward's `sel` (csrc/gat_kernel.c, select_rows): the numbers kept, then
    the rows of the people (in their order: the present ones first), of the objects,
    and of each interaction with its parties' rows."""
    hr, orow, interactions = entity_rows(topo, rows)
    inter = [r for triple in interactions for r in triple]
    head = [people, objects, len(hr), len(orow), len(interactions)]
    return np.array(head + hr + orow + inter, dtype=np.int64)


def forward(kernel, weights: KernelWeights, kplan: KernelPlan, poses: NDArray[np.float64],
            out: NDArray[np.float32], workspace: NDArray[np.float32]) -> None:
    """The raw robot output of `poses` (P, 3) into `out` (P,), by `kernel.forward`."""
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    n_layers, meta, graph, rmeta, geom, humans, n_h, block, sel = kplan.args
    alphas, pool, max_zpad, max_hc = weights.args
    kernel.forward(poses.ctypes.data, len(poses), out.ctypes.data, n_layers, meta, alphas, pool,
                   graph, rmeta, geom, humans, n_h, block, workspace.ctypes.data, workspace.size,
                   max_zpad, max_hc, sel)
