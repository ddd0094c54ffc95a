"""The adaptive costmap evaluation against the exact one, and its error report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sngnn_ros.core.adaptive import (
    AdaptiveSettings,
    EvaluationCancelled,
    adaptive_compliance,
    top_stride,
)
from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.scene import Entity, Interaction, Scene, points_in_polygon
from sngnn_ros.offline.accuracy import MapKind, MapStats, measure, merge_reports, report

BOUND = 2  # cost units: the "within 2 of the exact map"
SQUARE = [(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)]


@pytest.fixture(scope="module")
def est(shipped_model_path):
    return ComplianceEstimator.load(shipped_model_path)


def _both(est, scene, grid, headings, settings=None):
    plan = est.plan(scene)
    exact = compute_costmap(est, scene, grid, headings, plan=plan)
    adapt = compute_costmap(est, scene, grid, headings, plan=plan, evaluation="adaptive",
                            adaptive=settings)
    return exact, adapt


# ------------------------------------------------------------ scored cells are exact
@pytest.mark.parametrize("headings", [HeadingPolicy.fixed(0.4), HeadingPolicy.around(4, "min"),
                                      HeadingPolicy.around(3, "mean")])
def test_scored_cells_equal_the_exact_map(est, fixture_scenes, headings):
    interpolated = 0
    for ls in fixture_scenes[::12]:
        grid = GridGeometry.centred(0.3, -0.2, 6.0, 5.0, 0.05)
        exact, adapt = _both(est, ls.scene, grid, headings)
        assert np.array_equal(adapt.inside, exact.inside)
        s = adapt.scored
        interpolated += int((~s & exact.inside).sum())
        assert s.any() and not s[~exact.inside].any()
        np.testing.assert_array_equal(adapt.compliance[s], exact.compliance[s])
        np.testing.assert_array_equal(adapt.cost[s], exact.cost[s])
        # outside the room both maps hold the `outside` value and NaN compliance
        assert np.isnan(adapt.compliance[~exact.inside]).all()
        assert (adapt.cost[~exact.inside] == -1).all()
        assert not np.isnan(adapt.compliance[exact.inside]).any()
        # a small room is cheaper scored whole: the adaptive map then falls back to it
        assert adapt.n_poses < 2 * exact.n_poses
    assert interpolated > 0


def test_zero_tolerance_is_the_exact_map(est, fixture_scenes):
    """With tolerance 0 every block splits down to single cells: every cell is scored."""
    ls = fixture_scenes[5]
    grid = GridGeometry.centred(0.0, 0.0, 3.0, 2.5, 0.1)
    exact, adapt = _both(est, ls.scene, grid, HeadingPolicy.fixed(0.0),
                         AdaptiveSettings(tolerance=0.0, max_range=0.0, fine_tolerance=0.0))
    np.testing.assert_array_equal(adapt.cost, exact.cost)
    np.testing.assert_allclose(adapt.compliance, exact.compliance, atol=1e-6)
    # where blocks were interpolated, their corners were equal (surplus and range 0)
    assert adapt.scored[exact.inside].mean() > 0.9


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (5, 1), (3, 3), (17, 33), (40, 41)])
def test_any_grid_shape(est, fixture_scenes, shape):
    h, w = shape
    sc = fixture_scenes[0].scene
    grid = GridGeometry(-0.5 * w * 0.05, -0.5 * h * 0.05, 0.05, w, h)
    exact, adapt = _both(est, sc, grid, HeadingPolicy.fixed(0.0))
    assert adapt.cost.shape == exact.cost.shape == (h, w)
    assert np.abs(adapt.cost.astype(int) - exact.cost.astype(int)).max() <= BOUND


def test_grid_outside_the_room(est, fixture_scenes):
    sc = fixture_scenes[0].scene
    grid = GridGeometry(100.0, 100.0, 0.1, 20, 20)
    _, adapt = _both(est, sc, grid, HeadingPolicy.fixed(0.0))
    assert adapt.n_poses == 0 and (adapt.cost == -1).all()


def test_bad_evaluation_rejected(est, fixture_scenes):
    grid = GridGeometry(0.0, 0.0, 0.1, 4, 4)
    with pytest.raises(ValueError, match="evaluation"):
        compute_costmap(est, fixture_scenes[0].scene, grid, HeadingPolicy.fixed(0.0),
                        evaluation="fast")
    with pytest.raises(ValueError):
        AdaptiveSettings(tolerance=-1.0)


def test_should_stop_cancels_between_passes(est, fixture_scenes):
    sc = fixture_scenes[3].scene
    grid = GridGeometry.centred(0.0, 0.0, 8.0, 8.0, 0.1)
    calls = []

    def stop_on_third() -> bool:
        calls.append(1)
        return len(calls) >= 3

    with pytest.raises(EvaluationCancelled):
        compute_costmap(est, sc, grid, HeadingPolicy.fixed(0.0), evaluation="adaptive",
                        should_stop=stop_on_third)
    assert len(calls) == 3
    calls.clear()
    compute_costmap(est, sc, grid, HeadingPolicy.fixed(0.0), evaluation="adaptive",
                    should_stop=lambda: bool(calls.append(1)))
    assert len(calls) >= 3  # polled once per pass


def test_node_parameter_matches_the_core():
    from sngnn_ros.core import costmap
    from sngnn_ros.estimator import node_config

    assert node_config.EVALUATIONS == costmap.EVALUATIONS
    cfg = node_config.EstimatorConfig()
    assert cfg.evaluation in costmap.EVALUATIONS
    st = AdaptiveSettings.for_tolerance(cfg.adaptive_tolerance)
    assert st == AdaptiveSettings(), "the node's default tolerance gives the default settings"
    assert node_config.validate({"evaluation": "fast"})
    assert node_config.validate({"adaptive_tolerance": -1.0})


def test_top_stride():
    assert top_stride(0.1, 1.6) == 16
    assert top_stride(0.05, 1.6) == 32
    assert top_stride(0.05, 1.0) == 16  # 20 cells -> nearest power of two
    assert top_stride(1.0, 0.5) == 2  # never below 2


# ------------------------------------------------------------ hard scenes
def _hard_scenes() -> dict[str, tuple[Scene, GridGeometry]]:
    grid = GridGeometry(-4.0, -4.0, 0.05, 160, 160)  # 8 m at 0.05 m, cell corners on k * 0.05
    return {
        # a person exactly on a cell corner, facing the robot's +x
        "person at a cell corner": (Scene((Entity(1, 1.0, 0.5, math.pi),), room=SQUARE), grid),
        # two people one cell apart, facing each other, in conversation
        "two people a cell apart": (Scene(
            (Entity(1, -0.5, 0.775, 0.0), Entity(2, -0.45, 0.775, math.pi)),
            interactions=(Interaction(1, 2), Interaction(2, 1)), room=SQUARE), grid),
        # a person with their back to the wall, 0.1 m from it
        "person at the room wall": (Scene((Entity(1, 3.9, -1.0, math.pi),), room=SQUARE), grid),
        # a corridor 0.6 m wide (12 cells) with a person in it
        "thin room": (Scene((Entity(1, 0.3, 0.0, 0.0),),
                            room=[(-4.0, -0.3), (4.0, -0.3), (4.0, 0.3), (-4.0, 0.3)]), grid),
    }


def _coarse_prediction(exact: np.ndarray, stride: int) -> np.ndarray:
    """Bilinear interpolation of `exact` from every stride-th cell (what no refinement gives)."""
    h, w = exact.shape
    r = np.arange(h) / stride
    c = np.arange(w) / stride
    r0 = np.minimum(np.floor(r).astype(int), (h - 1) // stride - 1).clip(0)
    c0 = np.minimum(np.floor(c).astype(int), (w - 1) // stride - 1).clip(0)
    fr, fc = (r - r0)[:, None], (c - c0)[None, :]
    a = exact[(r0 * stride)[:, None], (c0 * stride)[None, :]]
    b = exact[(r0 * stride)[:, None], ((c0 + 1) * stride)[None, :]]
    cc = exact[((r0 + 1) * stride)[:, None], (c0 * stride)[None, :]]
    d = exact[((r0 + 1) * stride)[:, None], ((c0 + 1) * stride)[None, :]]
    return (1 - fr) * (1 - fc) * a + (1 - fr) * fc * b + fr * (1 - fc) * cc + fr * fc * d


@pytest.mark.parametrize("name", list(_hard_scenes()))
@pytest.mark.parametrize("headings", [HeadingPolicy.fixed(0.0), HeadingPolicy.around(8, "min")],
                         ids=["fixed", "worst8"])
def test_refinement_reaches_where_the_exact_map_varies(est, name, headings):
    scene, grid = _hard_scenes()[name]
    settings = AdaptiveSettings()
    exact_map = compute_costmap(est, scene, grid, headings)
    inside = exact_map.inside
    # the exact compliance everywhere (also outside the room) to see where it varies
    plan = est.plan(scene)
    centres = grid.cell_centres()
    comp = np.stack([est.score_plan(plan, np.column_stack([centres, np.full(len(centres), y)]))
                     for y in headings.yaws])
    comp = (comp.min(0) if headings.aggregate == "min" else comp.mean(0)).reshape(inside.shape)
    res = adaptive_compliance(est, plan, scene, (grid.origin_x, grid.origin_y), grid.resolution,
                              inside, headings.yaws, headings.aggregate, settings)
    # cells where the coarsest lattice, interpolated, misses the exact map by more than the
    # bound: these are where it varies, and the refinement must reach every one of them
    varies = inside & (100.0 * np.abs(_coarse_prediction(comp, res.top) - comp) > BOUND)
    assert varies.sum() > 50, "the scene must be hard on purpose"
    assert (res.block[varies] < res.top).all(), "a varying cell left in a coarsest block"
    cost = np.rint(100.0 * (1.0 - np.clip(res.compliance, 0.0, 1.0)))
    d = np.abs(cost[inside] - exact_map.cost[inside])
    assert d.max() <= 5
    assert (d > BOUND).mean() <= 1e-3
    # and the scored cells are the network's own
    np.testing.assert_array_equal(res.compliance[res.scored], exact_map.compliance[res.scored])


def test_cell_at_a_person_is_scored(est):
    """The network is irregular right at an entity: the cells around one are always scored."""
    scene, grid = _hard_scenes()["person at a cell corner"]
    res = compute_costmap(est, scene, grid, HeadingPolicy.fixed(0.0), evaluation="adaptive")
    near = np.hypot(*(grid.cell_centres() - (1.0, 0.5)).T).reshape(res.cost.shape)
    assert res.scored[near <= AdaptiveSettings().entity_cell_m].all()


# ------------------------------------------------------------ synthetic fields
class _Field:
    """A stand-in for the estimator whose compliance is `f(x, y, yaw)` (arrays)."""

    def __init__(self, f):
        self.f = f
        self.poses = 0

    def score_plan(self, plan, poses):
        self.poses += len(poses)
        return self.f(poses[:, 0], poses[:, 1], poses[:, 2]).astype(np.float32)


def _field_maps(field, grid, headings, settings=None):
    """The exact field at the grid's cell centres (headings aggregated) and the adaptive one."""
    inside = np.ones((grid.height, grid.width), dtype=bool)
    xy = grid.cell_centres()
    per = np.stack([field.f(xy[:, 0], xy[:, 1], np.full(len(xy), y)) for y in headings.yaws])
    exact = (per.min(0) if headings.aggregate == "min" else per.mean(0)).reshape(inside.shape)
    res = adaptive_compliance(field, None, Scene((), room=SQUARE), (grid.origin_x, grid.origin_y),
                              grid.resolution, inside, headings.yaws, headings.aggregate,
                              settings)
    return exact, res


