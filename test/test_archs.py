"""The comparison architectures (`sngnn_ros.core.archs`): layers against PyTorch Geometric with
the same weights, and every registered model through checkpoints, the costmap engine and
one epoch of training on the SocNav1 fixture.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch
from harness import LazyModule

from sngnn_ros.core.archs import ARCHS, ArchConfig, GCNLayer, GGNNLayer, RGCNLayer, make_config
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.graph import EDGE_TYPES, build_topology, featurize
from sngnn_ros.core.model import ARCHITECTURES, build_model, load_checkpoint, save_checkpoint
from sngnn_ros.core.scene import LabelledScene, mirror, points_in_polygon
from sngnn_ros.offline.data import GraphSet
from sngnn_ros.offline.train import TrainConfig, train

pyg_nn = LazyModule("torch_geometric.nn", reason="needs torch-geometric (test extra)")

ATOL = 1e-5
R = len(EDGE_TYPES)


def random_graph(
    rng: np.random.Generator, n: int, p: float, loops: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """Random directed edges (no duplicates), with or without a self-loop on every node."""
    adj = rng.random((n, n)) < p
    if loops:
        np.fill_diagonal(adj, True)
    src, dst = np.nonzero(adj)
    return torch.from_numpy(src), torch.from_numpy(dst)


GRAPHS = [(1, 0.0, True), (7, 0.4, True), (40, 0.1, True), (25, 0.9, True), (15, 0.2, False)]


# ------------------------------------------------------------------ layers vs PyG
@pytest.mark.parametrize(("w_in", "w_out"), [(24, 16), (5, 1), (9, 33)])
def test_gcn_layer_equals_pyg_gcnconv(w_in, w_out):
    rng = np.random.default_rng(w_in)
    torch.manual_seed(w_out)
    layer = GCNLayer(w_in, w_out)
    conv = pyg_nn.GCNConv(w_in, w_out, add_self_loops=False, normalize=True, bias=True)
    with torch.no_grad():
        layer.bias.normal_()
        assert conv.lin.weight.shape == layer.weight.T.shape
        conv.lin.weight.copy_(layer.weight.T)
        conv.bias.copy_(layer.bias)
    for n, p, loops in GRAPHS:
        src, dst = random_graph(rng, n, p, loops)
        x = torch.randn(n, w_in)
        with torch.no_grad():
            ours, ref = layer(x, src, dst), conv(x, torch.stack([src, dst]))
        assert ours.shape == (n, w_out)
        torch.testing.assert_close(ours, ref, atol=ATOL, rtol=1e-5)


@pytest.mark.parametrize("bases", [0, 3])
@pytest.mark.parametrize(("w_in", "w_out"), [(24, 16), (6, 1)])
def test_rgcn_layer_equals_pyg_rgcnconv(w_in, w_out, bases):
    rng = np.random.default_rng(w_in + bases)
    torch.manual_seed(w_out)
    layer = RGCNLayer(w_in, w_out, R, bases)
    conv = pyg_nn.RGCNConv(w_in, w_out, num_relations=R, num_bases=bases or None,
                           aggr="mean", root_weight=True, bias=True)
    with torch.no_grad():
        layer.bias.normal_()
    conv.load_state_dict(layer.state_dict())  # same names and shapes: weight, (comp,) root, bias
    for n, p, loops in GRAPHS:
        src, dst = random_graph(rng, n, p, loops)
        etype = torch.from_numpy(rng.integers(0, R - 2, len(src)))  # relations 6, 7 unused
        x = torch.randn(n, w_in)
        with torch.no_grad():
            ours, ref = layer(x, src, dst, etype), conv(x, torch.stack([src, dst]), etype)
        assert ours.shape == (n, w_out)
        torch.testing.assert_close(ours, ref, atol=ATOL, rtol=1e-5)


@pytest.mark.parametrize(("w_in", "width", "steps"), [(24, 24, 3), (5, 12, 1), (24, 40, 2)])
def test_ggnn_layer_one_type_equals_pyg_gatedgraphconv(w_in, width, steps):
    rng = np.random.default_rng(width)
    torch.manual_seed(steps)
    layer = GGNNLayer(width, steps, relations=1)
    conv = pyg_nn.GatedGraphConv(width, steps, aggr="add")
    with torch.no_grad():
        assert conv.weight.shape == layer.weight[:, 0].shape
        conv.weight.copy_(layer.weight[:, 0])
        conv.rnn.load_state_dict(layer.gru.state_dict())
    for n, p, loops in GRAPHS:
        src, dst = random_graph(rng, n, p, loops)
        x = torch.randn(n, w_in)
        with torch.no_grad():
            ours = layer(x, src, dst, torch.zeros_like(src))
            ref = conv(x, torch.stack([src, dst]))
        assert ours.shape == (n, width)
        torch.testing.assert_close(ours, ref, atol=ATOL, rtol=1e-5)


def test_ggnn_typed_messages():
    """Equal per-type weights = the untyped layer; different ones change the output."""
    rng = np.random.default_rng(0)
    src, dst = random_graph(rng, 20, 0.3)
    etype = torch.from_numpy(rng.integers(0, R, len(src)))
    x = torch.randn(20, 10)
    one, typed = GGNNLayer(16, 2, 1), GGNNLayer(16, 2, R)
    typed.gru.load_state_dict(one.gru.state_dict())
    with torch.no_grad():
        typed.weight.copy_(one.weight.expand_as(typed.weight))
        torch.testing.assert_close(typed(x, src, dst, etype),
                                   one(x, src, dst, torch.zeros_like(src)), atol=ATOL, rtol=0)
        typed.weight[:, 4].mul_(3.0)
        assert not torch.allclose(typed(x, src, dst, etype), one(x, src, dst, 0 * src), atol=1e-3)


def test_relational_layers_reject_bad_edge_types():
    src, dst = random_graph(np.random.default_rng(1), 5, 0.5)
    x = torch.randn(5, 4)
    with pytest.raises(ValueError, match="edge types"):
        RGCNLayer(4, 3, R)(x, src, dst, torch.full_like(src, -1))
    with pytest.raises(ValueError, match="edge types"):
        GGNNLayer(4, 1, 2)(x, src, dst, torch.full_like(src, 2))
    with pytest.raises(ValueError, match="width"):
        GGNNLayer(3, 1, 1)(x, src, dst, 0 * src)


def test_config_plans():
    stacked = ArchConfig(arch="rgcn_gat_stacked", hidden=30, heads=4, layers=5).plan()
    assert [k for k, _, _ in stacked] == ["rgcn"] * 3 + ["gat"] * 2
    assert [w for _, _, w in stacked] == [30, 30, 30, 28, 1]  # GAT widths: multiples of heads
    inter = ArchConfig(arch="rgcn_gat_interleaved", hidden=32, heads=2, layers=4).plan()
    assert [k for k, _, _ in inter] == ["rgcn", "gat", "rgcn", "gat"]
    dec = ArchConfig(arch="rgcn_gat_decreasing", hidden=64, heads=2, layers=4).plan()
    assert [w for _, _, w in dec] == [64, 43, 22, 1] and [w for _, w, _ in dec][0] == 24
    assert ArchConfig(transform=1).relations == 1 and ArchConfig(transform=2).relations == R
    with pytest.raises(ValueError):
        ArchConfig(arch="ggnn", hidden=16)  # narrower than the 24 input features
    with pytest.raises(ValueError):
        ArchConfig(arch="nope")


# ------------------------------------------------------------------ registered models
MODEL_CASES = [(a, t) for a in ("gat", *ARCHS) for t in (1, 2)]


def small_model(arch: str, transform: int, scenes: list[LabelledScene]) -> torch.nn.Module:
    """A small random model with the fixture's input statistics and non-zero biases."""
    torch.manual_seed(MODEL_CASES.index((arch, transform)))
    hidden = 12 if arch == "gat" else 24  # gat: units per head
    model = build_model(make_config(arch, hidden=hidden, heads=2, layers=3, transform=transform))
    mean, std = GraphSet(scenes, transform).feature_stats()
    with torch.no_grad():
        model.feat_mean.copy_(mean)
        model.feat_std.copy_(std)
        for name, p in model.named_parameters():
            if name.endswith("bias"):
                p.normal_(0.0, 0.1)
    return model.eval()


