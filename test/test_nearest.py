"""Each pose is scored with its nearest people and objects (sngnn_ros.core.nearest).

SocNav1 has at most 20 people and 9 objects in a scene; a crowd larger than
that is scored, at each pose, as the scene of the ones nearest to it. The
engine does this without a graph per pose (rows switched off in the C
forward, zero attention in the torch path); `Nearest.sub_scene` is the
definition, and the per-pose reference forward on it is the oracle.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from test_costmap_engine import BACKENDS, random_gat

from sngnn_ros.core import engine
from sngnn_ros.core.archs import ARCHS, make_config
from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.model import build_model
from sngnn_ros.core.nearest import SOCNAV1_MAX_OBJECTS, SOCNAV1_MAX_PEOPLE, Nearest
from sngnn_ros.core.scene import Entity, Interaction, Scene, read_socnav1
from sngnn_ros.estimator.node_config import EstimatorConfig
from sngnn_ros.estimator.scorer import make_scorer
from sngnn_ros.offline.bench import crowd_scene


def busy_scene(seed: int = 2) -> Scene:
    """40 people (the last 6 predicted positions of walkers), 14 objects, and
    human-human and human-object interactions: over both limits."""
    rng = np.random.default_rng(seed)
    crowd = crowd_scene(40, 10.0, seed=seed)
    objects = tuple(Entity(200 + i, *rng.uniform(-4.5, 4.5, 2), rng.uniform(-3, 3))
                    for i in range(14))
    links = (Interaction(1, 2), Interaction(2, 1), Interaction(3, 200), Interaction(5, 9),
             Interaction(10, 201), Interaction(38, 39))
    return Scene(crowd.humans, objects, links, crowd.room, predicted=6)


def poses_in(rng: np.random.Generator, n: int, half: float = 5.0) -> np.ndarray:
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            rng.uniform(-np.pi, np.pi, n)])


def test_defaults_are_socnav1_maxima(fixture_scenes):
    """The limits are the most SocNav1 has, so no SocNav1 scene is ever cut: the
    fixture's scenes are within them (the full splits: at most 20 and 9)."""
    assert Nearest() == Nearest(SOCNAV1_MAX_PEOPLE, SOCNAV1_MAX_OBJECTS) == Nearest(20, 9)
    assert EstimatorConfig().nearest == Nearest()
    assert not any(Nearest().applies(len(ls.scene.humans), len(ls.scene.objects))
                   for ls in fixture_scenes)
    with pytest.raises(ValueError, match=">= 0"):
        Nearest(-1, 9)


def test_sub_scene_is_the_nearest_with_their_links():
    sc = busy_scene()
    pose = np.array([1.0, -2.0, 0.3])
    sub = Nearest(5, 3).sub_scene(sc, pose)
    d_h = sorted(np.hypot(h.x - 1.0, h.y + 2.0) for h in sc.humans)
    assert len(sub.humans) == 5 and len(sub.objects) == 3
    assert max(np.hypot(h.x - 1.0, h.y + 2.0) for h in sub.humans) == pytest.approx(d_h[4])
    ids = {e.id for e in sub.humans + sub.objects}
    assert all(i.a in ids and i.b in ids for i in sub.interactions)
    assert [i for i in sc.interactions if i.a in ids and i.b in ids] == list(sub.interactions)
    assert sub.predicted == sum(1 for h in sub.humans if h in sc.humans[-6:])
    # the order of the scene is kept
    order = [sc.humans.index(h) for h in sub.humans]
    assert order == sorted(order)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("transform", [1, 2])
