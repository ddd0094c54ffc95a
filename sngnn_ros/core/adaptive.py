"""Adaptive costmap evaluation: the network only where the map varies, interpolation elsewhere.

The compliance field of a scene is smooth almost everywhere and sharp only
near people, objects and interactions, so a map at 0.05 m spends most of an
exact evaluation on cells that bilinear interpolation of a few neighbours
would predict to a fraction of a cost unit. `adaptive_compliance` refines a
quadtree over the grid's cell centres, coarse to fine, driven by the measured
local variation:

1. The grid's cells are covered by square blocks of `S` × `S` cells (`S` a
   power of two, about `coarse_m` metres), corners on cell centres. Only
   blocks that touch a cell inside the room are kept.
2. Each block of size s is evaluated on its 3 × 3 lattice (corners, edge
   midpoints, centre; s/2 apart — shared points are scored once). The
   *surplus* of the five inner points is how far each lies from the bilinear
   prediction of the block's corners, in published cost units
   (100 × compliance). When every surplus is at most `tolerance` the field is
   declared smooth there: the block's four s/2 sub-blocks are filled by
   bilinear interpolation of the 3 × 3 values. Otherwise the block splits
   into its four s/2 sub-blocks, which are tested the same way.
   A block whose 3 × 3 values span more than `max_range` also splits: in a
   steep field a curvature can hide between the probes. A block that passes
   by a hair (its surplus within `recheck` × `tolerance` of the tolerance)
   gets a second look: after the refinement, the centres of the four
   sub-blocks of every such block are scored in one pass, and a block with
   one more than `tolerance` off its sub-block's prediction is refined after
   all. (A bump narrower than the probe
   spacing shows up, if at all, as a surplus just under the tolerance; the
   points scored are the children's own centres, so nothing is wasted when
   the block splits.)
3. A block of 2 × 2 cells (children of a split 4 × 4 one) has its centre
   scored; when that is within `fine_tolerance` of its corners' mean (and the
   five span at most `max_range`) its edge midpoints are interpolated,
   otherwise they are scored too: the finest level is the exact map.
4. The cells within `entity_cell_m` of a human or an object are always
   scored: right at an entity the network is irregular (single-cell spikes).
5. When a pass would bring the scored points past the number of cells in the
   room (a small room, or a map that varies everywhere), the remaining room
   cells are simply all scored: the adaptive map never costs much more than
   the exact one.

Every pose of a level (all its new lattice points × all headings) is scored in
one `score_plan` call, and the heading aggregate (min or mean) is taken per
point before the surplus test, so the refinement follows the published field
and the headings share the lattice. For the worst (min) of several headings,
"bilinear prediction" is each heading's own bilinear interpolation, the worst
taken after: the worst of smooth fields is creased where the worst heading
changes, and interpolating the worst would fill the crease in (at the finest
level the centre must fit the plain mean of its corners as well). Scored cells
hold exactly what the exact map holds (the same poses, the same aggregate);
the others hold interpolated compliance. Points outside the room (block
corners beyond the wall) are scored like any pose, since the network accepts
any pose; they serve only as interpolation support and are never published.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .scene import Scene

if TYPE_CHECKING:  # the engine (and torch) only where a map is computed
    from .engine import ComplianceEstimator, ScenePlan

__all__ = ["AdaptiveSettings", "EvaluationCancelled", "adaptive_compliance"]


class EvaluationCancelled(RuntimeError):
    """`should_stop()` returned True between two refinement passes."""


@dataclass(frozen=True)
class AdaptiveSettings:
    """How hard the adaptive evaluation tries (defaults chosen by `sngnn accuracy` on the
    SocNav1 dev split, see docs/speed.md).

    Attributes:
        tolerance: largest surplus [cost units, 0..100] at which a block is
            interpolated instead of refined.
        max_range: a block whose 3 × 3 values span more than this [cost units]
            is refined whatever its surplus (steep fields hide curvature
            between probes); 0 = off.
        fine_tolerance: at the finest level (blocks of 2 × 2 cells) only the
            centre is scored first; the block's edge midpoints are interpolated
            when the centre is within this [cost units] of the corners' mean,
            else scored. 0 scores every cell of a refined 4 × 4 block.
            They are also scored when the block's five scored values span more
            than `max_range` (a kink, e.g. where the worst heading changes, can
            pass the centre test).
        coarse_m: size of the coarsest blocks [m] (rounded to a power-of-two
            number of cells).
        entity_cell_m: cells whose centre is within this [m] of a human or an
            object are always scored (the network is irregular right at an
            entity, where its bearing is undefined); 0 = off.
        recheck: a block whose surplus is within this fraction of `tolerance`
            of the tolerance (above (1 - recheck) × tolerance) is interpolated
            only if the centres of its four sub-blocks, scored too, are within
            `tolerance` of their bilinear prediction; 0 = off, 1 = every block.
    """

    tolerance: float = 2.0
    max_range: float = 30.0
    fine_tolerance: float = 1.0
    coarse_m: float = 1.6
    entity_cell_m: float = 0.15
    recheck: float = 0.25

    @classmethod
    def for_tolerance(cls, tolerance: float, max_range: float | None = None,
                      **kwargs) -> AdaptiveSettings:
        """Settings whose thresholds all scale with `tolerance` [cost units] as the defaults
        do (fine_tolerance = tolerance / 2, max_range = 15 × tolerance unless given); 0
        scores every cell except inside blocks whose values are all equal."""
        return cls(tolerance=tolerance, fine_tolerance=0.5 * tolerance,
                   max_range=15.0 * tolerance if max_range is None else max_range, **kwargs)

    def __post_init__(self) -> None:
        vals = (self.tolerance, self.max_range, self.fine_tolerance, self.coarse_m,
                self.entity_cell_m, self.recheck)
        if not all(math.isfinite(v) and v >= 0 for v in vals):
            raise ValueError(f"adaptive settings must be finite and >= 0, got {vals}")
        if self.coarse_m <= 0:
            raise ValueError("coarse_m must be > 0")
        if self.recheck > 1:
            raise ValueError(f"recheck must be in 0..1, got {self.recheck}")


def top_stride(resolution: float, coarse_m: float) -> int:
    """Cells per side of the coarsest blocks: a power of two, >= 2, about coarse_m / resolution."""
    ratio = max(coarse_m / resolution, 2.0)
    return 2 ** max(1, int(round(math.log2(ratio))))


class _Lattice:
    """The cell-centre lattice of a grid padded to whole top-level blocks, with scored values."""

    def __init__(self, estimator: ComplianceEstimator, plan: ScenePlan,
                 origin: tuple[float, float], resolution: float, shape: tuple[int, int],
                 yaws: Sequence[float], aggregate: str):
        self.est, self.plan = estimator, plan
        self.origin, self.res = origin, resolution
        self.rows, self.cols = shape
        self.yaws = np.asarray(yaws, dtype=np.float64)
        self.aggregate = aggregate
        self.values = np.full(shape, np.nan, dtype=np.float32)  # heading aggregate
        self.scored = np.zeros(shape, dtype=bool)
        self.n_poses = 0
        # the worst of several headings has creases where the worst heading changes: each
        # heading is interpolated on its own and the worst taken after (see `interp`)
        self.per = (np.full((len(self.yaws), *shape), np.nan, dtype=np.float32)
                    if aggregate == "min" and len(self.yaws) > 1 else None)

    @property
    def n_points(self) -> int:
        """Points scored so far."""
        return self.n_poses // len(self.yaws)

    def new(self, r: NDArray[np.int64], c: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat indices (ascending, each once) of the points (r, c) not scored yet."""
        mark = np.zeros(self.rows * self.cols, dtype=bool)
        mark[r * self.cols + c] = True
        np.greater(mark, self.scored.ravel(), out=mark)  # and not scored
        return np.flatnonzero(mark)

    def score(self, r: NDArray[np.int64], c: NDArray[np.int64]) -> None:
        """Score the points (r, c) not scored yet, every heading, in one pass."""
        self.score_new(self.new(r, c))

    def score_new(self, flat: NDArray[np.int64]) -> None:
        """Score the points `new` returned (none scored since), every heading, in one pass."""
        if len(flat) == 0:
            return
        rr, cc = np.divmod(flat, self.cols)
        n_y = len(self.yaws)
        poses = np.empty((n_y, len(flat), 3))  # every point at each heading in turn
        poses[:, :, 0] = self.origin[0] + (cc + 0.5) * self.res
        poses[:, :, 1] = self.origin[1] + (rr + 0.5) * self.res
        poses[:, :, 2] = self.yaws[:, None]
        poses = poses.reshape(-1, 3)
        out = self.est.score_plan(self.plan, poses).reshape(n_y, len(flat))
        agg = out.min(0) if self.aggregate == "min" else out.mean(0)
        self.values.ravel()[flat] = agg
        if self.per is not None:
            self.per.reshape(len(self.yaws), -1)[:, flat] = out
        self.scored.ravel()[flat] = True
        self.n_poses += len(poses)

    def interp(self, r0: NDArray[np.int64], c0: NDArray[np.int64], s: int,
               u: NDArray[np.floating]) -> NDArray[np.floating]:
        """The published field's prediction inside blocks of size s (corners r0, c0, scored)
        at the fractional offsets `u` (K,) along each side: (B, K, K), u's dtype.

        Bilinear interpolation of the block's four corners; for the worst of several
        headings, each heading's own interpolation and then their minimum, which keeps
        the crease where the worst heading changes (interpolating the minimum would cut
        across it: a valley of the cost filled in by up to several cost units).
        """
        src = self.values if self.per is None else self.per
        corner = r0 * self.cols + c0  # the four corners in one gather
        at = np.concatenate([corner, corner + s, corner + s * self.cols,
                             corner + s * self.cols + s])
        v = src.reshape(*src.shape[:-2], -1)[..., at, None].astype(u.dtype, copy=False)
        b = len(r0)
        v00, v01, v10, v11 = (v[..., i * b : (i + 1) * b, :] for i in range(4))
        # along the block's two columns first (small), then across: three passes over
        # the (..., B, K, K) result instead of seven; exact at the corners (weights 0, 1)
        a, w = 1 - u, u
        left = v00 * a + v10 * w  # (..., B, K) down column c0
        right = v01 * a + v11 * w  # and column c0 + s
        out = left[..., :, None] * a + right[..., :, None] * w
        return out if self.per is None else out.min(0)