def output_layer_scale(model: torch.nn.Module, c: float, bias: float) -> None:
    """Scale the output layer's result by c and set its bias (attention kept unchanged)."""
    last = model.readout if hasattr(model, "readout") else model.layers[-1]
    with torch.no_grad():
        for name, p in last.named_parameters():
            if name in ("weight", "root"):
                p.mul_(c)
            elif name in ("att_src", "att_dst"):
                p.div_(c)
        last.bias.fill_(bias)


def room_poses(ls: LabelledScene, rng: np.random.Generator, n: int) -> np.ndarray:
    room = ls.scene.room
    pts = rng.uniform(room.min(axis=0), room.max(axis=0), size=(40 * n, 2))
    pts = pts[points_in_polygon(pts, room)][:n]
    return np.hstack([pts, rng.uniform(-math.pi, math.pi, size=(len(pts), 1))])


def raw_outputs(model: torch.nn.Module, ls: LabelledScene, poses: np.ndarray) -> np.ndarray:
    """Unclamped output at each pose, one graph per pass."""
    topo = build_topology(ls.scene, model.config.transform)
    x = torch.from_numpy(featurize(topo, poses))  # (N, P, F)
    src, dst, et = (torch.from_numpy(a) for a in (topo.src, topo.dst, topo.edge_type))
    robot = torch.zeros(1, dtype=torch.long)
    with torch.no_grad():
        return np.array([float(model(x[:, i], src, dst, robot, et)) for i in range(len(poses))])


