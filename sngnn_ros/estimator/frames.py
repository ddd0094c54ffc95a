"""Planar rigid transforms between named frames, and the one "safe lookup" used everywhere.

ROS-free. A transform ``T_target_source`` (what tf2 calls the transform from
``source`` to ``target``, ``lookup_transform(target, source, ...)``) maps
coordinates given in the source frame into the target frame:
``p_target = R(yaw) @ p_source + (x, y)``. Only the planar part of a 3-D
transform is kept: the x, y of its translation and the yaw of its rotation
(z, roll and pitch are dropped; the scene is planar, REP 103: x forward, y
left, yaw counter-clockwise). Positions [m], angles [rad], stamps [ns] on the
ROS clock (0 = "no stamp" / "the latest").

- `Transform2D`: apply to points, poses, headings; velocities are rotated, never
  translated.
- `normalize_frame`: frame ids compare without a leading ``/`` (tf2 rejects it,
  ROS 1 tools still write it).
- `TransformSource`: anything with ``lookup(target, source, stamp_ns)`` returning
  a `Transform2D` or raising `FrameError`. Implementations: `InMemoryTransformSource`
  (tests, static set-ups), `NoTransformSource` (no tf2: only identical frames),
  and ``sngnn_ros.ros.tf_source.Tf2TransformSource`` (tf2_ros).
- `safe_lookup`: identity when the frames are equal, the stamped transform when
  there is one, else the latest one when it is within ``tolerance_s`` of the
  requested stamp (flagged as a fall-back), else `FrameError` naming both frames.
- `FrameTransformer`: `safe_lookup` into one fixed target frame with per-frame-pair
  counts of errors and fall-backs (for logs and diagnostics).
"""

from __future__ import annotations

import bisect
import math
import threading
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FrameError",
    "FrameTransformer",
    "InMemoryTransformSource",
    "LookupResult",
    "NoTransformSource",
    "Transform2D",
    "TransformSource",
    "normalize_frame",
    "safe_lookup",
    "yaw_of_quaternion",
]


class FrameError(LookupError):
    """A transform that cannot be had, naming both frames and the reason.

    Attributes:
        target: the frame the data was to be expressed in.
        source: the frame the data is in.
        reason: a short machine-readable cause: 'lookup' (a frame is unknown),
            'connectivity' (the frames are in different trees), 'extrapolation'
            (no data at that time), 'stale' (the latest transform is further than
            the tolerance from the stamp), 'unavailable' (no transform source, e.g.
            no tf2), 'invalid' (a bad frame id or transform).
        detail: the human-readable explanation.
    """

    def __init__(self, target: str, source: str, reason: str, detail: str) -> None:
        super().__init__(f"no transform from '{source}' to '{target}' ({reason}): {detail}")
        self.target = target
        self.source = source
        self.reason = reason
        self.detail = detail


def normalize_frame(frame_id: str) -> str:
    """The frame id without surrounding blanks and leading ``/`` ('/map' -> 'map')."""
    return frame_id.strip().lstrip("/")