def test_the_worst_heading_keeps_its_creases():
    """The worst of several headings is creased where the worst heading changes. Each heading
    is interpolated on its own, the worst taken after: here every heading's field is a plane,
    so the map is exact although interpolating the worst would miss the creases."""
    headings = HeadingPolicy.around(8, "min")
    field = _Field(lambda x, y, yaw: 0.6 + 0.06 * (np.cos(yaw) * x + np.sin(yaw) * y))
    grid = GridGeometry(-3.2, -3.2, 0.05, 128, 128)
    exact, res = _field_maps(field, grid, headings)
    top = res.top
    assert 100.0 * np.abs(_coarse_prediction(exact, top) - exact).max() > BOUND, "creased"
    assert np.abs(res.compliance - exact).max() < 1e-5
    assert field.poses < 0.05 * exact.size * len(headings.yaws)


def test_a_spike_between_the_probes_of_a_barely_smooth_block_is_found():
    """A one-cell spike of 10 cost units at a sub-block centre, in a block whose 3 x 3 probes
    fit the bilinear prediction to 1.9 units (tolerance 2): the second look (`recheck`) scores
    the sub-block centres of such a block and finds it; without it the spike is interpolated
    away (what scene 08926 B did to a 0.4 m bump of one candidate model's field)."""
    res_m = 0.1
    grid = GridGeometry(-1.6, -1.6, res_m, 32, 32)  # 2 x 2 top blocks of 16 cells

    def at(r, c):  # cell centre
        return -1.6 + (c + 0.5) * res_m, -1.6 + (r + 0.5) * res_m

    def tent(x, y, peak, w, h):  # a square pyramid: piecewise bilinear, zero beyond w
        return h * np.clip(1.0 - np.maximum(np.abs(x - peak[0]), np.abs(y - peak[1])) / w, 0, 1)

    spike = at(2, 2)  # centre of the first sub-block of the 8-cell block at (0, 0)

    def f(x, y, yaw):
        return (0.5 + tent(x, y, at(8, 8), 0.8, 0.05)  # the top block refines (5 units)
                + tent(x, y, at(4, 4), 0.4, 0.0065)  # block (0, 0): surplus 1.25 + 0.65
                - 0.1 * np.exp(-((x - spike[0]) ** 2 + (y - spike[1]) ** 2) / (2 * 0.04 ** 2)))

    headings = HeadingPolicy.fixed(0.0)
    for recheck, missed in ((0.0, True), (AdaptiveSettings().recheck, False)):
        exact, res = _field_maps(_Field(f), grid, headings, AdaptiveSettings(recheck=recheck))
        err = 100.0 * np.abs(res.compliance - exact)
        assert (err[2, 2] > 8) == missed, (recheck, err[2, 2])
        if not missed:
            assert res.scored[2, 2] and err.max() <= BOUND