def _fill_bilinear(field: NDArray[np.float32], lat: _Lattice, r0: NDArray[np.int64],
                   c0: NDArray[np.int64], s: int, block: NDArray[np.int16]) -> None:
    """Fill blocks of size s (corners r0, c0) of `field` with the lattice's interpolation
    (`_Lattice.interp`), and record s in `block` for the filled cells."""
    if len(r0) == 0:
        return
    interp = lat.interp(r0, c0, s, np.arange(s + 1, dtype=np.float32) / s)
    cols = field.shape[1]
    flat = ((r0 * cols + c0)[:, None, None] + (np.arange(s + 1) * cols)[None, :, None]
            + np.arange(s + 1)[None, None, :]).ravel()
    field.ravel()[flat] = interp.ravel()
    block.ravel()[flat] = s


def _finest(lat: _Lattice, field: NDArray[np.float32], block: NDArray[np.int16],
            r0: NDArray[np.int64], c0: NDArray[np.int64], tolerance: float,
            max_range: float) -> None:
    """Blocks of 2 × 2 cells (corners scored): the centre first, the edge midpoints if needed.

    A block whose scored centre is within `tolerance` [cost units] of its
    interpolation (`_Lattice.interp`; for the worst of several headings also of
    its corners' plain mean), and whose five values span at most `max_range`, is
    filled bilinearly (its four edge midpoints interpolated); the others get
    their edge midpoints scored, so that every cell is exact.
    """
    if tolerance <= 0:  # every cell, in one pass
        lat.score(np.concatenate([r0 + 1, r0, r0 + 1, r0 + 1, r0 + 2]),
                  np.concatenate([c0 + 1, c0 + 1, c0, c0 + 2, c0 + 1]))
        return
    lat.score(r0 + 1, c0 + 1)
    v = np.stack([lat.values[r0, c0], lat.values[r0, c0 + 2], lat.values[r0 + 2, c0],
                  lat.values[r0 + 2, c0 + 2], lat.values[r0 + 1, c0 + 1]]).astype(np.float64)
    centre = lat.interp(r0, c0, 2, np.array([0.5]))[:, 0, 0]
    rough = 100.0 * np.abs(v[4] - centre) > tolerance
    if lat.per is not None:  # and the worst heading's own mean: a crease inside one heading's
        # field (its nearest person changes) can fit the centre and miss the edges
        rough |= 100.0 * np.abs(v[4] - v[:4].mean(0)) > tolerance
    if max_range > 0:
        rough |= 100.0 * (v.max(0) - v.min(0)) > max_range
    _fill_bilinear(field, lat, r0[~rough], c0[~rough], 2, block)
    r, c = r0[rough], c0[rough]
    lat.score(np.concatenate([r, r + 1, r + 1, r + 2]), np.concatenate([c + 1, c, c + 2, c + 1]))