def test_engine_equals_each_poses_own_sub_scene(backend, transform):
    """Every pose's score is the network's on that pose's own nearest-entity graph
    (people and objects over their limits, interactions, predicted people)."""
    sc = busy_scene()
    est = ComplianceEstimator(random_gat(7, transform=transform, hidden=8, layers=3),
                              backend=backend, nearest=Nearest(12, 5))
    poses = poses_in(np.random.default_rng(transform), 150)
    got = est.score(sc, poses)
    want = est.score_reference(sc, poses)
    assert np.abs(got - want).max() < 2e-6
    # and it is not the full scene's answer
    full = ComplianceEstimator(est.model, backend=backend, nearest=Nearest(0, 0))
    assert np.abs(full.score(sc, poses) - got).max() > 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_edge_cases_equal_each_poses_own_sub_scene(backend):
    """One person and one object per pose (an interaction between them kept only where
    both are nearest); every person a predicted position (the room counts none); only
    the objects over their limit."""
    rng = np.random.default_rng(0)
    crowd = crowd_scene(30, 10.0, seed=1)
    objects = tuple(Entity(400 + i, *rng.uniform(-4, 4, 2), 0.3) for i in range(7))
    cases = [
        (Nearest(1, 1), Scene(crowd.humans, objects[:2], (Interaction(1, 400),), crowd.room)),
        (Nearest(5, 9), Scene(crowd.humans, (), (), crowd.room, predicted=30)),
        (Nearest(20, 2), Scene(crowd.humans[:5], objects,
                               (Interaction(1, 401), Interaction(2, 3)), crowd.room)),
    ]
    poses = poses_in(rng, 60)
    for nearest, sc in cases:
        est = ComplianceEstimator(random_gat(3, hidden=8, layers=3), backend=backend,
                                  nearest=nearest)
        assert np.abs(est.score(sc, poses) - est.score_reference(sc, poses)).max() < 2e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_ties_go_to_the_earlier_entity_along_a_map(backend):
    """People on a 1 m lattice and poses on a 0.5 m one (each pose equidistant from 2 or 4
    of them, runs of neighbouring poses, repeated poses and headings): each pose keeps
    the nearest, ties to the entity listed first, as its own sub-scene does. In the C
    forward only the first pose of a block looks at every person; the others start from
    their predecessor's choice."""
    g = np.arange(-3.0, 3.5, 1.0)
    people = tuple(Entity(i + 1, float(x), float(y), 0.1 * i)
                   for i, (x, y) in enumerate((x, y) for y in g for x in g))
    sc = Scene(people, (), (), [(-4, -4), (4, -4), (4, 4), (-4, 4)])
    xy = np.array([(x, y) for y in np.arange(-2.5, 2.6, 0.5) for x in np.arange(-2.5, 2.6, 0.5)])
    poses = np.column_stack([np.repeat(xy, 2, axis=0), np.tile([0.0, 2.0], len(xy))])
    est = ComplianceEstimator(random_gat(4, hidden=8, layers=3), backend=backend,
                              nearest=Nearest(6, 0))
    assert np.abs(est.score(sc, poses) - est.score_reference(sc, poses)).max() < 2e-6


def test_every_build_of_the_c_forward_switches_rows_alike():
    """Each instruction-set build of the C forward (AVX-512, AVX2, 4-float vectors) scores
    the nearest entities as the reference does."""
    kernel = engine._gat_kernel
    if kernel is None:
        pytest.skip("sngnn_ros._gat_kernel not built")
    sc, poses = busy_scene(), poses_in(np.random.default_rng(1), 100)
    est = ComplianceEstimator(random_gat(7, hidden=8, layers=3), backend="c",
                              nearest=Nearest(12, 5))
    want = est.score_reference(sc, poses)
    default = kernel.forward_level()
    try:
        for level in kernel.forward_levels():
            kernel.set_forward_level(level)
            assert np.abs(est.score(sc, poses) - want).max() < 2e-6, level
    finally:
        kernel.set_forward_level(default)


