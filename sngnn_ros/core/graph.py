"""The paper's two scene-to-graph transforms, featurised for many robot poses at once.

Both transforms build a topology that depends on the scene only; the node
features depend on the candidate robot pose. A scene evaluated at P poses is
therefore one `Topology` plus a feature tensor of shape (N, P, F): node-major,
so that gathers over nodes read contiguous blocks.

Transform 1 (for GCN/GAT, no edge labels). Nodes, in this order::

    0 robot | 1 room | walls (one per polygon side) | humans | objects | interactions

Directed edges carry information towards the robot (the only node whose
output is read): wall -> room, room -> robot, human -> robot, object -> robot;
an interaction node is linked both ways to each of its two parties; every node
has a self-loop.

Transform 2 (for RGCN/GG-NN, labelled edges): no interaction nodes; the two
parties of an interaction are linked directly, both ways; the label of an edge
is the pair of node types (`EDGE_TYPES`).

Features (F = 24): one-hot node type (6), then per type its own columns, all in
the candidate robot's frame (REP 103), distances in metres, angles as sin/cos:

- human / object: distance, bearing from the robot (sin, cos), the entity's
  orientation relative to the robot's heading (sin, cos);
- room: distance to the closest human (0 with nobody), number of humans (both
  without the predicted positions of walking people, `Scene.predicted`);
- wall: distance to the side's centre, the side's tangent orientation (sin, cos);
- interaction: distance to the midpoint of its parties, orientation of the
  line from the first party to the second (sin, cos).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .scene import Scene, poses_array

NODE_TYPES = ("robot", "room", "wall", "human", "object", "interaction")
ROBOT, ROOM, WALL, HUMAN, OBJECT, INTERACTION = range(6)

FEATURES = (
    "is_robot", "is_room", "is_wall", "is_human", "is_object", "is_interaction",
    "human_dist", "human_bearing_sin", "human_bearing_cos", "human_orient_sin", "human_orient_cos",
    "object_dist", "object_bearing_sin", "object_bearing_cos", "object_orient_sin",
    "object_orient_cos",
    "room_closest_human_dist", "room_n_humans",
    "wall_dist", "wall_orient_sin", "wall_orient_cos",
    "interaction_dist", "interaction_orient_sin", "interaction_orient_cos",
)  # fmt: skip
N_FEATURES = len(FEATURES)
_HUM, _OBJ, _ROOM, _WALL, _INT = 6, 11, 16, 18, 21

# Transform 2 edge labels: (source type - destination type); R = robot, r = room.
EDGE_TYPES = ("w-r", "r-R", "h-R", "o-R", "h-h", "h-o", "o-h", "self")


@dataclass(frozen=True)
class Topology:
    """The pose-independent part of a scene graph.

    Attributes:
        node_type: (N,) int64 index into `NODE_TYPES`.
        src, dst: (E,) int64 directed edges, self-loops included.
        edge_type: (E,) int64 index into `EDGE_TYPES` (transform 2), else all -1.
        transform: 1 or 2.
    """

    node_type: NDArray[np.int64]
    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    edge_type: NDArray[np.int64]
    transform: int
    # geometry needed for the features, in the scene's frame
    ent_xy: NDArray[np.float64]  # (H+O, 2) humans then objects
    ent_yaw: NDArray[np.float64]  # (H+O,)
    n_humans: int
    n_present: int  # humans counted by the room node's features (not `Scene.predicted` ones)
    wall_mid: NDArray[np.float64]  # (W, 2)
    wall_dir: NDArray[np.float64]  # (W,) tangent angle [rad]
    int_ends: NDArray[np.int64]  # (I, 2) indices into ent_xy

    @property
    def n_nodes(self) -> int:
        return int(self.node_type.shape[0])

    @property
    def n_walls(self) -> int:
        return int(self.wall_mid.shape[0])

    @property
    def first_entity(self) -> int:
        return 2 + self.n_walls


def build_topology(scene: Scene, transform: int = 1) -> Topology:
    """Build the graph structure of `scene` (validated first) for transform 1 or 2."""
    if transform not in (1, 2):
        raise ValueError(f"transform must be 1 or 2, got {transform}")
    scene.validate()
    room = scene.room
    seg = np.diff(room, axis=0)
    wall_mid = 0.5 * (room[:-1] + room[1:])
    wall_dir = np.arctan2(seg[:, 1], seg[:, 0])
    n_w = len(wall_mid)
    ents = list(scene.humans) + list(scene.objects)
    n_h, n_o = len(scene.humans), len(scene.objects)
    ent_xy = np.array([(e.x, e.y) for e in ents], dtype=np.float64).reshape(-1, 2)
    ent_yaw = np.array([e.yaw for e in ents], dtype=np.float64)
    index = {e.id: i for i, e in enumerate(ents)}
    inters = scene.unique_interactions()
    int_ends = np.array([(index[it.a], index[it.b]) for it in inters], dtype=np.int64)
    int_ends = int_ends.reshape(-1, 2)

    first_ent = 2 + n_w
    ent_node = first_ent + np.arange(n_h + n_o)
    is_human = np.arange(n_h + n_o) < n_h
    types = [ROBOT, ROOM] + [WALL] * n_w + [HUMAN] * n_h + [OBJECT] * n_o
    src: list[int] = []
    dst: list[int] = []
    etype: list[int] = []

    def link(s: int, d: int, t: int = -1) -> None:
        src.append(s)
        dst.append(d)
        etype.append(t)

    link(ROOM, ROBOT, 1)
    for w in range(n_w):
        link(2 + w, ROOM, 0)
    for i in range(n_h + n_o):
        link(int(ent_node[i]), ROBOT, 2 if is_human[i] else 3)
    if transform == 1:
        first_int = first_ent + n_h + n_o
        types += [INTERACTION] * len(int_ends)
        for k, (a, b) in enumerate(int_ends):
            node = first_int + k
            for end in (a, b):
                link(int(ent_node[end]), node)
                link(node, int(ent_node[end]))
    else:
        for a, b in int_ends:
            na, nb = int(ent_node[a]), int(ent_node[b])
            if is_human[a] and is_human[b]:
                link(na, nb, 4)
                link(nb, na, 4)
            else:
                h, o = (na, nb) if is_human[a] else (nb, na)
                link(h, o, 5)
                link(o, h, 6)
    n = len(types)
    for i in range(n):
        link(i, i, 7 if transform == 2 else -1)
    return Topology(
        node_type=np.array(types, dtype=np.int64),
        src=np.array(src, dtype=np.int64),
        dst=np.array(dst, dtype=np.int64),
        edge_type=np.array(etype, dtype=np.int64),
        transform=transform,
        ent_xy=ent_xy,
        ent_yaw=ent_yaw,
        n_humans=n_h,
        n_present=n_h - scene.predicted,
        wall_mid=wall_mid,
        wall_dir=wall_dir,
        int_ends=int_ends,
    )


def _polar(
    pts: NDArray[np.float64], poses: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Distance [m] and bearing (sin, cos) of `pts` (K, 2) from each pose (P, 3): (K, P) each."""
    dx = pts[:, 0:1] - poses[None, :, 0]
    dy = pts[:, 1:2] - poses[None, :, 1]
    c = np.cos(poses[:, 2])[None]
    s = np.sin(poses[:, 2])[None]
    lx = c * dx + s * dy
    ly = -s * dx + c * dy
    d = np.hypot(lx, ly)
    safe = np.where(d > 1e-12, d, 1.0)
    sin_b = np.where(d > 1e-12, ly / safe, 0.0)
    cos_b = np.where(d > 1e-12, lx / safe, 1.0)
    return d, sin_b, cos_b