def _quads(r0: NDArray[np.int64], c0: NDArray[np.int64],
           half: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Corners of the four sub-blocks (size `half`) of each block (r0, c0), block by block."""
    return ((r0[:, None] + np.array([0, 0, half, half])).ravel(),
            (c0[:, None] + np.array([0, half, 0, half])).ravel())


def _children(r0: NDArray[np.int64], c0: NDArray[np.int64], half: int,
              touches_room: Callable) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The four sub-blocks (size `half`) of blocks (r0, c0) that touch a room cell."""
    r, c = _quads(r0, c0, half)
    keep = touches_room(r, c, half)
    return r[keep], c[keep]


class _Refinement:
    """The coarse-to-fine passes over blocks of one size after another (module doc, 1–3, 5)."""

    def __init__(self, lat: _Lattice, field: NDArray[np.float32], block: NDArray[np.int16],
                 pad: NDArray[np.bool_], touches_room: Callable, settings: AdaptiveSettings,
                 should_stop: Callable[[], bool] | None):
        self.lat, self.field, self.block, self.pad = lat, field, block, pad
        self.touches_room, self.settings, self.should_stop = touches_room, settings, should_stop
        self.n_inside = int(pad.sum())

    def run(self, r0: NDArray[np.int64], c0: NDArray[np.int64], s: int,
            near: list | None) -> bool:
        """Refine blocks of size s (corners r0, c0) down to single cells; the blocks that
        pass by a hair (`recheck`) are appended to `near` as (r0, c0, size) instead of
        being looked at again here. True when the whole room was scored instead."""
        lat, st = self.lat, self.settings
        while len(r0):
            if self.should_stop is not None and self.should_stop():
                raise EvaluationCancelled("adaptive evaluation cancelled")
            half = s // 2
            offs = np.array([0, half, s])
            rr = (r0[:, None, None] + offs[None, :, None]).repeat(3, 2)
            cc = (c0[:, None, None] + offs[None, None, :]).repeat(3, 1)
            new = lat.new(rr.ravel(), cc.ravel())
            if lat.n_points + len(new) >= self.n_inside:
                r_in, c_in = np.nonzero(self.pad)  # cheaper to score the whole room from here
                lat.score(r_in, c_in)
                return True
            if half == 1:
                _finest(lat, self.field, self.block, r0, c0, st.fine_tolerance, st.max_range)
                return False
            lat.score_new(new)
            v = lat.values[rr, cc].astype(np.float64)  # (B, 3, 3)
            pred = lat.interp(r0, c0, s, np.array([0.0, 0.5, 1.0]))  # its corners are v's
            surplus = 100.0 * np.abs(v - pred).reshape(len(r0), 9).max(1)
            refine = surplus > st.tolerance
            if st.max_range > 0:
                vv = v.reshape(len(r0), 9)
                refine |= 100.0 * (vv.max(1) - vv.min(1)) > st.max_range
            if near is not None and st.recheck > 0:
                hair = ~refine & (surplus > (1.0 - st.recheck) * st.tolerance)
                if hair.any():
                    near.append((r0[hair], c0[hair], s))
            # smooth blocks: their four sub-blocks are interpolated from the 3 x 3 points
            _fill_bilinear(self.field, lat, *_quads(r0[~refine], c0[~refine], half), half,
                           self.block)
            # the rest split; children that touch no room cell are dropped
            r0, c0 = _children(r0[refine], c0[refine], half, self.touches_room)
            s = half
        return False


def _second_look(lat: _Lattice, near: list[tuple[NDArray[np.int64], NDArray[np.int64], int]],
                 tolerance: float) -> list[tuple[NDArray[np.int64], NDArray[np.int64], int]]:
    """Score the sub-block centres of every block in `near` ((r0, c0, size) groups, each
    size ≥ 4, its 3 × 3 lattice scored) in one pass, and return, largest first, the blocks
    with a sub-block centre more than `tolerance` [cost units] off its sub-block's
    interpolation."""
    subs = []
    for r0, c0, s in near:
        subs.append((*_quads(r0, c0, s // 2), s // 2, s // 4))
    lat.score(np.concatenate([br + q for br, _, _, q in subs]),
              np.concatenate([bc + q for _, bc, _, q in subs]))
    rough = []
    for (r0, c0, s), (br, bc, half, q) in zip(near, subs, strict=True):
        pred = lat.interp(br, bc, half, np.array([0.5]))[:, 0, 0]
        off = 100.0 * np.abs(lat.values[br + q, bc + q].astype(np.float64) - pred)
        bad = off.reshape(len(r0), 4).max(1) > tolerance
        if bad.any():
            rough.append((r0[bad], c0[bad], s))
    return sorted(rough, key=lambda g: -g[2])


@dataclass(frozen=True)
class AdaptiveResult:
    """The adaptive field over the grid, and what it cost."""

    compliance: NDArray[np.float32]  # (height, width), NaN where not needed (outside the room)
    scored: NDArray[np.bool_]  # (height, width): cells whose value is the network's own
    block: NDArray[np.int16]  # (height, width): side [cells] of the block a cell was
    # interpolated in; 0 where scored (and outside the room)
    top: int  # side [cells] of the coarsest blocks
    n_poses: int  # poses scored (lattice points × headings, padding points included)


def adaptive_compliance(
    estimator: ComplianceEstimator,
    plan: ScenePlan,
    scene: Scene,
    origin: tuple[float, float],
    resolution: float,
    inside: NDArray[np.bool_],
    yaws: Sequence[float],
    aggregate: str = "min",
    settings: AdaptiveSettings | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> AdaptiveResult:
    """Compliance at the cell centres of a grid, scored where it varies and interpolated elsewhere.

    Args:
        origin: corner of cell (0, 0) [m]; resolution [m/cell].
        inside: (height, width) cells that need a value (the room mask).
        yaws: the headings [rad] scored at every point, combined by `aggregate`
            ("min" or "mean").
        should_stop: checked before each refinement pass; when it returns True
            the evaluation raises `EvaluationCancelled`.

    Returns:
        `AdaptiveResult`: compliance (NaN outside `inside`), which cells were scored,
        and how many poses that took.
    """
    settings = settings or AdaptiveSettings()
    h, w = inside.shape
    big = top_stride(resolution, settings.coarse_m)
    hn = -(-max(h - 1, 1) // big) * big + 1
    wn = -(-max(w - 1, 1) // big) * big + 1
    lat = _Lattice(estimator, plan, origin, resolution, (hn, wn), yaws, aggregate)
    pad = np.zeros((hn, wn), dtype=bool)
    pad[:h, :w] = inside
    # integral image: cells inside the room in any node rectangle, O(1) per block
    integ = np.zeros((hn + 1, wn + 1), dtype=np.int64)
    integ[1:, 1:] = pad.cumsum(0).cumsum(1)

    def touches_room(r0: NDArray[np.int64], c0: NDArray[np.int64], s: int) -> NDArray[np.bool_]:
        r1, c1 = r0 + s + 1, c0 + s + 1
        return (integ[r1, c1] - integ[r0, c1] - integ[r1, c0] + integ[r0, c0]) > 0

    field = np.full((hn, wn), np.nan, dtype=np.float32)
    block = np.zeros((hn, wn), dtype=np.int16)
    r0, c0 = (a.ravel() for a in np.meshgrid(np.arange(0, hn - 1, big),
                                             np.arange(0, wn - 1, big), indexing="ij"))
    keep = touches_room(r0, c0, big)
    ref = _Refinement(lat, field, block, pad, touches_room, settings, should_stop)
    hairs: list[tuple[NDArray[np.int64], NDArray[np.int64], int]] = []
    whole = ref.run(r0[keep], c0[keep], big, hairs)
    if hairs and not whole:
        # the second look, in one pass for the whole map: the blocks that passed by a hair
        # and have a sub-block centre off its prediction are refined after all
        for r, c, size in _second_look(lat, hairs, settings.tolerance):
            if ref.run(*_children(r, c, size // 2, touches_room), size // 2, None):
                break
    if settings.entity_cell_m > 0 and (scene.humans or scene.objects):
        # the network is irregular right at an entity (its bearing is undefined there):
        # the cells within entity_cell_m of one are always scored
        reach = int(math.ceil(settings.entity_cell_m / resolution))
        d = np.arange(-reach, reach + 1)
        ents = np.array([(e.x, e.y) for e in (*scene.humans, *scene.objects)]).reshape(-1, 2)
        ec = np.floor((ents[:, 0] - origin[0]) / resolution).astype(np.int64)[:, None, None] + d
        er = np.floor((ents[:, 1] - origin[1]) / resolution).astype(np.int64)[:, None, None]
        er = er + d[:, None]
        er, ec = np.broadcast_arrays(er, ec)
        x = origin[0] + (ec + 0.5) * resolution
        y = origin[1] + (er + 0.5) * resolution
        near = np.hypot(x - ents[:, 0, None, None], y - ents[:, 1, None, None]) <= (
            settings.entity_cell_m)
        ok = near & (er >= 0) & (er < h) & (ec >= 0) & (ec < w)
        ok[ok] = pad[er[ok], ec[ok]]
        lat.score(er[ok], ec[ok])
    field[lat.scored] = lat.values[lat.scored]
    block[lat.scored] = 0
    comp = field[:h, :w].copy()
    comp[~inside] = np.nan
    return AdaptiveResult(comp, lat.scored[:h, :w] & inside, block[:h, :w].copy(), big,
                          lat.n_poses)
