"""Costmap maths, the batched engine against the per-pose loop, and checkpoint handling."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sngnn_ros.core import engine
from sngnn_ros.core.costmap import (
    UNKNOWN,
    Costmap,
    GridGeometry,
    HeadingPolicy,
    compliance_to_cost,
    compute_costmap,
)
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.model import GAT, CheckpointError, GATConfig, load_checkpoint, save_checkpoint
from sngnn_ros.core.scene import Entity, Scene, SceneError

ROOM = [(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)]
# the engine's two ways of running a layer's attention step (see engine.py)
BACKENDS = [
    "torch",
    pytest.param("c", marks=pytest.mark.skipif(
        engine._gat_kernel is None, reason="sngnn_ros._gat_kernel not built (no C compiler)")),
]


@pytest.fixture(scope="module")
def shipped(shipped_model_path):
    return ComplianceEstimator.load(shipped_model_path)


def random_gat(seed: int, **kw) -> GAT:
    torch.manual_seed(seed)
    m = GAT(GATConfig(**kw))
    with torch.no_grad():
        for p in m.parameters():
            p.normal_(0.0, 0.25)
        m.layers[-1].weight.mul_(0.2)
        m.layers[-1].bias.fill_(0.5)
        m.feat_mean.uniform_(-0.5, 0.5)
        m.feat_std.uniform_(1.0, 3.0)
    return m.eval()


def random_poses(rng: np.random.Generator, n: int, half: float) -> np.ndarray:
    """n poses uniform in [-half, half]² with any heading."""
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            rng.uniform(-math.pi, math.pi, n)])


# ---------------------------------------------------------------- grid geometry
def test_grid_cell_centres_row_major():
    g = GridGeometry(origin_x=1.0, origin_y=-2.0, resolution=0.5, width=3, height=2)
    c = g.cell_centres()
    assert c.shape == (6, 2)
    assert tuple(c[0]) == (1.25, -1.75)  # cell (0, 0): corner + half a cell
    assert tuple(c[1]) == (1.75, -1.75)  # next column first (row-major)
    assert tuple(c[3]) == (1.25, -1.25)  # row 1
    assert g.cell_of(1.3, -1.3) == (1, 0)
    assert g.cell_of(0.9, -1.3) is None


def test_centred_grid():
    g = GridGeometry.centred(2.0, 3.0, 8.0, 4.0, 0.1)
    assert (g.width, g.height) == (80, 40)
    assert g.origin_x == pytest.approx(-2.0) and g.origin_y == pytest.approx(1.0)


def test_grid_room_mask_is_the_even_odd_rule_cell_for_cell() -> None:
    """GridGeometry.inside (scanlines) agrees with points_in_polygon on every cell centre:
    convex and concave rooms, many vertices, vertices and edges exactly on cell centres."""
    from sngnn_ros.core.scene import points_in_polygon

    rng = np.random.default_rng(4)
    g = GridGeometry.centred(0.0, 0.0, 8.0, 6.0, 0.1)
    rooms = [np.array([(-2.05, -1.05), (2.05, -1.05), (2.05, 1.05), (-2.05, 1.05)]),
             np.array([(-3, -2), (3, -2), (3, 2), (0, 0), (-3, 2)], dtype=float),  # concave
             np.array([(-0.05, -5), (0.05, 5), (4.05, 0.05)])]  # on centres, beyond the grid
    for n in (7, 40, 100):  # star-shaped, strongly concave rooms
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(0.5, 4.0, n)
        rooms.append(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
    for room in rooms:
        closed = np.vstack([room, room[:1]])
        want = points_in_polygon(g.cell_centres(), closed)
        assert np.array_equal(g.inside(closed), want)
        assert 0 < want.sum() < g.n_cells
@pytest.mark.parametrize("kw", [dict(resolution=0.0), dict(width=0), dict(origin_x=math.nan)])
def test_bad_grid_rejected(kw):
    args = dict(origin_x=0.0, origin_y=0.0, resolution=0.1, width=10, height=10) | kw
    with pytest.raises(SceneError):
        GridGeometry(**args)


def test_compliance_to_cost():
    assert compliance_to_cost(np.array([1.0, 0.0, 0.5, 1.7, -0.2, 0.994])).tolist() == [
        0, 100, 50, 0, 100, 1]


def test_a_cost_exponent_keeps_the_high_costs_and_lowers_the_low_ones():
    grid = GridGeometry(0.0, 0.0, 1.0, 4, 1)
    comp = np.array([[0.0, 0.5, 0.9, np.nan]], np.float32)
    inside = np.array([[True, True, True, False]])
    cm = Costmap(grid, comp, np.array([[100, 50, 10, -1]], np.int8), inside)
    assert cm.shaped(1.0) is cm
    assert cm.shaped(2.0).cost.tolist() == [[100, 25, 1, -1]]  # outside kept
    assert cm.shaped(0.5).cost.tolist() == [[100, 71, 32, -1]]
    assert cm.shaped(2.0).capped(99).cost.tolist() == [[99, 25, 1, -1]]
    assert cm.shaped(2.0).compliance is cm.compliance  # the scores are the network's
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="exponent"):
            cm.shaped(bad)


def test_the_disturbing_shape_is_the_chance_a_rater_labels_the_pose_below_the_middle():
    """Phi((0.5 - c) / 0.126): half at the scale's middle, symmetric about it, almost all
    where the network scores 0.14 (between two talking people), almost none at 0.8."""
    c = np.array([0.0, 0.14, 0.3, 0.5, 0.7, 0.8, 1.0])
    assert compliance_to_cost(c, 1.0, "disturbing").tolist() == [100, 100, 94, 50, 6, 1, 0]
    sd = math.sqrt(0.0158)
    for v in (0.35, 0.45, 0.62):
        want = 100 * 0.5 * (1 + math.erf((0.5 - v) / (sd * math.sqrt(2))))
        assert compliance_to_cost(np.array([v]), 1.0, "disturbing")[0] == round(want)
    grid = GridGeometry(0.0, 0.0, 1.0, 3, 1)
    cm = Costmap(grid, np.array([[0.3, 0.5, 0.9]], np.float32),
                 np.array([[70, 50, 10]], np.int8), np.ones((1, 3), bool))
    assert cm.shaped(1.0, "disturbing").cost.tolist() == [[94, 50, 0]]
    assert cm.shaped(2.0, "disturbing").cost.tolist() == [[89, 25, 0]]
    with pytest.raises(ValueError, match="shape"):
        cm.shaped(1.0, "steep")


def test_headings():
    h = HeadingPolicy.around(4, "mean")
    assert h.yaws == pytest.approx((0, math.pi / 2, math.pi, 3 * math.pi / 2))
    with pytest.raises(SceneError):
        HeadingPolicy((math.nan,))
    with pytest.raises(ValueError):
        HeadingPolicy.around(0)


# ------------------------------------------------------------- batched engine
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("act", ["elu", "relu"])
@pytest.mark.parametrize("layers", [2, 3, 4])
def test_engine_equals_per_pose_loop(fixture_scenes, act, layers, backend):
    est = ComplianceEstimator(random_gat(layers, layers=layers, activation=act), chunk=37,
                              backend=backend)
    rng = np.random.default_rng(layers)
    varied = 0
    for ls in fixture_scenes[::6]:
        poses = np.column_stack([rng.uniform(-6, 6, 40), rng.uniform(-6, 6, 40),
                                 rng.uniform(-math.pi, math.pi, 40)])
        fast = est.score(ls.scene, poses)
        ref = est.score_reference(ls.scene, poses)
        np.testing.assert_allclose(fast, ref, atol=1e-5)
        varied += int(np.ptp(ref) > 1e-3 and ((ref > 0) & (ref < 1)).mean() > 0.5)
    assert varied >= 3, "the random model must give unclamped, varying outputs"


@pytest.fixture(params=["avx512", "avx2", "base"])
def forward_level(request):
    """Each build of the C forward this CPU runs (the widest is the default), in turn."""
    kernel = engine._gat_kernel
    if kernel is None:
        pytest.skip("sngnn_ros._gat_kernel not built")
    if request.param not in kernel.forward_levels():
        pytest.skip(f"this CPU or build has no {request.param} forward")
    default = kernel.forward_level()
    kernel.set_forward_level(request.param)
    yield request.param
    kernel.set_forward_level(default)


@pytest.mark.parametrize(("hidden", "heads"), [(7, 3), (24, 2), (40, 2), (16, 5), (1, 1)])
def test_c_forward_any_width_equals_loop(fixture_scenes, hidden, heads, forward_level):
    """The C forward pads each layer's z columns to whole vectors (of the widest build
    this CPU runs) and runs its matmuls in panels of 1 to 4 vectors, in register tiles of
    2 to 8 rows and one tile of the rows left, and computes the attention logits from z
    in 8-float pieces: widths on either side of those edges (21, 48 and 80 z columns,
    1 unit; heads of 7, 24, 40, 16 and 1 units) give the per-pose loop's scores in every
    build, with people in interactions, objects, and a pose on top of a person
    (distance 0: bearing undefined)."""
    est = ComplianceEstimator(random_gat(hidden + heads, hidden=hidden, heads=heads, layers=3),
                              backend="c", workers=1)
    rng = np.random.default_rng(hidden)
    for ls in fixture_scenes[::9]:
        poses = random_poses(rng, 70, 6.0)
        if ls.scene.humans:
            h = ls.scene.humans[0]
            poses[0] = (h.x, h.y, 0.3)
        np.testing.assert_allclose(est.score(ls.scene, poses),
                                   est.score_reference(ls.scene, poses), atol=1e-5)


@pytest.mark.parametrize(("hidden", "heads"), [(24, 2), (40, 2), (16, 5), (8, 1)])
def test_layers_in_h_space_equal_the_loop(fixture_scenes, hidden, heads, forward_level,
                                          monkeypatch):
    """A layer with fewer rows out than in (the layer before the robot's, and the robot's)
    runs in h-space where that costs less (kernel.hspace_pays): each row with attention
    projects its own weighted sum of the input rows, head by head. Its scores are the
    per-pose loop's, in every build, and those of the same layers run as any other
    (every input row projected) to float rounding; a scene scored with its nearest
    entities only never runs a layer in h-space."""
    from sngnn_ros.core import kernel as ckernel

    model = random_gat(hidden * heads, hidden=hidden, heads=heads, layers=4)
    est = ComplianceEstimator(model, backend="c", workers=1)
    rng = np.random.default_rng(heads)
    used = 0
    for ls in fixture_scenes[::6]:
        plan = est.plan(ls.scene)
        used += int((plan.kernel.meta[:, 13] > 0).sum())
        poses = random_poses(rng, 50, 6.0)
        got = est.score_plan(plan, poses)
        np.testing.assert_allclose(got, est.score_reference(ls.scene, poses), atol=1e-5)
        with monkeypatch.context() as m:
            m.setattr(ckernel, "hspace_pays", lambda *a: False)
            z_space = est.plan(ls.scene)
            assert not (z_space.kernel.meta[:, 13] > 0).any()
            np.testing.assert_allclose(got, est.score_plan(z_space, poses), atol=2e-6)
    assert used >= len(fixture_scenes[::6]), "h-space must be used in these scenes"
    crowd = Scene(humans=tuple(Entity(i, float(i % 7) - 3.0, float(i // 7) - 2.0, 0.1 * i)
                               for i in range(30)), room=ROOM)
    assert not (est.plan(crowd).kernel.meta[:, 13] > 0).any()  # nearest 20: a selection


@pytest.mark.parametrize("backend", BACKENDS)
def test_engine_gat_on_transform_2_equals_loop(fixture_scenes, backend):
    """A GAT on the paper's second transform (no interaction nodes: the parties are
    linked directly) runs the same fast path and gives the per-pose loop's scores."""
    est = ComplianceEstimator(random_gat(5, transform=2, hidden=8, layers=3), backend=backend,
                              workers=2)
    rng = np.random.default_rng(5)
    for ls in fixture_scenes[::7]:
        poses = random_poses(rng, 40, 5.0)
        np.testing.assert_allclose(est.score(ls.scene, poses),
                                   est.score_reference(ls.scene, poses), atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_engine_shipped_model_equals_loop(shipped, fixture_scenes, backend):
    est = ComplianceEstimator(shipped.model, backend=backend, chunk=45)
    rng = np.random.default_rng(0)
    for ls in fixture_scenes[::10]:
        poses = random_poses(rng, 60, 5.0)
        np.testing.assert_allclose(est.score(ls.scene, poses),
                                   shipped.score_reference(ls.scene, poses), atol=1e-5)


def test_backend_auto_uses_the_kernel_when_built(shipped):
    assert shipped.backend == ("c" if engine._gat_kernel is not None else "torch")
    with pytest.raises(ValueError, match="backend"):
        ComplianceEstimator(shipped.model, backend="gpu")


def test_engine_at_origin_matches_batched_evaluation(shipped, fixture_scenes):
    from sngnn_ros.offline.evaluate import predict_scenes

    per_scene = np.array([shipped.score(ls.scene, np.zeros((1, 3)))[0] for ls in fixture_scenes])
    np.testing.assert_allclose(per_scene, predict_scenes(shipped, fixture_scenes), atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_engine_chunking_and_empty(shipped, fixture_scenes, backend):
    sc = fixture_scenes[0].scene
    poses = np.column_stack([np.linspace(-3, 3, 501), np.zeros(501), np.zeros(501)])
    a = ComplianceEstimator(shipped.model, chunk=7, backend=backend).score(sc, poses)
    b = ComplianceEstimator(shipped.model, chunk=10000, backend=backend).score(sc, poses)
    np.testing.assert_allclose(a, b, atol=1e-6)
    assert shipped.score(sc, np.zeros((0, 3))).shape == (0,)
    with pytest.raises(SceneError):
        shipped.score(sc, [[0.0, math.nan, 0.0]])


# ------------------------------------------------------------ shipped behaviour
def test_shipped_model_costs_more_next_to_a_person(shipped):
    """A person facing the robot's cell: standing on top of them is bad, far away fine."""
    sc = Scene(humans=(Entity(1, 0.0, 0.0, 0.0),), room=ROOM)
    near, far = shipped.score(sc, [[0.4, 0.0, math.pi], [3.5, 3.5, math.pi]])
    assert near < 0.5 < far
    assert far - near > 0.3


def test_shipped_model_front_of_person_worse_than_behind(shipped):
    sc = Scene(humans=(Entity(1, 0.0, 0.0, 0.0),), room=ROOM)  # faces +x
    front, behind = shipped.score(sc, [[1.0, 0.0, math.pi], [-1.0, 0.0, 0.0]])
    assert front < behind


@pytest.mark.parametrize("gap", [1.2, 1.6, 2.0])
def test_shipped_model_between_interacting_people_costs_more_than_beside(shipped, gap):
    """Two people face to face, `gap` apart, in a conversation (both ways): the spot
    between them (gap / 2 from each) costs more than the spots the same distance beside
    each of them (perpendicular to the line joining them), worst of 8 headings; and it
    is the interaction that does it: between the same two people who do not interact
    the same spot is more compliant, by at least a quarter where the two alone leave it
    some room (above 0.12; at a 1.2 m gap the shipped model scores it 0.100 alone, cost
    90, and 0.094 in conversation: the people alone make it all but lethal)."""
    from sngnn_ros.core.scene import Interaction

    d = gap / 2
    people = (Entity(1, -d, 0.0, 0.0), Entity(2, d, 0.0, math.pi))
    talking = Scene(humans=people, interactions=(Interaction(1, 2), Interaction(2, 1)),
                    room=ROOM)
    yaws = np.linspace(-math.pi, math.pi, 8, endpoint=False)

    def worst(sc: Scene, x: float, y: float) -> float:
        return float(shipped.score(sc, np.column_stack([np.full(8, x), np.full(8, y),
                                                        yaws])).min())

    between = worst(talking, 0.0, 0.0)
    beside = [worst(talking, px, py) for px in (-d, d) for py in (-d, d)]
    assert between < min(beside) - 0.1, (between, beside)
    alone = worst(Scene(humans=people, room=ROOM), 0.0, 0.0)
    assert between < alone, (between, alone)
    if alone > 0.12:
        assert between < 0.8 * alone, (between, alone)
    else:
        assert gap < 1.5, "the two alone make the spot between them all but lethal"


def test_empty_room_is_compliant(shipped):
    sc = Scene(room=ROOM)
    assert shipped.score(sc, [[0.0, 0.0, 0.0]])[0] > 0.85


def test_costmap_outside_policy_and_geometry(shipped):
    sc = Scene(humans=(Entity(1, 0.0, 0.0, 0.0),), room=[(-1, -1), (1, -1), (1, 1), (-1, 1)])
    g = GridGeometry.centred(0.0, 0.0, 4.0, 4.0, 0.25)
    cm = compute_costmap(shipped, sc, g, HeadingPolicy.fixed(0.0))
    assert cm.cost.shape == (16, 16) and cm.cost.dtype == np.int8
    assert (cm.cost[~cm.inside] == UNKNOWN).all()
    assert cm.inside.sum() == 64  # 2 m x 2 m room at 0.25 m
    assert ((cm.cost[cm.inside] >= 0) & (cm.cost[cm.inside] <= 100)).all()
    assert np.isnan(cm.compliance[~cm.inside]).all()
    lethal = compute_costmap(shipped, sc, g, HeadingPolicy.fixed(0.0), outside=100)
    assert (lethal.cost[~lethal.inside] == 100).all()
    with pytest.raises(ValueError):
        compute_costmap(shipped, sc, g, HeadingPolicy.fixed(0.0), outside=101)


def test_costmap_values_equal_engine_scores(shipped, fixture_scenes):
    ls = fixture_scenes[1]
    g = GridGeometry.centred(0.0, 0.0, 6.0, 6.0, 0.5)
    cm = compute_costmap(shipped, ls.scene, g, HeadingPolicy.fixed(0.3))
    centres = g.cell_centres()[cm.inside.ravel()]
    direct = shipped.score(ls.scene, np.column_stack([centres, np.full(len(centres), 0.3)]))
    np.testing.assert_allclose(cm.compliance[cm.inside], direct, atol=1e-6)


def test_costmap_heading_aggregates(shipped, fixture_scenes):
    ls = fixture_scenes[2]
    g = GridGeometry.centred(0.0, 0.0, 4.0, 4.0, 0.5)
    yaws = HeadingPolicy.around(4, "min").yaws
    per = [compute_costmap(shipped, ls.scene, g, HeadingPolicy.fixed(y)).compliance for y in yaws]
    worst = compute_costmap(shipped, ls.scene, g, HeadingPolicy.around(4, "min")).compliance
    mean = compute_costmap(shipped, ls.scene, g, HeadingPolicy.around(4, "mean")).compliance
    inside = ~np.isnan(worst)
    np.testing.assert_allclose(worst[inside], np.min(per, 0)[inside], atol=1e-6)
    np.testing.assert_allclose(mean[inside], np.mean(per, 0)[inside], atol=1e-6)


# ------------------------------------------------------------------ checkpoints
def test_checkpoint_round_trip(tmp_path):
    m = random_gat(1, hidden=8, heads=3, layers=3)
    p = tmp_path / "m.pt"
    save_checkpoint(m, p, {"note": "x"})
    m2, meta = load_checkpoint(p)
    assert meta == {"note": "x"} and m2.config == m.config
    for a, b in zip(m.state_dict().values(), m2.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_missing_and_corrupt_checkpoints(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(bad)
    torch.save({"format": "something/else"}, bad)
    with pytest.raises(CheckpointError, match="not a"):
        load_checkpoint(bad)


def test_incompatible_checkpoint(tmp_path):
    m = random_gat(2, hidden=8)
    p = tmp_path / "m.pt"
    save_checkpoint(m, p)
    payload = torch.load(p, weights_only=True)
    payload["config"]["hidden"] = 16  # shapes no longer match
    torch.save(payload, p)
    with pytest.raises(CheckpointError, match="shape"):
        load_checkpoint(p)
    payload["config"]["hidden"] = 8
    payload["features"] = payload["features"][:-1]
    torch.save(payload, p)
    with pytest.raises(CheckpointError, match="feature schema"):
        load_checkpoint(p)


def test_worker_pool_matches_sequential_and_is_thread_safe(shipped, fixture_scenes):
    import threading

    sc = fixture_scenes[4].scene
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-4, 4, 1300), rng.uniform(-4, 4, 1300),
                             rng.uniform(-math.pi, math.pi, 1300)])
    seq = ComplianceEstimator(shipped.model, chunk=100, workers=1).score(sc, poses)
    pooled = ComplianceEstimator(shipped.model, chunk=100, workers=2)
    np.testing.assert_allclose(pooled.score(sc, poses), seq, atol=1e-6)
    # two callers at once (the node's map timer and its service) share the pool
    plan = pooled.plan(sc)
    out: dict[int, np.ndarray] = {}

    def call(k: int) -> None:
        out[k] = pooled.score_plan(plan, poses[k::2])

    threads = [threading.Thread(target=call, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_allclose(out[0], seq[0::2], atol=1e-6)
    np.testing.assert_allclose(out[1], seq[1::2], atol=1e-6)
    with pytest.raises(ValueError):
        ComplianceEstimator(shipped.model, workers=0)


@pytest.mark.skipif(engine._gat_kernel is None, reason="sngnn_ros._gat_kernel not built")
def test_the_c_forward_reads_and_writes_whole_cache_lines(shipped):
    """The weights and every thread's workspace start a cache line: from a base
    numpy leaves 16-byte aligned, the same map took up to 1.4x as long."""
    from sngnn_ros.core.kernel import ALIGN, aligned_empty

    for n in (1, 15, 16, 1000, 123_457):
        a = aligned_empty(n)
        assert a.size == n and a.dtype == np.float32 and a.ctypes.data % ALIGN == 0
    est = ComplianceEstimator(shipped.model, workers=1)
    assert est._kweights is not None and est._kweights.pool.ctypes.data % ALIGN == 0
    for n in (100, 10_000, 1_000_000):  # grown, then reused
        assert est._workspace(n).ctypes.data % ALIGN == 0
    # the pool still holds the model: the packed weights give the loop's scores
    sc = Scene(humans=(Entity(1, 1.0, 0.0, math.pi),), room=ROOM)
    poses = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.0]])
    np.testing.assert_allclose(est.score(sc, poses), est.score_reference(sc, poses), atol=1e-5)


