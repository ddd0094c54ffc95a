"""`sngnn navigate --scenes` (offline.navigate.room_run, room_metrics, pool): the room
benchmark's metrics against hand-computed values, its closed loop on the SocNav1 fixture,
the layers it adds (gaussian, links=...), the ratio at equal SPL, the process pool (the
same records as one process; Ctrl-C keeps what finished) and the command line."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sngnn_ros.core.scene import Entity, Interaction, LabelledScene, Scene
from sngnn_ros.offline.navigate.simulate import Trajectory

needs_skimage = pytest.mark.skipif(importlib.util.find_spec("skimage") is None,
                                   reason="scikit-image (the bench extra) is not installed")
FIXTURE = Path(__file__).resolve().parent / "data" / "socnav1_fixture.json"


def talking_pair() -> Scene:
    """Two people talking 1.6 m apart at x = 3 (facing each other along y), a third alone
    facing +x at (6, 3), a screen at (0, 3) watched by nobody; a 10 m x 8 m room."""
    room = np.array([(-2.0, -4.0), (8.0, -4.0), (8.0, 4.0), (-2.0, 4.0)])
    humans = (Entity(1, 3.0, 0.8, -math.pi / 2), Entity(2, 3.0, -0.8, math.pi / 2),
              Entity(3, 6.0, 3.0, 0.0))
    return Scene(humans, (Entity(4, 0.0, 3.0, 0.0),), (Interaction(1, 2), Interaction(2, 1)),
                 room)


def _task(scene: Scene):
    from sngnn_ros.offline.navigate.tasks import room_tasks

    return next(t for t in room_tasks([LabelledScene("hand made", scene, 0.5)])
                if t.kind == "people")


@needs_skimage
def test_metrics_of_hand_made_paths_through_and_around_a_conversation():
    from sngnn_ros.offline.navigate.room_metrics import task_metrics
    from sngnn_ros.offline.navigate.rooms import RoomWorld

    scene = talking_pair()
    task, world = _task(scene), RoomWorld(scene)
    assert task.ends == ((3.0, 0.8), (3.0, -0.8)) and task.start_xy[0] < 3 < task.goal_xy[0]
    n = 41
    straight = np.column_stack([np.linspace(task.start_xy[0], task.goal_xy[0], n),
                                np.zeros(n)])
    through = task_metrics(Trajectory(0.2 * np.arange(n), straight, True), task, world)
    assert through["crosses"] == through["crosses_people"] == through["crosses_pair"] == 1.0
    assert through["crosses_object"] == 0.0 and through["success"] == 1.0
    inside = np.hypot(straight[:, 0] - 3.0, straight[:, 1]) < 0.8  # the o-space: r 0.8 at (3, 0)
    assert through["o_space"] == pytest.approx(inside.mean())
    assert through["spl"] == pytest.approx(1.0)
    around = straight.copy()
    around[:, 1] = -1.8 * np.sin(np.linspace(0, np.pi, n))  # below the pair, 1 m behind #2
    away = task_metrics(Trajectory(0.2 * np.arange(n), around, True), task, world)
    assert away["crosses"] == away["crosses_pair"] == away["o_space"] == 0.0
    assert away["spl"] < 1.0 and away["min_dist"] > 0.8
    # person 2 at (3, -0.8) faces +y: the path below them is behind them, the line through
    # the pair in front of person 1 (facing -y) and of person 2
    assert through["front_1.2"] > 0 and away["behind_1.2"] > 0
    assert away["front_1.2"] + away["behind_1.2"] == pytest.approx(away["within_1.2"])


def test_room_layers_parse_and_refuse_what_has_no_meaning():
    from sngnn_ros.offline.navigate.layers import Layer, layer_config

    gauss = Layer.parse("gaussian^2")
    assert (gauss.model, gauss.exponent, gauss.links) == ("gaussian", 2.0, "given")
    inferred = Layer.parse("gat{links=inferred}")
    assert inferred.links == "inferred" and layer_config(inferred).infer_interactions
    blind = Layer.parse("gat^3{links=none,nearest_people=4}")
    assert blind.links == "none" and not layer_config(blind).infer_interactions
    assert blind.exponent == 3.0 and dict(blind.params) == {"nearest_people": 4}
    with pytest.raises(ValueError, match="links=sometimes is not one of given, inferred, none"):
        Layer.parse("gat{links=sometimes}")
    with pytest.raises(ValueError, match="links=none is for the network"):
        Layer.parse("gaussian{links=none}")


@needs_skimage
def test_the_people_only_gaussian_sees_no_interaction_where_the_proxemics_baseline_does():
    from sngnn_ros.offline.navigate.layers import Layer, SocialMap
    from sngnn_ros.offline.navigate.rooms import RoomWorld

    scene = talking_pair()
    world = RoomWorld(scene)
    costs = {}
    for spec in ("gaussian", "proxemics"):
        social = SocialMap(Layer.parse(spec))
        try:
            social.start(scene.room, scene.objects, world.links())
            grid, cost = social.costs(world.people, (1.0, 0.0, 0.0))
        finally:
            social.close()
        costs[spec] = (int(cost[grid.cell_of(3.0, 0.0)]),  # between the two
                       int(cost[grid.cell_of(-1.0, -3.0)]))  # 4 m away, off their line
    assert costs["proxemics"][0] >= costs["gaussian"][0] + 5
    assert costs["proxemics"][1] == costs["gaussian"][1]


@pytest.fixture(scope="module")
def fixture_run():
    from sngnn_ros.offline.navigate.layers import Layer
    from sngnn_ros.offline.navigate.room_run import RoomBench, run_rooms

    layers = [Layer.parse(s) for s in ("none", "gaussian", "gat")]
    return run_rooms(FIXTURE, layers, [1.0, 8.0], RoomBench(tasks=3), quiet=True)


@needs_skimage
def test_the_room_loop_gives_a_record_per_task_layer_and_factor(fixture_run):
    records = fixture_run["records"]
    assert fixture_run["tasks"] == 3 and len(records) == 3 * 3 * 2
    for task in {r["task"] for r in records}:
        none = [r for r in records if r["task"] == task and r["layer"] == "none"]
        assert none[0] | {"factor": 8.0} == none[1]  # no map: the same path at each factor
        for r in records:
            assert r["success"] in (0.0, 1.0) and 0.0 <= r["spl"] <= 1.0
            assert 0.0 <= r["o_space"] <= 1.0 and r["crosses"] >= r["crosses_people"]
    kept = fixture_run["kept"]
    assert set(kept["paths"]) == {f"{n}@{w:g}" for n in ("none", "gaussian", "gat")
                                  for w in (1.0, 8.0)}
    straight = [r for r in records if r["layer"] == "none"]
    assert all(r["spl"] > 0.9 for r in straight)  # nothing to avoid but bodies


def _ratio_records(rng, n: int, factor: float) -> list[dict]:
    """Two layers whose crossing share falls with SPL; 'b' crosses `factor` times 'a'."""
    out = []
    for e in range(n):
        for layer, k in (("a", 1.0), ("b", factor)):
            for w, spl in ((1.0, 0.98), (3.0, 0.9), (8.0, 0.8), (20.0, 0.7)):
                s = spl + rng.normal(0, 0.01)
                out.append({"folder": "people", "task": f"t{e}", "layer": layer, "factor": w,
                            "spl": s, "crosses": float(rng.random() < k * 0.5 * s)})
    return out


def test_the_ratio_of_crossings_is_read_at_equal_spl_paired_over_tasks():
    from sngnn_ros.offline.navigate.curves import compare_curves, format_differences

    rng = np.random.default_rng(0)
    ratios = compare_curves(_ratio_records(rng, 400, 0.5), "b", "a", "crosses", ratio=True)
    assert ratios and all(0.35 < d.mean < 0.65 and d.high < 1.0 for d in ratios)
    assert "<0." in format_differences(ratios, ratio=True)


@needs_skimage
@pytest.mark.slow
def test_a_run_on_two_processes_gives_the_records_of_one(fixture_run):
    from sngnn_ros.offline.navigate.layers import Layer
    from sngnn_ros.offline.navigate.room_run import RoomBench, run_rooms

    layers = [Layer.parse(s) for s in ("none", "gaussian", "gat")]
    two = run_rooms(FIXTURE, layers, [1.0, 8.0], RoomBench(tasks=3), jobs=2, quiet=True)
    assert json.dumps(two["records"]) == json.dumps(fixture_run["records"])  # NaN == NaN
    assert two["jobs"] == 2
    assert two["kept"] == fixture_run["kept"]


@needs_skimage
def test_cli_runs_the_rooms_and_reports_a_saved_run_with_ratios(tmp_path):
    from sngnn_ros.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["navigate", "--scenes", str(FIXTURE), "--episodes", "4", "--jobs", "1",
                   "--layer", "none", "gaussian", "--factors", "3", "--json",
                   "--figure", str(tmp_path / "room.png"), "--out", str(tmp_path / "r.json")])
    assert rc == 0
    result = json.loads(out.getvalue().strip().splitlines()[-1])
    assert result["episodes"] == 4 and result["scenes"] == str(FIXTURE)
    assert "crosses an interaction %" in out.getvalue()
    assert (tmp_path / "room.png").stat().st_size > 0
    again = io.StringIO()
    with contextlib.redirect_stdout(again):
        assert main(["navigate", "--from", str(tmp_path / "r.json"), "--compare", "gaussian",
                     "none", "--curves", str(tmp_path / "curves.png")]) == 0
    assert "gaussian minus none at equal SPL" in again.getvalue()
    # the targets' reading: the tasks through an interaction, the controls left out
    assert "gaussian / none at equal SPL, interactions only" in again.getvalue()
    assert (tmp_path / "curves.png").stat().st_size > 0


@needs_skimage
@pytest.mark.slow
def test_ctrl_c_stops_every_worker_and_keeps_what_finished(tmp_path):
    """SIGINT to a run on 2 processes: exit status 130, no worker left, and --out holds the
    tasks that finished (a partial result --from reads)."""
    out = tmp_path / "partial.json"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-P", "-m", "sngnn_ros.cli", "navigate",
                             "--scenes", str(FIXTURE), "--episodes", "20", "--jobs", "2",
                             "--layer", "gat", "--factors", "1", "3", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not out.exists():
        time.sleep(0.2)
    assert out.exists(), "no task finished"
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: to the whole process group
    assert proc.wait(timeout=30) == 130
    partial = json.loads(out.read_text())
    assert partial["partial"] is True and 0 < partial["episodes"] < 20
    assert len(partial["records"]) == 2 * partial["episodes"]
    gone = time.monotonic() + 10
    while living(proc.pid) and time.monotonic() < gone:
        time.sleep(0.2)
    assert not living(proc.pid), "a process of the run is still there"


def living(group: int) -> list[str]:
    """The processes of process group `group` that still run (not zombies waiting to be
    reaped by the test's subreaper): their command names."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        name, rest = text[text.index("(") + 1:text.rindex(")")], text[text.rindex(")") + 2:]
        fields = rest.split()
        if int(fields[2]) == group and fields[0] != "Z":
            out.append(name)
    return out


def test_a_comparison_is_read_over_the_spl_range_a_layer_covers_between_two_factors():
    from sngnn_ros.offline.navigate.curves import levels_between

    rng = np.random.default_rng(1)
    records = _ratio_records(rng, 200, 0.5)  # 'a' at SPL 0.98 / 0.9 / 0.8 / 0.7 over W
    assert levels_between(records, "a", 3.0, 8.0) == [0.8, 0.85, 0.9]
    with pytest.raises(ValueError, match="no run at factor 5"):
        levels_between(records, "a", 3.0, 5.0)


def test_a_robot_in_an_inflated_cell_plans_from_the_nearest_passable_one():
    from sngnn_ros.core.costmap import GridGeometry
    from sngnn_ros.offline.navigate.planner import nearest_passable

    grid = GridGeometry(0.0, 0.0, 0.1, 20, 20)
    costs = np.ones((20, 20))
    costs[5:15, 5:15] = np.inf  # a body's inflation, 1 m wide
    assert nearest_passable(grid, costs, (0.25, 0.25), 0.5) == (0.25, 0.25)
    assert nearest_passable(grid, costs, (0.62, 1.0), 0.5) == pytest.approx((0.45, 0.95))
    assert nearest_passable(grid, costs, (1.0, 1.0), 0.3) is None  # in the middle: too far
