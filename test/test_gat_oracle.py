"""Our GAT against an independent oracle: PyTorch Geometric's `GATConv` with the same weights.

Also the batched costmap engine (`ComplianceEstimator.score`) against the
one-graph-per-pass reference (`score_reference`) on real SocNav1 scenes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from harness import LazyModule

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.graph import build_topology, featurize
from sngnn_ros.core.model import GAT, GATConfig, GATLayer
from sngnn_ros.core.scene import LabelledScene, points_in_polygon
from sngnn_ros.offline.data import GraphSet

pyg_nn = LazyModule("torch_geometric.nn", reason="needs torch-geometric (test extra)")

ATOL = 1e-5


def pyg_conv_like(layer: GATLayer) -> torch.nn.Module:
    """A PyG GATConv holding `layer`'s weights (lin.weight is our weight transposed)."""
    in_width = layer.weight.shape[0]
    conv = pyg_nn.GATConv(in_width, layer.units, heads=layer.heads, concat=True,
                          negative_slope=layer.alpha, add_self_loops=False, bias=True)
    with torch.no_grad():
        assert conv.lin.weight.shape == layer.weight.T.shape
        conv.lin.weight.copy_(layer.weight.T)
        conv.att_src.copy_(layer.att_src[None])  # (1, H, C)
        conv.att_dst.copy_(layer.att_dst[None])
        conv.bias.copy_(layer.bias)
    return conv.eval()