@pytest.mark.slow  # a second or more per architecture; up to 17 s on a busy machine
@pytest.mark.parametrize(("arch", "transform"), MODEL_CASES)
def test_model_shape_checkpoint_engine(arch, transform, fixture_scenes, tmp_path):
    scenes = fixture_scenes[::12]  # 5 scenes: large, empty, linked ones
    model = small_model(arch, transform, fixture_scenes)
    assert model.ARCH == arch and ARCHITECTURES[arch][1] is type(model)
    b = GraphSet(scenes, transform).batch(list(range(len(scenes))))
    with torch.no_grad():
        out = model(b.x, b.src, b.dst, b.robot, b.edge_type)
    assert out.shape == (len(scenes),) and torch.isfinite(out).all()
    # calibrate so the 0..1 scores are mostly not clamped (else the engine check is vacuous)
    rng = np.random.default_rng(3)
    poses = [room_poses(ls, rng, 10) for ls in scenes]
    output_layer_scale(model, 1.0, 0.0)
    raw = np.concatenate([raw_outputs(model, ls, p) for ls, p in zip(scenes, poses, strict=True)])
    output_layer_scale(model, 0.25 / max(float(raw.std()), 1e-6), 0.0)
    raw = np.concatenate([raw_outputs(model, ls, p) for ls, p in zip(scenes, poses, strict=True)])
    output_layer_scale(model, 1.0, 0.5 - float(np.median(raw)))

    path = tmp_path / f"{arch}.pt"
    save_checkpoint(model, path, {"test": True})
    loaded, meta = load_checkpoint(path)
    assert type(loaded) is type(model) and loaded.config == model.config and meta == {"test": True}
    with torch.no_grad():
        torch.testing.assert_close(loaded(b.x, b.src, b.dst, b.robot, b.edge_type),
                                   model(b.x, b.src, b.dst, b.robot, b.edge_type))

    est = ComplianceEstimator(loaded, chunk=7)  # several chunks per scene
    scores = []
    for ls, p in zip(scenes, poses, strict=True):
        fast = est.score(ls.scene, p)
        np.testing.assert_allclose(fast, est.score_reference(ls.scene, p), atol=ATOL, rtol=0)
        scores.append(fast)
    scores = np.concatenate(scores)
    assert ((scores > 0) & (scores < 1)).mean() > 0.5 and scores.std() > 1e-3


@pytest.mark.parametrize(("arch", "transform"), MODEL_CASES)
def test_one_epoch_lowers_training_loss(arch, transform, fixture_scenes):
    train_scenes, dev_scenes = fixture_scenes[40:], fixture_scenes[:40]
    hidden = 12 if arch == "gat" else 24
    config = make_config(arch, hidden=hidden, heads=2, layers=3, transform=transform)
    cfg = TrainConfig(epochs=1, batch_size=4, lr=2e-3, mirror=True, threads=1, ema=0.0, seed=1)
    torch.manual_seed(cfg.seed)  # train() builds its model right after this same seeding
    before = build_model(config)
    data = GraphSet(train_scenes + [mirror(s) for s in train_scenes], transform)  # as train()
    mean, std = data.feature_stats()
    before.feat_mean.copy_(mean)
    before.feat_std.copy_(std)
    model, info = train(train_scenes, dev_scenes, config, cfg, log=io.StringIO())
    assert info["epochs_run"] == 1 and type(model).ARCH == arch
    assert raw_mse(model, data) < raw_mse(before, data)


def raw_mse(model: torch.nn.Module, data: GraphSet) -> float:
    """The training loss: MSE of the unclamped output over the whole set."""
    b = data.batch(list(range(len(data))))
    with torch.no_grad():
        return float(torch.mean((model(b.x, b.src, b.dst, b.robot, b.edge_type) - b.y) ** 2))