def test_the_scene_whose_crease_was_filled_in(est, fixture_scenes):
    """Fixture scene 08093 B with the shipped model, 8 m at 0.05 m, worst of 8 headings: a
    valley of the cost where the worst heading changes, 0.5 m from a person. Interpolating
    the worst heading put cells 5 cost units over the exact map there (the bound is 5);
    interpolating each heading on its own keeps them within 2."""
    scene = next(ls.scene for ls in fixture_scenes if ls.identifier == "08093 B")
    grid = GridGeometry.centred(0.0, 0.0, 8.0, 8.0, 0.05)
    exact, adapt = _both(est, scene, grid, HeadingPolicy.around(8, "min"))
    d = np.abs(adapt.cost.astype(int) - exact.cost.astype(int))[exact.inside]
    assert d.max() <= BOUND
    assert adapt.n_poses < 0.6 * exact.n_poses


# ------------------------------------------------------------ the error report
def test_map_stats_are_computed_from_the_maps():
    st = MapStats("k")
    st.add("a", np.array([0, 10, 20, 30]), np.array([0, 11, 23, 36]), 2, 4)
    st.add("b", np.array([50, 50]), np.array([48, 50]), 1, 2)
    s = st.summary()
    assert (st.cells, st.abs_sum, st.max_abs, st.over1, st.over2, st.over5) == (6, 12, 6, 3, 2, 1)
    assert s["mean_abs"] == pytest.approx(2.0)
    assert s["share_over2"] == pytest.approx(2 / 6) and s["pose_ratio"] == pytest.approx(0.5)
    assert st.worst[0] == (6, pytest.approx(2.5), "a")