def _wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def yaw_of_quaternion(qx: float, qy: float, qz: float, qw: float) -> float:
    """Yaw [rad] (rotation about z, in (-pi, pi]) of a quaternion, normalised first.

    Raises:
        ValueError: a non-finite or (near-)zero quaternion.
    """
    vals = (qx, qy, qz, qw)
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"quaternion has NaN/inf components {vals}")
    norm = math.sqrt(sum(v * v for v in vals))
    if norm < 1e-9:
        raise ValueError(f"quaternion {vals} has zero norm")
    qx, qy, qz, qw = (v / norm for v in vals)
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@dataclass(frozen=True)
class Transform2D:
    """A planar rigid transform ``p_target = R(yaw) p_source + (x, y)``.

    Attributes:
        x, y: translation [m] (the source frame's origin, in the target frame).
        yaw: rotation [rad] (the source frame's x axis, in the target frame).
        stamp_ns: the time the transform refers to [ns]; 0 = static / unknown.
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    stamp_ns: int = 0

    @classmethod
    def identity(cls, stamp_ns: int = 0) -> Transform2D:
        return cls(0.0, 0.0, 0.0, stamp_ns)

    @classmethod
    def from_translation_quaternion(
        cls, translation: Sequence[float], quaternion: Sequence[float], stamp_ns: int = 0,
    ) -> Transform2D:
        """From a 3-D translation (x, y, z) [m] and a quaternion (x, y, z, w).

        z, roll and pitch are dropped. Raises `ValueError` on NaN/inf or a zero quaternion.
        """
        tx, ty = float(translation[0]), float(translation[1])
        if not (math.isfinite(tx) and math.isfinite(ty)):
            raise ValueError(f"translation has NaN/inf {(tx, ty)}")
        return cls(tx, ty, yaw_of_quaternion(*map(float, quaternion)), int(stamp_ns))

    def inverse(self) -> Transform2D:
        """``T_source_target`` of ``T_target_source`` (same stamp)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Transform2D(-(c * self.x + s * self.y), s * self.x - c * self.y, -self.yaw,
                           self.stamp_ns)

    def compose(self, other: Transform2D) -> Transform2D:
        """``self @ other``: first `other` (a -> b), then `self` (b -> c); stamp of `self`."""
        x, y = self.apply_point(other.x, other.y)
        return Transform2D(x, y, _wrap(self.yaw + other.yaw), self.stamp_ns)

    def __matmul__(self, other: Transform2D) -> Transform2D:
        return self.compose(other)

    def apply_point(self, x: float, y: float) -> tuple[float, float]:
        """A point (x, y) [m] in the source frame -> the target frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * x - s * y + self.x, s * x + c * y + self.y

    def apply_points(self, xy: NDArray[np.floating]) -> NDArray[np.float64]:
        """Points (N, 2) [m] in the source frame -> (N, 2) in the target frame."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        return pts @ rot.T + np.array([self.x, self.y])

    def apply_yaw(self, yaw: float) -> float:
        """A heading [rad] in the source frame -> the target frame, wrapped to (-pi, pi]."""
        return _wrap(yaw + self.yaw)

    def apply_pose(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """A pose (x [m], y [m], yaw [rad]) in the source frame -> the target frame."""
        px, py = self.apply_point(x, y)
        return px, py, self.apply_yaw(yaw)

    def apply_vector(self, vx: float, vy: float) -> tuple[float, float]:
        """A free vector (a velocity [m/s]) -> the target frame: rotated, never translated."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * vx - s * vy, s * vx + c * vy

    def apply_vectors(self, v: NDArray[np.floating]) -> NDArray[np.float64]:
        """Free vectors (N, 2) (velocities [m/s]): rotated only."""
        vec = np.asarray(v, dtype=np.float64).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return vec @ np.array([[c, -s], [s, c]]).T


class TransformSource(Protocol):
    """Where transforms come from (tf2, or an in-memory table)."""

    def lookup(self, target: str, source: str, stamp_ns: int) -> Transform2D:
        """``T_target_source`` at `stamp_ns` [ns] (0 = the latest available).

        The returned transform's ``stamp_ns`` is the time of the data used (0 for
        static transforms). Frame ids are passed normalised (`normalize_frame`).

        Raises:
            FrameError: no such transform at that time (naming both frames).
        """
        ...


@dataclass(frozen=True)
class LookupResult:
    """What `safe_lookup` found.

    Attributes:
        transform: ``T_target_source``.
        fell_back: True when the stamped transform was not there and the latest
            one (within the tolerance) was used instead.
        detail: why it fell back ('' when it did not).
    """

    transform: Transform2D
    fell_back: bool = False
    detail: str = ""


def safe_lookup(source: TransformSource | None, target: str, frame: str, stamp_ns: int,
                tolerance_s: float) -> LookupResult:
    """The one lookup used for every input: ``T_target_frame`` for data stamped `stamp_ns`.

    1. identical frames (after `normalize_frame`) -> identity, no source needed;
    2. the transform at `stamp_ns` when the source has it (``stamp_ns == 0``, an
       unstamped message, asks for the latest directly);
    3. else the latest transform, when its stamp is within `tolerance_s` [s] of
       `stamp_ns` (static transforms, stamp 0, always are) -> ``fell_back=True``;
    4. else `FrameError` naming both frames and both reasons.

    Args:
        source: the transform source; None = none available (only case 1 works).
        target: the frame to express the data in (e.g. ``global_frame``).
        frame: the frame the data is in (``header.frame_id``).
        stamp_ns: the data's stamp [ns], 0 = none.
        tolerance_s: the largest accepted gap [s] between the latest transform
            and the stamp (Nav2's ``transform_tolerance``, default there 0.3 s).

    Raises:
        FrameError: an empty frame id, no source, or no usable transform.
    """
    tgt, src = normalize_frame(target), normalize_frame(frame)
    if not tgt or not src:
        raise FrameError(tgt, src, "invalid", "empty frame id")
    if tgt == src:
        return LookupResult(Transform2D.identity(stamp_ns))
    if source is None:
        raise FrameError(tgt, src, "unavailable",
                         "no transform source (tf2_ros not available): inputs must be in "
                         f"'{tgt}'")
    if stamp_ns == 0:
        return LookupResult(source.lookup(tgt, src, 0))
    try:
        return LookupResult(source.lookup(tgt, src, stamp_ns))
    except FrameError as stamped_err:
        try:
            latest = source.lookup(tgt, src, 0)
        except FrameError as latest_err:
            raise FrameError(tgt, src, latest_err.reason,
                             f"at the stamp: {stamped_err.detail}; latest: {latest_err.detail}"
                             ) from latest_err
        gap_s = abs(stamp_ns - latest.stamp_ns) * 1e-9 if latest.stamp_ns else 0.0
        if gap_s > tolerance_s:
            raise FrameError(tgt, src, "stale",
                             f"at the stamp: {stamped_err.detail}; the latest transform is "
                             f"{gap_s:.3f} s from the stamp (transform_tolerance "
                             f"{tolerance_s:g} s)") from stamped_err
        return LookupResult(latest, True, stamped_err.detail)


class FrameTransformer:
    """`safe_lookup` into one target frame, with counts per source frame (thread-safe).

    Args:
        source: the transform source, or None (no tf2: only `target` itself).
        target: the fixed frame everything is expressed in (``global_frame``).
        tolerance_s: see `safe_lookup` [s].
    """

    def __init__(self, source: TransformSource | None, target: str, tolerance_s: float) -> None:
        if not normalize_frame(target):
            raise ValueError("the target frame must not be empty")
        if not (math.isfinite(tolerance_s) and tolerance_s >= 0.0):
            raise ValueError(f"tolerance_s must be >= 0 [s], got {tolerance_s}")
        self.source = source
        self.target = normalize_frame(target)
        self.tolerance_s = float(tolerance_s)
        self._lock = threading.Lock()
        self.errors: Counter[tuple[str, str]] = Counter()  # (source frame, reason) -> count
        self.fallbacks: Counter[str] = Counter()  # source frame -> count

    def rewind(self) -> None:
        """The clock jumped back: the source forgets its history (``clear()``, as tf2's
        Buffer does on its own), when it has one; static transforms stay."""
        clear = getattr(self.source, "clear", None)
        if clear is not None:
            clear()

    def lookup(self, frame: str, stamp_ns: int) -> LookupResult:
        """``T_target_frame`` for data stamped `stamp_ns`; counts errors and fall-backs.

        Raises:
            FrameError: as `safe_lookup`.
        """
        try:
            res = safe_lookup(self.source, self.target, frame, stamp_ns, self.tolerance_s)
        except FrameError as err:
            with self._lock:
                self.errors[(err.source, err.reason)] += 1
            raise
        if res.fell_back:
            with self._lock:
                self.fallbacks[normalize_frame(frame)] += 1
        return res

    def pose(self, frame: str, stamp_ns: int, x: float, y: float,
             yaw: float) -> tuple[tuple[float, float, float], LookupResult]:
        """A pose (x [m], y [m], yaw [rad]) in `frame` -> the target frame, and the lookup.

        Raises:
            FrameError: as `safe_lookup`.
        """
        res = self.lookup(frame, stamp_ns)
        return res.transform.apply_pose(x, y, yaw), res

    def points(self, frame: str, stamp_ns: int,
               xy: NDArray[np.floating]) -> tuple[NDArray[np.float64], LookupResult]:
        """Points (N, 2) [m] in `frame` (a room polygon) -> the target frame, and the lookup.

        Raises:
            FrameError: as `safe_lookup`.
        """
        res = self.lookup(frame, stamp_ns)
        return res.transform.apply_points(xy), res

    def counts(self) -> dict[str, int]:
        """Totals: {'errors': n, 'fallbacks': n} (for diagnostics)."""
        with self._lock:
            return {"errors": sum(self.errors.values()),
                    "fallbacks": sum(self.fallbacks.values())}


class NoTransformSource:
    """A source without transforms (no tf2): every lookup between different frames fails."""

    def lookup(self, target: str, source: str, stamp_ns: int) -> Transform2D:
        raise FrameError(target, source, "unavailable",
                         "tf2_ros is not available: inputs are not transformed")


@dataclass
class _Edge:
    stamps: list[int]
    transforms: list[Transform2D]
    static: bool


class InMemoryTransformSource:
    """A tf-like tree of planar transforms with stamped history (tests, static set-ups).

    `set_transform(parent, child, T)` stores ``T_parent_child`` (as a tf2
    ``TransformStamped`` with ``header.frame_id = parent``, ``child_frame_id =
    child``). `lookup` chains edges through the tree in either direction. A
    stamped lookup interpolates linearly between the two neighbouring samples
    of each edge (yaw along the shorter arc) and fails with 'extrapolation'
    outside an edge's history, as tf2 does; ``stamp_ns == 0`` uses the latest
    sample of every edge, or with `latest_common_time` (``sngnn bag``) what tf2's
    ``lookup_transform(target, source, Time(0))`` gives: every edge of the chain
    interpolated at the latest time they all have, the oldest of their newest
    samples. Static edges hold at every time. History older than `cache_s`
    behind an edge's newest sample is dropped (tf2's default 10 s).
    """

    def __init__(self, cache_s: float = 10.0, latest_common_time: bool = False) -> None:
        self._edges: dict[tuple[str, str], _Edge] = {}  # (parent, child)
        self._parent: dict[str, str] = {}
        self._cache_ns = int(cache_s * 1e9)
        self._common = latest_common_time
        self._lock = threading.Lock()

    def set_transform(self, parent: str, child: str, transform: Transform2D,
                      stamp_ns: int | None = None, static: bool = False) -> None:
        """Add ``T_parent_child`` at `stamp_ns` (default: ``transform.stamp_ns``).

        Raises:
            ValueError: empty or equal frames, or a child that already has another parent.
        """
        p, c = normalize_frame(parent), normalize_frame(child)
        if not p or not c or p == c:
            raise ValueError(f"bad frame pair ({parent!r}, {child!r})")
        stamp = transform.stamp_ns if stamp_ns is None else int(stamp_ns)
        tr = replace(transform, stamp_ns=0 if static else stamp)
        with self._lock:
            if self._parent.get(c, p) != p:
                raise ValueError(f"frame '{c}' already has parent '{self._parent[c]}'")
            self._parent[c] = p
            edge = self._edges.get((p, c))
            if edge is None or static or edge.static:
                self._edges[(p, c)] = _Edge([tr.stamp_ns], [tr], static)
                return
            k = bisect.bisect_left(edge.stamps, stamp)
            if k < len(edge.stamps) and edge.stamps[k] == stamp:
                edge.transforms[k] = tr
            else:
                edge.stamps.insert(k, stamp)
                edge.transforms.insert(k, tr)
            cut = bisect.bisect_left(edge.stamps, edge.stamps[-1] - self._cache_ns)
            del edge.stamps[:cut], edge.transforms[:cut]

    def frames(self) -> set[str]:
        with self._lock:
            return set(self._parent) | set(self._parent.values())

    def clear(self) -> None:
        """Forget every stamped transform; static ones stay (tf2's ``Buffer.clear()``)."""
        with self._lock:
            self._edges = {k: e for k, e in self._edges.items() if e.static}
            self._parent = {c: p for c, p in self._parent.items() if (p, c) in self._edges}

    def _chain(self, frame: str) -> list[str]:
        out = [frame]
        while out[-1] in self._parent:
            out.append(self._parent[out[-1]])
        return out

    @staticmethod
    def _edges_below(chain: list[str], common: str) -> list[tuple[str, str]]:
        """(parent, child) edges from chain[0] up to `common`, nearest first."""
        out = []
        for child, parent in zip(chain, chain[1:], strict=False):
            if child == common:
                break
            out.append((parent, child))
        return out

    def _edge_at(self, parent: str, child: str, stamp_ns: int, target: str,
                 source: str) -> Transform2D:
        edge = self._edges[(parent, child)]
        if edge.static or stamp_ns == 0:
            return edge.transforms[-1]
        st = edge.stamps
        if stamp_ns < st[0] or stamp_ns > st[-1]:  # tf2's words, which the logs show
            when = "future" if stamp_ns > st[-1] else "past"
            raise FrameError(target, source, "extrapolation",
                             f"Lookup would require extrapolation into the {when}: "
                             f"'{parent}' -> '{child}' is known from {st[0] * 1e-9:.3f} s to "
                             f"{st[-1] * 1e-9:.3f} s, asked for {stamp_ns * 1e-9:.3f} s")
        k = bisect.bisect_left(st, stamp_ns)
        if st[k] == stamp_ns:
            return edge.transforms[k]
        a, b = edge.transforms[k - 1], edge.transforms[k]
        f = (stamp_ns - st[k - 1]) / (st[k] - st[k - 1])
        return Transform2D(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y),
                           _wrap(a.yaw + f * _wrap(b.yaw - a.yaw)), stamp_ns)

    def lookup(self, target: str, source: str, stamp_ns: int) -> Transform2D:
        """``T_target_source`` at `stamp_ns` (0 = latest); `FrameError` as tf2 would raise."""
        tgt, src = normalize_frame(target), normalize_frame(source)
        with self._lock:
            known = set(self._parent) | set(self._parent.values())
            for f in (tgt, src):
                if f not in known:
                    raise FrameError(tgt, src, "lookup", f"frame '{f}' does not exist")
            up_src, up_tgt = self._chain(src), self._chain(tgt)
            common = next((f for f in up_src if f in set(up_tgt)), None)
            if common is None:
                raise FrameError(tgt, src, "connectivity",
                                 f"'{src}' and '{tgt}' are not part of the same tree")
            edges_src = self._edges_below(up_src, common)
            edges_tgt = self._edges_below(up_tgt, common)
            moving = [self._edges[e] for e in edges_src + edges_tgt if not self._edges[e].static]
            if not moving:
                stamp = 0  # static transforms only
            elif stamp_ns:
                stamp = stamp_ns
            else:  # as tf2: the latest common time, the oldest of the edges' newest samples
                stamp = min(e.stamps[-1] for e in moving)
            at = stamp if self._common else stamp_ns
            t_c_s = Transform2D.identity()  # T_common_source
            for parent, child in edges_src:
                t_c_s = self._edge_at(parent, child, at, tgt, src) @ t_c_s
            t_c_t = Transform2D.identity()  # T_common_target
            for parent, child in edges_tgt:
                t_c_t = self._edge_at(parent, child, at, tgt, src) @ t_c_t
            result = t_c_t.inverse() @ t_c_s
            return replace(result, stamp_ns=stamp)
