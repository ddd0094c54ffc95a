"""SocNav1 scenes as batches of graphs (disjoint unions) for training and evaluation."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from ..core.graph import build_topology, featurize
from ..core.scene import LabelledScene

ORIGIN = np.zeros((1, 3))


@dataclass
class GraphBatch:
    """A disjoint union of graphs.

    Shapes: x (n, F), src/dst/edge_type (E,), robot (B,), y (B,).
    """

    x: Tensor
    src: Tensor
    dst: Tensor
    robot: Tensor
    y: Tensor
    edge_type: Tensor


class GraphSet:
    """Every scene featurised once with the robot at its own origin (SocNav1's frame)."""

    def __init__(self, scenes: Sequence[LabelledScene], transform: int = 1) -> None:
        self.x: list[Tensor] = []
        self.edges: list[Tensor] = []
        ys = []
        for ls in scenes:
            topo = build_topology(ls.scene, transform)
            self.x.append(torch.from_numpy(featurize(topo, ORIGIN)[:, 0, :]))
            self.edges.append(torch.from_numpy(np.stack([topo.src, topo.dst, topo.edge_type])))
            ys.append(ls.score)
        self.y = torch.tensor(ys, dtype=torch.float32)

    def __len__(self) -> int:
        return len(self.x)

    def batch(self, idx: Sequence[int]) -> GraphBatch:
        xs = [self.x[i] for i in idx]
        sizes = torch.tensor([len(x) for x in xs])
        offsets = torch.cumsum(sizes, 0) - sizes
        pairs = zip(idx, offsets.tolist(), strict=True)
        shift = torch.tensor([[1], [1], [0]])  # offset node ids, not edge types
        edges = torch.cat([self.edges[i] + shift * off for i, off in pairs], dim=1)
        return GraphBatch(
            x=torch.cat(xs), src=edges[0], dst=edges[1], robot=offsets, y=self.y[list(idx)],
            edge_type=edges[2],
        )

    def batches(
        self, batch_size: int, rng: np.random.Generator | None = None
    ) -> Iterator[GraphBatch]:
        order = np.arange(len(self)) if rng is None else rng.permutation(len(self))
        for start in range(0, len(self), batch_size):
            yield self.batch(order[start : start + batch_size].tolist())

    def feature_stats(self) -> tuple[Tensor, Tensor]:
        """Mean and std of every feature over all nodes (std floored to avoid /0)."""
        allx = torch.cat(self.x)
        return allx.mean(0), allx.std(0).clamp_min(1e-3)
