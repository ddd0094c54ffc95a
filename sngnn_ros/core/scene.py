"""Scene model: humans, objects, interactions and a room, in one fixed frame.

Conventions (REP 103): x forward, y left, yaw counter-clockwise from +x,
positions in metres [m], angles in radians [rad]. A scene may be given in any
fixed frame (a map frame, or the robot's body frame with the robot at the
origin); the robot pose to evaluate is given in the same frame.

SocNav1 (Manso, Bachiller, Núñez, Calderita, Faria; CC BY 4.0) stores scenes
in the robot's frame in the screen coordinates of its Qt generator: x right,
y down, the robot at (0, 0) facing -y, centimetres and degrees. The mapping
from SocNav1 numbers into REP 103 is

    x = -yPos / 100,   y = -xPos / 100,   yaw = -radians(orientation)

(a reflection, which is why the orientation changes sign).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Entity",
    "Interaction",
    "LabelledScene",
    "Scene",
    "SceneError",
    "from_socnav1",
    "mirror",
    "read_socnav1",
    "to_socnav1",
    "write_socnav1",
]


class SceneError(ValueError):
    """A scene that cannot be turned into a graph, with the reason."""


@dataclass(frozen=True)
class Entity:
    """A human or an object: an id, a position [m], a facing yaw [rad] and a velocity [m/s].

    The velocity (default 0: standing, or unknown) is in the same frame as the
    position; only people's is used (`sngnn_ros.core.motion`).
    """

    id: int
    x: float
    y: float
    yaw: float
    vx: float = 0.0
    vy: float = 0.0


@dataclass(frozen=True)
class Interaction:
    """An interaction between two entities, by id (order kept, meaning `a` acts on `b`)."""

    a: int
    b: int


def _as_polygon(room: Any) -> NDArray[np.float64]:
    arr = np.asarray(room, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise SceneError(f"room must be a sequence of (x, y) points, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class Scene:
    """A snapshot of the people and things around a robot.

    Attributes:
        humans: people, each with a position [m] and the yaw they face [rad].
        objects: things people may interact with (tables, TVs, plants...).
        interactions: human-human and human-object interactions by id.
        room: the room boundary, (M, 2) [m]; closed (first point repeated
            last) or not — it is closed on construction.
        predicted: the last `predicted` humans are where walking people will be
            (`sngnn_ros.core.motion`): people to the network, but the room
            node's features (how many people, the closest one) count only
            the others, the people who are there now. 0 in every SocNav1 scene.
    """

    humans: tuple[Entity, ...] = ()
    objects: tuple[Entity, ...] = ()
    interactions: tuple[Interaction, ...] = ()
    room: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    predicted: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "humans", tuple(self.humans))
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "interactions", tuple(self.interactions))
        poly = _as_polygon(self.room)
        if len(poly) >= 1 and not np.array_equal(poly[0], poly[-1]):
            poly = np.vstack([poly, poly[:1]])
        poly.setflags(write=False)
        object.__setattr__(self, "room", poly)

    # ------------------------------------------------------------------ checks
    def validate(self) -> Scene:
        """Raise `SceneError` with the reason if the scene is unusable; return self."""
        if not 0 <= self.predicted <= len(self.humans):
            raise SceneError(f"predicted must be in 0..{len(self.humans)} (the humans), got "
                             f"{self.predicted}")
        for kind, ents in (("human", self.humans), ("object", self.objects)):
            for e in ents:
                vals = (e.x, e.y, e.yaw, e.vx, e.vy)
                if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
                    raise SceneError(f"{kind} {e.id} has a non-finite pose or velocity {vals}")
        ids = [e.id for e in self.humans] + [e.id for e in self.objects]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise SceneError(f"entity ids must be unique, repeated: {dup}")
        human_ids = {e.id for e in self.humans}
        object_ids = {e.id for e in self.objects}
        for it in self.interactions:
            for end in (it.a, it.b):
                if end not in human_ids and end not in object_ids:
                    raise SceneError(f"interaction {it.a}-{it.b} names unknown id {end}")
            if it.a == it.b:
                raise SceneError(f"interaction {it.a}-{it.b} links an entity to itself")
            if it.a in object_ids and it.b in object_ids:
                raise SceneError(f"interaction {it.a}-{it.b} links two objects")
        poly = self.room
        if not np.all(np.isfinite(poly)):
            raise SceneError("room polygon has non-finite coordinates")
        if len(poly) < 4:  # closed: at least 3 distinct corners + the repeat
            raise SceneError(f"room polygon needs at least 3 corners, got {max(len(poly) - 1, 0)}")
        seg = np.diff(poly, axis=0)
        if np.any(np.hypot(seg[:, 0], seg[:, 1]) < 1e-9):
            raise SceneError("room polygon has a zero-length side (repeated corner)")
        if abs(polygon_area(poly)) < 1e-6:
            raise SceneError("room polygon is degenerate (zero area)")
        return self

    # ----------------------------------------------------------------- helpers
    def unique_interactions(self) -> tuple[Interaction, ...]:
        """Interactions with a pair listed in both directions kept once (first seen)."""
        seen: set[frozenset[int]] = set()
        out = []
        for it in self.interactions:
            key = frozenset((it.a, it.b))
            if key not in seen:
                seen.add(key)
                out.append(it)
        return tuple(out)

    def transformed(self, x: float, y: float, yaw: float) -> Scene:
        """The scene moved by the rigid transform (rotate by `yaw`, then translate)."""
        c, s = math.cos(yaw), math.sin(yaw)

        def move(e: Entity) -> Entity:
            return Entity(e.id, c * e.x - s * e.y + x, s * e.x + c * e.y + y, e.yaw + yaw,
                          c * e.vx - s * e.vy, s * e.vx + c * e.vy)

        rot = np.array([[c, -s], [s, c]])
        return Scene(
            humans=tuple(move(e) for e in self.humans),
            objects=tuple(move(e) for e in self.objects),
            interactions=self.interactions,
            room=self.room @ rot.T + np.array([x, y]),
            predicted=self.predicted,
        )


def polygon_area(poly: NDArray[np.float64]) -> float:
    """Signed area of a closed polygon [m²] (shoelace)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def polygon_problem(points: NDArray[np.float64]) -> str | None:
    """Why the points (M, 2) of a room polygon, closed (first point repeated) or not, bound
    no room, or None: a point not finite, fewer than 3 distinct corners, or zero area."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(pts)):
        return "polygon has a point that is not finite (NaN/inf)"
    corners = pts[:-1] if len(pts) > 1 and np.array_equal(pts[0], pts[-1]) else pts
    if len(np.unique(corners, axis=0)) < 3:
        return f"polygon needs at least 3 distinct corners, got {len(corners)} points"
    if abs(polygon_area(np.vstack([corners, corners[:1]]))) < 1e-6:
        return "polygon is degenerate (zero area)"
    return None


def points_in_polygon(points: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Even-odd rule: which of `points` (P, 2) lie inside the closed polygon (M, 2)."""
    px = points[:, 0:1]
    py = points[:, 1:2]
    x0, y0 = poly[:-1, 0][None], poly[:-1, 1][None]
    x1, y1 = poly[1:, 0][None], poly[1:, 1][None]
    crosses = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    hit = crosses & (px < xi)
    return (np.count_nonzero(hit, axis=1) % 2) == 1