def test_other_architectures_see_the_nearest_too():
    """Models without the GAT fast path score each pose's sub-scene as well."""
    torch.manual_seed(0)
    model = build_model(make_config(ARCHS[0], hidden=16, heads=2, layers=2, transform=2)).eval()
    est = ComplianceEstimator(model, nearest=Nearest(10, 4))
    sc = busy_scene(3)
    poses = poses_in(np.random.default_rng(5), 40)
    assert np.abs(est.score(sc, poses) - est.score_reference(sc, poses)).max() < 2e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_scenes_within_the_limits_score_as_before(backend, fixture_path, shipped_model_path):
    """No SocNav1 scene is over the limits: their maps are bit for bit those of an
    estimator without limits (the selection costs them nothing)."""
    limited = ComplianceEstimator.load(shipped_model_path, backend=backend)
    unlimited = ComplianceEstimator.load(shipped_model_path, backend=backend,
                                         nearest=Nearest(0, 0))
    grid = GridGeometry.centred(0.0, 0.0, 6, 6, 0.2)
    for ls in read_socnav1(fixture_path)[:6]:
        plan = limited.plan(ls.scene)
        assert plan.nearest is None
        a = compute_costmap(limited, ls.scene, grid, HeadingPolicy.fixed(0.0), plan=plan)
        b = compute_costmap(unlimited, ls.scene, grid, HeadingPolicy.fixed(0.0))
        assert np.array_equal(a.cost, b.cost)


def test_people_beyond_the_nearest_change_nothing(shipped_model_path):
    """Adding people farther than a pose's 20th nearest leaves its score exactly as it
    was: a crowd's far side does not dilute the person beside the robot."""
    est = ComplianceEstimator.load(shipped_model_path)
    sc = crowd_scene(30, 6.0, seed=4)
    pose = np.array([[0.3, -0.2, 0.0]])
    far = tuple(Entity(500 + i, 9.0 + 0.7 * i, -8.0 + 0.5 * i, 1.0) for i in range(25))
    room = [(-12, -12), (30, -12), (30, 12), (-12, 12)]
    base = Scene(sc.humans, (), (), room)
    more = Scene(sc.humans + far, (), (), room)
    assert est.score(more, pose)[0] == est.score(base, pose)[0]


def test_beside_a_person_in_a_dense_crowd_is_near_lethal(shipped_model_path):
    """In a crowd of 100 (one person per square metre), a pose 0.25 m from someone is
    barely compliant, as beside a lone person (SocNav1's mean label within 0.5 m of a
    person: 0.06). With all 100 people in one graph the shipped network scored such
    poses 0.68-0.74 (docs/crowds.md)."""
    est = ComplianceEstimator.load(shipped_model_path)
    sc = crowd_scene()
    people = np.array([(h.x, h.y) for h in sc.humans])
    inner = people[np.all(np.abs(people) < 3.5, axis=1)][:12]
    poses = np.column_stack([inner[:, 0] + 0.25, inner[:, 1], np.zeros(len(inner))])
    assert float(est.score(sc, poses).max()) < 0.2


def test_kernel_refuses_an_inconsistent_selection():
    if engine._gat_kernel is None:
        pytest.skip("sngnn_ros._gat_kernel not built")
    est = ComplianceEstimator(random_gat(1, hidden=8, layers=2), backend="c",
                              nearest=Nearest(3, 2))
    plan = est.plan(busy_scene())
    bad = dataclasses.replace(plan.kernel, sel=plan.kernel.sel.copy())
    bad.sel[2] = 10_000  # more people rows than the plan has
    out = np.empty(1, dtype=np.float32)
    with pytest.raises(ValueError, match="selection"):
        engine.ckernel.forward(engine._gat_kernel, est._kweights, bad, np.zeros((1, 3)), out,
                               engine.ckernel.aligned_empty(bad.workspace))


@pytest.mark.parametrize("in_process", [True, False], ids=["in-process", "worker-process"])
def test_scorer_passes_the_limits_on(shipped_model_path, in_process):
    """Both scorers of the node (its default: a worker process) score with the limits
    they were given."""
    scorer = make_scorer(shipped_model_path, 256, 1, in_process=in_process,
                         nearest=Nearest(7, 2))
    try:
        info = scorer.describe()
        assert (info["nearest_people"], info["nearest_objects"]) == (7, 2)
        sc, pose = busy_scene(), np.array([[0.5, 0.5, 0.0]])
        want = ComplianceEstimator.load(shipped_model_path, nearest=Nearest(7, 2)).score(sc, pose)
        assert scorer.score(("crowd", 1), sc, pose)[0] == pytest.approx(float(want[0]), abs=1e-6)
    finally:
        scorer.close()