def random_graph(rng: np.random.Generator, n: int, p: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Random directed edges (no duplicates) plus a self-loop on every node: src, dst (E,)."""
    adj = rng.random((n, n)) < p
    np.fill_diagonal(adj, True)
    src, dst = np.nonzero(adj)
    return torch.from_numpy(src), torch.from_numpy(dst)


@pytest.mark.parametrize(
    ("in_width", "heads", "units", "alpha"),
    [(24, 2, 32, 0.2), (7, 1, 1, 0.2), (5, 4, 3, 0.1), (64, 3, 8, 0.05)],
)
def test_gat_layer_equals_pyg_gatconv(in_width, heads, units, alpha):
    rng = np.random.default_rng(in_width * 100 + heads)
    torch.manual_seed(in_width + units)
    layer = GATLayer(in_width, heads, units, alpha).eval()
    with torch.no_grad():
        layer.bias.normal_()  # the default init is zero: make the bias count
    conv = pyg_conv_like(layer)
    for n, p in ((1, 0.0), (6, 0.5), (40, 0.1), (25, 0.9)):
        src, dst = random_graph(rng, n, p)
        x = torch.randn(n, in_width) * 2.0
        with torch.no_grad():
            ours = layer(x, src, dst)
            ref = conv(x, torch.stack([src, dst]))
        assert ours.shape == (n, heads * units)
        torch.testing.assert_close(ours, ref, atol=ATOL, rtol=1e-5)
    # the test can fail: a transposed weight (or swapped attention vectors) is caught
    with torch.no_grad():
        conv.att_src.copy_(layer.att_dst[None])
        conv.att_dst.copy_(layer.att_src[None])
        x = torch.randn(12, in_width)
        src, dst = random_graph(rng, 12, 0.5)
        swapped = conv(x, torch.stack([src, dst]))
    if heads * units > 1:
        assert not torch.allclose(layer(x, src, dst), swapped, atol=1e-4)


def pyg_stack_forward(model: GAT, convs, x, src, dst, robot) -> torch.Tensor:
    """The GAT's forward written with PyG layers: standardise, GATConv + activation, read out."""
    act = torch.nn.functional.elu if model.config.activation == "elu" else torch.relu
    h = (x - model.feat_mean) / model.feat_std
    edge_index = torch.stack([src, dst])
    for i, conv in enumerate(convs):
        h = conv(h, edge_index)
        if i < len(convs) - 1:
            h = act(h)
    return h[robot, 0]


def random_gat(seed: int, fixture: list[LabelledScene] | None = None, **kw) -> GAT:
    """A randomly initialised GAT with non-trivial weights, biases and input statistics."""
    torch.manual_seed(seed)
    model = GAT(GATConfig(**kw))
    with torch.no_grad():
        for layer in model.layers:
            layer.bias.normal_(0.0, 0.3)
        if fixture is not None:
            mean, std = GraphSet(fixture).feature_stats()
            model.feat_mean.copy_(mean)
            model.feat_std.copy_(std)
        else:
            model.feat_mean.uniform_(-0.5, 0.5)
            model.feat_std.uniform_(0.5, 2.0)
    return model.eval()


@pytest.mark.parametrize("activation", ["elu", "relu"])
@pytest.mark.parametrize(("layers", "heads", "hidden"), [(4, 2, 32), (3, 3, 5), (1, 1, 1)])
def test_gat_stack_equals_pyg_stack(fixture_scenes, activation, layers, heads, hidden):
    model = random_gat(layers * 10 + heads, fixture_scenes, layers=layers, heads=heads,
                       hidden=hidden, activation=activation)
    convs = [pyg_conv_like(layer) for layer in model.layers]
    data = GraphSet(fixture_scenes)
    b = data.batch(list(range(0, len(data), 3)))  # a disjoint union of 20 real scene graphs
    assert len(b.robot) == 20 and b.robot[0] == 0
    with torch.no_grad():
        ours = model(b.x, b.src, b.dst, b.robot)
        ref = pyg_stack_forward(model, convs, b.x, b.src, b.dst, b.robot)
    torch.testing.assert_close(ours, ref, atol=ATOL, rtol=1e-5)
    assert ours.std() > 1e-3  # the graphs do not all collapse to one output


# ------------------------------------------------------------ batched engine vs reference
def poses_in_and_out(ls: LabelledScene, rng: np.random.Generator, n: int) -> np.ndarray:
    """n poses inside the room, n outside it, and one on top of each of a few humans."""
    room = ls.scene.room
    lo, hi = room.min(axis=0) - 2.0, room.max(axis=0) + 2.0
    pts = rng.uniform(lo, hi, size=(40 * n, 2))
    inside = points_in_polygon(pts, room)
    chosen = np.vstack([pts[inside][:n], pts[~inside][:n]] +
                       [np.array([[h.x, h.y]]) for h in ls.scene.humans[:3]])
    assert len(chosen) == 2 * n + min(3, len(ls.scene.humans))
    yaw = rng.uniform(-math.pi, math.pi, size=(len(chosen), 1))
    return np.hstack([chosen, yaw])


def scenes_for_engine(fixture_scenes: list[LabelledScene]) -> list[LabelledScene]:
    """The largest scene, one with no humans, ones with human-object and human-human links."""
    by_size = sorted(fixture_scenes, key=lambda s: len(s.scene.humans) + len(s.scene.objects))
    empty = next(s for s in fixture_scenes if not s.scene.humans)
    with_links = [s for s in fixture_scenes if s.scene.interactions][:3]
    return [by_size[-1], empty, *with_links, fixture_scenes[22]]


def raw_outputs(model: GAT, ls: LabelledScene, poses: np.ndarray) -> np.ndarray:
    """Unclamped model output at each pose, one graph per pass (the general forward)."""
    topo = build_topology(ls.scene, model.config.transform)
    x = torch.from_numpy(featurize(topo, poses))  # (N, P, F)
    src, dst = torch.from_numpy(topo.src), torch.from_numpy(topo.dst)
    robot = torch.zeros(1, dtype=torch.long)
    with torch.no_grad():
        return np.array([float(model(x[:, p], src, dst, robot)) for p in range(len(poses))])


def calibrated(model: GAT, scenes: list[LabelledScene], rng: np.random.Generator) -> GAT:
    """Rescale the output layer so raw outputs straddle 0..1 instead of being clamped.

    out = Σ α z + b with z = W h; scaling W by c and the attention vectors by 1/c
    keeps α and scales the output's spread by c.
    """
    last = model.layers[-1]
    with torch.no_grad():
        last.bias.zero_()
        raw = np.concatenate([raw_outputs(model, ls, poses_in_and_out(ls, rng, 8))
                              for ls in scenes])
        c = 0.25 / max(float(np.std(raw)), 1e-6)
        last.weight.mul_(c)
        last.att_src.div_(c)
        last.att_dst.div_(c)
        last.bias.fill_(0.5 - c * float(np.median(raw)))
    return model.eval()


@pytest.mark.parametrize("activation", ["elu", "relu"])
def test_engine_equals_reference_random_gat(fixture_scenes, activation):
    rng = np.random.default_rng(7)
    scenes = scenes_for_engine(fixture_scenes)
    model = calibrated(random_gat(3, fixture_scenes, activation=activation), scenes, rng)
    est = ComplianceEstimator(model, chunk=16)  # several chunks per scene
    scores = []
    for ls in scenes:
        poses = poses_in_and_out(ls, rng, 12)
        fast = est.score(ls.scene, poses)
        ref = est.score_reference(ls.scene, poses)
        np.testing.assert_allclose(fast, ref, atol=ATOL, rtol=0)
        scores.append(fast)
    allscores = np.concatenate(scores)
    unclamped = (allscores > 0.0) & (allscores < 1.0)
    assert unclamped.mean() > 0.5, "outputs mostly clamped: the comparison would be vacuous"
    assert allscores.std() > 0.05


def test_engine_equals_reference_shipped_model(fixture_scenes, shipped_model_path):
    rng = np.random.default_rng(11)
    est = ComplianceEstimator.load(shipped_model_path)
    scores = []
    for ls in scenes_for_engine(fixture_scenes):
        poses = poses_in_and_out(ls, rng, 12)
        fast = est.score(ls.scene, poses)
        np.testing.assert_allclose(fast, est.score_reference(ls.scene, poses), atol=ATOL, rtol=0)
        scores.append(fast)
    assert np.concatenate(scores).std() > 0.05