# ------------------------------------------------------------------- SocNav1
@dataclass(frozen=True)
class LabelledScene:
    """A SocNav1 line: the scene in the robot's frame (robot at origin, yaw 0)."""

    identifier: str
    scene: Scene
    score: float  # 0..1, 1 = the robot disturbs nobody


def _entity_from_socnav(d: dict[str, Any]) -> Entity:
    return Entity(
        int(d["id"]),
        -float(d["yPos"]) / 100.0,
        -float(d["xPos"]) / 100.0,
        -math.radians(float(d["orientation"])),
    )


def _entity_to_socnav(e: Entity) -> dict[str, Any]:
    return {
        "id": e.id,
        "xPos": -e.y * 100.0,
        "yPos": -e.x * 100.0,
        "orientation": -math.degrees(e.yaw),
    }


def from_socnav1(d: dict[str, Any]) -> LabelledScene:
    """Convert one parsed SocNav1 record to a `LabelledScene` (validated)."""
    try:
        humans = tuple(_entity_from_socnav(h) for h in d["humans"])
        objects = tuple(_entity_from_socnav(o) for o in d["objects"])
        links = tuple(Interaction(int(a), int(b)) for a, b, *_ in d["links"])
        room = [(-float(p[1]) / 100.0, -float(p[0]) / 100.0) for p in d["room"]]
        score = float(d["score"]) / 100.0 if "score" in d else math.nan
        ident = str(d.get("identifier", ""))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise SceneError(f"not a SocNav1 record: {exc!r}") from exc
    scene = Scene(humans, objects, links, np.array(room, dtype=np.float64).reshape(-1, 2))
    scene.validate()
    return LabelledScene(ident, scene, score)


def to_socnav1(ls: LabelledScene) -> dict[str, Any]:
    """Inverse of `from_socnav1` (numbers in SocNav1's frame and units)."""
    sc = ls.scene
    return {
        "identifier": ls.identifier,
        "score": ls.score * 100.0,
        "robot": {"id": 0},
        "humans": [_entity_to_socnav(e) for e in sc.humans],
        "objects": [_entity_to_socnav(e) for e in sc.objects],
        "links": [[it.a, it.b, "interact"] for it in sc.interactions],
        "room": [[-y * 100.0, -x * 100.0] for x, y in sc.room],
    }


def iter_socnav1(path: str | Path) -> Iterator[LabelledScene]:
    """Yield the scenes of a SocNav1 JSON-lines file; errors name the line."""
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                yield from_socnav1(json.loads(line))
            except (json.JSONDecodeError, SceneError) as exc:
                raise SceneError(f"{path}:{lineno}: {exc}") from exc


def read_socnav1(path: str | Path) -> list[LabelledScene]:
    """Read a whole SocNav1 JSON-lines file."""
    out = list(iter_socnav1(path))
    if not out:
        raise SceneError(f"{path}: no scenes")
    return out


def write_socnav1(path: str | Path, scenes: Iterable[LabelledScene]) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        for ls in scenes:
            fh.write(json.dumps(to_socnav1(ls)) + "\n")


def mirror(ls: LabelledScene) -> LabelledScene:
    """Left-right mirror image (the paper's augmentation): y -> -y, yaw -> -yaw."""
    sc = ls.scene
    flip = np.array([1.0, -1.0])
    return LabelledScene(
        ls.identifier + " mirrored",
        Scene(
            tuple(Entity(e.id, e.x, -e.y, -e.yaw, e.vx, -e.vy) for e in sc.humans),
            tuple(Entity(e.id, e.x, -e.y, -e.yaw, e.vx, -e.vy) for e in sc.objects),
            sc.interactions,
            sc.room * flip,
            sc.predicted,
        ),
        ls.score,
    )


def poses_array(poses: Sequence[Sequence[float]] | NDArray[np.float64]) -> NDArray[np.float64]:
    """Validate candidate robot poses: an array (P, 3) of x [m], y [m], yaw [rad]."""
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise SceneError(f"poses must have shape (P, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError("poses contain NaN or inf")
    return arr