def _relative_angle(
    angle: NDArray[np.float64], poses: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """sin and cos of `angle` (K,) minus each pose's yaw: (K, P) each."""
    rel = angle[:, None] - poses[None, :, 2]
    return np.sin(rel), np.cos(rel)


# columns of each node type's own features in the full feature vector
TYPE_COLUMNS: dict[int, tuple[int, ...]] = {
    ROBOT: (),
    ROOM: (_ROOM, _ROOM + 1),
    WALL: tuple(range(_WALL, _WALL + 3)),
    HUMAN: tuple(range(_HUM, _HUM + 5)),
    OBJECT: tuple(range(_OBJ, _OBJ + 5)),
    INTERACTION: tuple(range(_INT, _INT + 3)),
}


def featurize_blocks(
    topo: Topology, poses: NDArray[np.float64] | list
) -> dict[int, NDArray[np.float64]]:
    """Each node type's own feature columns (`TYPE_COLUMNS`) for each pose.

    Returns a dict node type -> (n_type, P, k_type) array; nodes of one type are
    contiguous in the topology's node order (robot, room, walls, humans,
    objects, interactions). The robot has no features beyond its one-hot.
    """
    poses = poses_array(poses)
    n_p = poses.shape[0]
    n_e = topo.ent_xy.shape[0]
    n_h = topo.n_humans
    blocks: dict[int, NDArray[np.float64]] = {ROBOT: np.zeros((1, n_p, 0))}
    ent = np.zeros((n_e, n_p, 5))
    n_present = topo.n_present  # predicted positions do not count for the room
    room = np.zeros((1, n_p, 2))
    room[0, :, 1] = n_present
    if n_e:
        d, sb, cb = _polar(topo.ent_xy, poses)
        so, co = _relative_angle(topo.ent_yaw, poses)
        ent = np.stack([d, sb, cb, so, co], axis=-1)  # (n_e, P, 5)
        if n_present:
            room[0, :, 0] = d[:n_present].min(axis=0)
    blocks[ROOM] = room
    d, _, _ = _polar(topo.wall_mid, poses)
    so, co = _relative_angle(topo.wall_dir, poses)
    blocks[WALL] = np.stack([d, so, co], axis=-1)
    blocks[HUMAN] = ent[:n_h]
    blocks[OBJECT] = ent[n_h:]
    inter = np.zeros((0, n_p, 3))
    if topo.transform == 1 and len(topo.int_ends):
        a = topo.ent_xy[topo.int_ends[:, 0]]
        b = topo.ent_xy[topo.int_ends[:, 1]]
        d, _, _ = _polar(0.5 * (a + b), poses)
        ang = np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])
        so, co = _relative_angle(ang, poses)
        inter = np.stack([d, so, co], axis=-1)
    blocks[INTERACTION] = inter
    return blocks


def featurize(topo: Topology, poses: NDArray[np.float64] | list) -> NDArray[np.float32]:
    """Node features for each candidate robot pose, shape (N, P, F) float32.

    Args:
        topo: from `build_topology`.
        poses: (P, 3) robot poses x [m], y [m], yaw [rad] in the scene's frame.
    """
    blocks = featurize_blocks(topo, poses)
    n_p = blocks[ROBOT].shape[1]
    out = np.zeros((topo.n_nodes, n_p, N_FEATURES), dtype=np.float32)
    out[np.arange(topo.n_nodes), :, topo.node_type] = 1.0
    for t, cols in TYPE_COLUMNS.items():
        rows = np.flatnonzero(topo.node_type == t)
        if len(rows) and cols:
            out[rows[0] : rows[-1] + 1, :, cols[0] : cols[-1] + 1] = blocks[t]
    return out