def test_the_c_forward_refuses_rows_its_vectors_do_not_tile(shipped):
    """The weights are padded to the widest build's vector, which every build the CPU
    runs reads: a layer's z columns only (the shipped hidden layers' 48, not their 52
    with the attention logits as 56 or 64), and at least C8 = C rounded up to 8 past
    the last head's start, which the logits read. Weights padded to a narrower vector
    would be read past their rows, so the call refuses them and changes nothing."""
    from sngnn_ros.core.kernel import KernelWeights

    kernel = engine._gat_kernel
    if kernel is None:
        pytest.skip("sngnn_ros._gat_kernel not built")
    lanes = kernel.pad_floats()
    est = ComplianceEstimator(shipped.model, workers=1)
    for fl, zpad in zip(est._layers, est._kweights.zpad, strict=True):
        c8 = -(-fl.units // 8) * 8
        assert zpad == -(-max(fl.heads * fl.units, (fl.heads - 1) * fl.units + c8) // lanes) * lanes
    assert est._kweights.zpad[0] == 48  # 2 heads x 24 units: whole vectors of 8 and of 16
    if lanes == 4:
        pytest.skip("the widest build here has 4-float vectors: every padding tiles")
    # a width that needs the padding at this CPU's vector (the shipped ones may not)
    for heads, hidden in ((1, 24), (2, 3), (2, 24)):
        model = random_gat(heads + hidden, hidden=hidden, heads=heads, layers=2)
        wide = ComplianceEstimator(model, workers=1)
        narrow = KernelWeights.pack(wide._layers, wide.config.activation, lanes // 2)
        if any(s % lanes for s in narrow.zpad):
            break
    else:
        pytest.fail("no width here needs the padding")
    sc = Scene(humans=(Entity(1, 1.0, 0.0, math.pi),), room=ROOM)
    plan = wide.plan(sc)
    out = np.full(1, 7.0, dtype=np.float32)
    with pytest.raises(ValueError, match="inconsistent sizes of layer"):
        engine.ckernel.forward(kernel, narrow, plan.kernel, np.zeros((1, 3)), out,
                               engine.ckernel.aligned_empty(plan.kernel.workspace))
    assert out[0] == 7.0
    # the same call with the weights it packed itself runs
    engine.ckernel.forward(kernel, wide._kweights, plan.kernel, np.zeros((1, 3)), out,
                           engine.ckernel.aligned_empty(plan.kernel.workspace))
    assert out[0] != 7.0


def test_an_engine_made_for_a_narrower_build_pads_as_that_cpu_would(shipped, fixture_scenes):
    """After set_forward_level (sngnn bench --kernel-level), a new engine packs its
    weights to that build's vector, as a CPU whose widest build it is would (an AVX2
    CPU: 8 floats, not the 16 of an AVX-512 one), and scores what the default engine
    scores, bit for bit (padding adds zero columns, each sum keeps its order); the
    builds that vector is too narrow for refuse those weights."""
    kernel = engine._gat_kernel
    if kernel is None or len(kernel.forward_levels()) < 3:
        pytest.skip("needs a CPU with two vector builds besides the 4-float one")
    default, narrow = kernel.forward_levels()[0], kernel.forward_levels()[1]
    rng = np.random.default_rng(8)
    sc, poses = fixture_scenes[3].scene, random_poses(rng, 120, 4.0)
    want = shipped.score(sc, poses)
    try:
        kernel.set_forward_level(narrow)
        lanes = kernel.pad_floats()
        est = ComplianceEstimator(shipped.model, workers=1)
        assert lanes < 16 and est._kweights.zpad[-1] == lanes  # the 1-unit last layer
        np.testing.assert_array_equal(est.score(sc, poses), want)
        kernel.set_forward_level(default)
        with pytest.raises(ValueError, match="inconsistent sizes"):
            est.score(sc, poses)
    finally:
        kernel.set_forward_level(default)
    assert kernel.pad_floats() == 16


def test_small_passes_run_on_the_engines_single_torch_thread(shipped, fixture_scenes,
                                                             monkeypatch):
    """Torch backend: with workers > 1 no pass runs in the caller's thread, whose torch
    intra-op threads (2 here) stall when another process holds a core; the engine's
    threads run torch on one thread. The scores are the same as the caller's thread
    would give."""
    import threading

    import torch

    sc = fixture_scenes[4].scene
    est = ComplianceEstimator(shipped.model, workers=2, backend="torch")
    plan = est.plan(sc)
    seen: list[tuple[str, int]] = []
    forward = est._forward

    def spy(*args, **kwargs):
        seen.append((threading.current_thread().name, torch.get_num_threads()))
        return forward(*args, **kwargs)

    monkeypatch.setattr(est, "_forward", spy)
    poses = np.array([[0.5, 0.2, 0.1], [1.0, -1.0, 2.0], [-2.0, 0.5, -1.0]])
    sequential = ComplianceEstimator(shipped.model, workers=1, backend="torch")
    for n in (1, 3, 100, 600):  # one pose (the service), small and split passes
        seen.clear()
        got = est.score_plan(plan, np.resize(poses, (n, 3)))
        assert seen and all(name.startswith("sngnn-engine") and threads == 1
                            for name, threads in seen), (n, seen)
        np.testing.assert_allclose(got, sequential.score_plan(plan, np.resize(poses, (n, 3))),
                                   atol=1e-6)


@pytest.mark.skipif(engine._gat_kernel is None, reason="sngnn_ros._gat_kernel not built")
def test_c_passes_share_chunks_between_caller_and_workers(shipped, fixture_scenes,
                                                          monkeypatch):
    """C backend: the caller scores chunks itself (a one-chunk pass never leaves its
    thread) and the pool's threads take the rest from the same queue; every chunk is
    scored once, and the scores equal one thread's."""
    import threading

    sc = fixture_scenes[4].scene
    est = ComplianceEstimator(shipped.model, workers=2, backend="c")
    plan = est.plan(sc)
    seen: list[tuple[str, int]] = []
    forward = est._forward

    def spy(plan, poses, blocks=None):
        seen.append((threading.current_thread().name, len(poses)))
        return forward(plan, poses, blocks)

    monkeypatch.setattr(est, "_forward", spy)
    rng = np.random.default_rng(3)
    sequential = ComplianceEstimator(shipped.model, workers=1, backend="c")
    caller = threading.current_thread().name
    for n in (1, 3, 100, 600, 5000):
        seen.clear()
        poses = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n),
                                 rng.uniform(-3, 3, n)])
        got = est.score_plan(plan, poses)
        assert sum(k for _, k in seen) == n  # each chunk once
        assert {name for name, _ in seen} <= {caller, "sngnn-engine_0", "sngnn-engine_1"}
        if est.chunk_size(plan, n) >= n:
            assert [name for name, _ in seen] == [caller]
        np.testing.assert_array_equal(got, sequential.score_plan(plan, poses))