def test_measure_matches_the_maps_and_merges(est, fixture_scenes):
    kinds = (MapKind(4.0, 0.1, 1), MapKind(4.0, 0.1, 2))
    scenes = fixture_scenes[:4]
    whole = measure(est, scenes, kinds)
    parts = [report(measure(est, scenes[a:b], kinds), AdaptiveSettings(), log=None)
             for a, b in ((0, 1), (1, 4))]
    merged, settings = merge_reports(parts)
    assert settings == AdaptiveSettings()
    for k in kinds:
        w, m = whole[k.name], merged[k.name]
        assert (w.cells, w.abs_sum, w.over1, w.over2, w.max_abs, w.scenes) == (
            m.cells, m.abs_sum, m.over1, m.over2, m.max_abs, m.scenes)
        # recomputed independently from the two maps
        cells = total = 0
        for ls in scenes:
            exact, adapt = _both(est, ls.scene, k.grid(), k.policy())
            inside = exact.inside
            cells += int(inside.sum())
            total += int(np.abs(exact.cost[inside].astype(int) - adapt.cost[inside]).sum())
        assert (w.cells, w.abs_sum) == (cells, total)
        assert w.poses_adaptive < w.poses_exact


def test_points_in_room_mask_used(est):
    """A thin room: only its cells are scored or interpolated."""
    scene, grid = _hard_scenes()["thin room"]
    cm = compute_costmap(est, scene, grid, HeadingPolicy.fixed(0.0), evaluation="adaptive")
    inside = points_in_polygon(grid.cell_centres(), scene.room).reshape(cm.cost.shape)
    assert np.array_equal(cm.inside, inside) and inside.sum() == 12 * 160


def test_accuracy_command_and_merge(fixture_path, tmp_path, capsys):
    from sngnn_ros.cli import main

    outs = []
    for rng in ("0:2", "2:3"):
        assert main(["accuracy", "--data", str(fixture_path), "--scenes", rng,
                     "--maps", "4:0.1:1", "4:0.1:2", "--json"]) == 0
        out = capsys.readouterr().out
        path = tmp_path / f"{rng.replace(':', '_')}.json"
        path.write_text(out)
        outs.append(json.loads(out.strip().splitlines()[-1]))
    assert main(["accuracy", "--merge", *map(str, sorted(tmp_path.glob("*.json"))), "--json"]) == 0
    merged = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert merged["scene_ranges"] == [[0, 2], [2, 3]]
    for name, m in merged["maps"].items():
        assert m["scenes"] == 3
        assert m["cells"] == sum(o["maps"][name]["cells"] for o in outs)
        assert m["max_abs"] == max(o["maps"][name]["max_abs"] for o in outs)
        assert 0 <= m["share_over2"] <= m["share_over1"] <= 1