@pytest.mark.skipif(engine._gat_kernel is None, reason="sngnn_ros._gat_kernel not built")
def test_a_pass_never_waits_for_a_helper_that_has_not_started(shipped, fixture_scenes):
    """C backend: when the pool's threads are all busy (or not woken yet), the caller
    scores every chunk of a pass itself and returns: the helper it asked for is
    cancelled, not waited for (before, the pass waited until a pool thread ran it)."""
    import threading

    sc = fixture_scenes[4].scene
    est = ComplianceEstimator(shipped.model, workers=2, backend="c")
    plan = est.plan(sc)
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(-4, 4, 3000), rng.uniform(-4, 4, 3000),
                             rng.uniform(-3, 3, 3000)])
    assert -(-len(poses) // est.chunk_size(plan, len(poses))) >= 2  # a helper is asked for
    release = threading.Event()
    blockers = [est._executor().submit(release.wait) for _ in range(est.workers)]
    done: list[np.ndarray] = []
    caller = threading.Thread(target=lambda: done.append(est.score_plan(plan, poses)))
    try:
        caller.start()
        caller.join(timeout=60)
        assert done, "the pass waited for a pool thread that was busy"
    finally:
        release.set()
        caller.join()
        for b in blockers:
            b.result()
    np.testing.assert_array_equal(done[0], ComplianceEstimator(shipped.model, workers=1)
                                  .score_plan(plan, poses))


def test_chunk_size_bounds_rows_and_balances_workers(shipped, fixture_scenes):
    """Passes hold at most `chunk` poses and ~CHUNK_ROWS pose-rows; workers get equal shares."""
    sizes = sorted(fixture_scenes, key=lambda ls: len(ls.scene.room) + len(ls.scene.humans))
    small, big = (shipped.plan(ls.scene) for ls in (sizes[0], sizes[-1]))
    for plan in (small, big):
        rows = plan.layers[0].n_in
        for n_poses in (1, 100, 6400, 10_001):
            for workers in (1, 2, 3):
                est = ComplianceEstimator(shipped.model, chunk=1024, workers=workers)
                size = est.chunk_size(plan, n_poses)
                n_chunks = -(-n_poses // size)
                assert 1 <= size <= min(1024, max(n_poses, 1))
                assert size * rows <= max(engine.CHUNK_ROWS, engine.MIN_CHUNK * rows)
                if workers > 1 and n_chunks > 1:
                    assert n_chunks % workers == 0, (n_poses, workers, size)
                # a pass of a few hundred poses is shared by the workers, a tiny one is not
                if workers > 1 and n_poses * rows >= workers * engine.MIN_SPLIT:
                    assert n_chunks >= workers, (n_poses, workers, size)
                if n_poses * rows < engine.MIN_SPLIT * 2 and size * rows <= engine.CHUNK_ROWS:
                    assert n_chunks == 1, (n_poses, workers, size)
    assert ComplianceEstimator(shipped.model, chunk=7).chunk_size(small, 6400) <= 7
