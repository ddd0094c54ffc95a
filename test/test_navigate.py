"""`sngnn navigate` (sngnn_ros.offline.navigate): the episode rule, Nav2's reading of the map,
the metrics against hand-computed values, and the closed loop on a tiny synthetic crowd.

Every test makes its own data in tmp_path (no ../shared); the closed-loop tests skip
without scikit-image (the ``bench`` extra).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from sngnn_ros.offline.navigate.episodes import EpisodeRule, crowd_of, episodes, read_groups
from sngnn_ros.offline.navigate.metrics import bootstrap_mean, episode_metrics, segments_cross
from sngnn_ros.offline.navigate.planner import nav2_cost
from sngnn_ros.offline.navigate.simulate import Trajectory
from sngnn_ros.offline.walkers import read_obsmat

needs_skimage = pytest.mark.skipif(importlib.util.find_spec("skimage") is None,
                                   reason="scikit-image (the bench extra) is not installed")
STEP = 10  # frames between annotations (0.4 s)


def write_sequence(folder: Path, tracks: dict[int, list[tuple[float, float]]],
                   first: dict[int, int] | None = None, groups: tuple[tuple[int, ...], ...] = ()
                   ) -> Path:
    """An obsmat.txt of `tracks` (id -> positions, one per annotation from step first[id]),
    velocities the position difference to the next annotation / 0.4 s (as UCY's)."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    for pid, pts in tracks.items():
        k0 = (first or {}).get(pid, 0)
        xy = np.asarray(pts, dtype=np.float64)
        vel = np.vstack([np.diff(xy, axis=0) / 0.4, np.zeros((1, 2))]) if len(xy) > 1 \
            else np.zeros((1, 2))
        for k, ((x, y), (vx, vy)) in enumerate(zip(xy, vel, strict=True)):
            lines.append(f"{(k0 + k) * STEP + 1} {pid} {x} 0 {y} {vx} 0 {vy}")
    (folder / "obsmat.txt").write_text("\n".join(lines) + "\n")
    (folder / "groups.txt").write_text("".join(" ".join(map(str, g)) + "\n" for g in groups))
    return folder


def walk(x0: float, y0: float, vx: float, vy: float, n: int = 25) -> list[tuple[float, float]]:
    return [(x0 + vx * 0.4 * k, y0 + vy * 0.4 * k) for k in range(n)]


def gap_crowd(folder: Path) -> Path:
    """Two walkers through a 1.6 m gap between two people standing at x = 3 (a group): one
    along +x, then, after the first one's episode has timed out, one along -x."""
    return write_sequence(folder, {
        1: walk(0.0, 0.0, 1.25, 0.0, n=13),  # 6 m in 12 steps (4.8 s), through the gap
        2: walk(6.0, 0.1, -1.25, 0.0, n=13),  # from step 26 (10.4 s) on
        3: [(3.0, 0.8)] * 40, 4: [(3.0, -0.8)] * 40,
    }, first={2: 26}, groups=((3, 4),))


# ------------------------------------------------------------------ Nav2 and the episode rule
def test_nav2_reads_the_map_as_the_static_layer_does():
    """StaticLayer::interpretValue with trinary_costmap false: v * 254 / 100 truncated, 100
    lethal, unknown free (track_unknown_space false)."""
    got = nav2_cost(np.array([-1, 0, 1, 50, 99, 100], np.int8))
    assert got.tolist() == [0, 0, 2, 127, 251, 254]


def test_episode_rule_picks_walkers_with_people_near_them(tmp_path):
    folder = write_sequence(tmp_path / "seq", {
        1: walk(0.0, 0.0, 1.0, 0.0),  # 4.8 m with 2 and 3 near: an episode
        2: walk(0.0, 1.5, 1.0, 0.0),  # its companion: 1.5 m away all along, 3 too: an episode
        3: [(2.0, -1.0)] * 25,  # stands: not a walker
        4: walk(0.0, 40.0, 1.0, 0.0),  # walks alone: nobody near
        5: walk(0.0, 0.5, 1.0, 0.0, n=6),  # leaves before 12 steps
        6: walk(0.0, -0.5, 0.2, 0.0),  # 0.96 m in 12 steps: too short a walk
    }, first={4: 3})
    crowd = crowd_of(read_obsmat(folder / "obsmat.txt"), read_groups(folder / "groups.txt"))
    eps = episodes(crowd, EpisodeRule(), "seq")
    assert [e.person for e in eps] == [1, 2]
    first = eps[0]
    assert first.start == 0 and first.steps == 12
    assert first.start_xy == (0.0, 0.0)
    assert first.goal_xy == pytest.approx((4.8, 0.0))
    assert first.speed == pytest.approx(1.0)
    # 6 qualifies once a shorter walk does; 1 has four people near it (2, 3, 5, 6), 2 two
    assert [e.person for e in episodes(crowd, EpisodeRule(min_distance=0.5), "seq")] == [1, 2, 6]
    assert [e.person for e in episodes(crowd, EpisodeRule(min_near=3), "seq")] == [1]
    assert [e.person for e in episodes(crowd, EpisodeRule(min_near=5), "seq")] == []


def test_crowd_is_read_between_annotations(tmp_path):
    folder = write_sequence(tmp_path / "seq", {1: walk(0.0, 0.0, 1.0, 0.5, n=3),
                                               2: [(5.0, 5.0)] * 2}, first={2: 1})
    crowd = crowd_of(read_obsmat(folder / "obsmat.txt"))
    rows, state = crowd.at(0.2)  # half way between annotations 0 and 1; 2 not there yet
    assert rows.tolist() == [0]
    np.testing.assert_allclose(state[0, :4], [0.2, 0.1, 1.0, 0.5])
    assert state[0, 4] == pytest.approx(math.atan2(0.5, 1.0))
    rows, _ = crowd.at(0.6, without=0)
    assert rows.tolist() == [1]
    assert crowd.at(5.0)[0].tolist() == []  # after the last annotation nobody is there


# ------------------------------------------------------------------ metrics by hand
def _straight(folder: Path) -> tuple:
    crowd = crowd_of(read_obsmat(gap_crowd(folder) / "obsmat.txt"),
                     read_groups(folder / "groups.txt"))
    ep = episodes(crowd, EpisodeRule(), "seq")[0]
    return crowd, ep


def test_metrics_of_a_hand_made_path_equal_hand_computed_values(tmp_path):
    crowd, ep = _straight(tmp_path / "seq")
    # straight along y = 0 from (0, 0) at 1 m/s for 4 s, then 1 s standing still, reaching
    # (4, 0) only: a timeout; the standers are at (3, +-0.8)
    times = 0.2 * np.arange(26)
    x = np.minimum(times, 4.0)
    traj = Trajectory(times, np.column_stack([x, np.zeros_like(x)]), reached=False)
    m = episode_metrics(traj, ep, crowd)
    assert m["success"] == 0.0 and m["timeout"] == 1.0 and math.isnan(m["time_to_goal"])
    assert m["path_length"] == pytest.approx(4.0)
    assert m["spl"] == 0.0
    assert m["stalled_s"] == pytest.approx(1.0)
    # the nearest people are the standers at (3, +-0.8) (the other walker comes later)
    near = [math.hypot(xr - 3.0, 0.8) for xr in x]
    assert min(near) == 0.8
    assert m["min_dist"] == pytest.approx(min(near), abs=1e-9)
    assert m["within_0.5"] == 0.0
    # within 1.2 m while |x - 3| < sqrt(1.2^2 - 0.8^2) = 0.894: x = 2.2, 2.4, ..., 3.8
    assert m["within_1.2"] == pytest.approx(9 / 26)
    assert m["within_1.2"] == pytest.approx(np.mean(np.array(near) < 1.2))
    assert m["group_passes"] == 1.0  # between 3 and 4, once
    assert m["heading_changes"] == pytest.approx(0.0)
    done = Trajectory(times[:21], np.column_stack([x[:21] * 1.5, np.zeros(21)]), reached=True)
    ok = episode_metrics(done, ep, crowd)
    assert ok["time_to_goal"] == pytest.approx(4.0)
    assert ok["spl"] == pytest.approx(6.0 / 6.0)  # 6 m travelled, 6 m straight


def test_a_pass_is_a_crossing_of_the_line_between_members():
    a0, a1 = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    b0 = np.array([[2.0, -1.0], [2.0, 0.5], [5.0, -1.0]])
    b1 = np.array([[2.0, 1.0], [2.0, 2.0], [5.0, 1.0]])
    assert segments_cross(a0, a1, b0, b1).tolist() == [True, False, False]


def test_bootstrap_interval_brackets_the_mean():
    assert bootstrap_mean([2.0] * 10) == (2.0, 2.0, 2.0)
    mean, lo, hi = bootstrap_mean([0.0, 1.0] * 20)
    assert mean == 0.5 and lo < 0.5 < hi and hi - lo < 0.5
    assert bootstrap_mean([1.0, math.nan, 3.0])[0] == 2.0  # failures carry no time
    assert all(math.isnan(v) for v in bootstrap_mean([math.nan]))


# ------------------------------------------------------------------ the closed loop
@pytest.fixture(scope="module")
def gap_run(tmp_path_factory):
    from sngnn_ros.offline.navigate.layers import Layer
    from sngnn_ros.offline.navigate.run import run_benchmark

    folder = gap_crowd(tmp_path_factory.mktemp("crowd") / "seq")
    layers = [Layer.parse(s) for s in ("none", "proxemics", "gat")]
    return run_benchmark(folder, layers, [20.0], keep=0)


def _record(run: dict, layer: str, person: int = 1) -> dict:
    return next(r for r in run["records"] if r["layer"] == layer and r["person"] == person)


@needs_skimage
def test_without_a_social_layer_the_robot_goes_straight_through_the_gap(gap_run):
    path = np.asarray(gap_run["kept"]["paths"]["none@20"])
    assert np.abs(path[:, 1]).max() < 0.1  # along y = 0, between the two at (3, +-0.8)
    rec = _record(gap_run, "none")
    assert rec["success"] == 1.0 and rec["group_passes"] == 1.0
    assert rec["path_length"] == pytest.approx(6.0, abs=0.3)


@needs_skimage
@pytest.mark.parametrize("layer", ["proxemics", "gat"])
def test_a_social_layer_at_a_high_factor_keeps_the_robot_further_from_people(gap_run, layer):
    plain, social = _record(gap_run, "none"), _record(gap_run, layer)
    assert social["success"] == 1.0
    assert social["min_dist"] > plain["min_dist"] + 0.2
    assert social["within_1.2"] < plain["within_1.2"]
    assert social["group_passes"] == 0.0  # around the pair, not between them
    assert social["path_length"] > plain["path_length"]


@needs_skimage
def test_the_time_of_each_layer_is_tallied_by_part(gap_run):
    """--timings: where a run's time went, layer by layer (docs/speed.md)."""
    from sngnn_ros.offline.navigate.timing import format_timings

    t = gap_run["timings"]
    assert set(t) == {"none", "proxemics", "gat"}
    first = {name: len(gap_run["kept"]["paths"][f"{name}@20"]) - 1 for name in t}
    for name, parts in t.items():  # one run per episode (one factor); its periods
        assert parts["runs"] == gap_run["episodes"] and parts["periods"] > first[name]
        assert parts["run"] >= parts.get("map", 0.0) + parts["plan costs"] \
            + parts["plan search"] > 0
    assert "maps" not in t["none"] and t["gat"]["maps"] == t["gat"]["periods"]
    assert t["gat"]["map"] >= t["gat"]["scorer"] > 0 and t["gat"]["poses"] > 0
    table = format_timings(t, gap_run["seconds"], 1)
    assert table.count("\n| ") == 4 and "| gat | 2 |" in table  # a row per layer


def _tool(name: str, monkeypatch):
    """tools/NAME.py loaded as a module (registered, for its dataclasses; tools/ on the path,
    as when it runs as a script, for the tools it imports)."""
    tools = Path(__file__).resolve().parent.parent / "tools"
    monkeypatch.syspath_prepend(str(tools))
    spec = importlib.util.spec_from_file_location(name, tools / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
    return module


def test_field_profile_tells_cells_ahead_of_beside_and_behind_a_walker(monkeypatch):
    from sngnn_ros.core.costmap import GridGeometry

    fp = _tool("field_profile", monkeypatch)
    grid = GridGeometry(-2.0, -2.0, 0.1, 40, 40)
    walker = np.array([[0.0, 0.0, 1.0, 0.0, 0.0], [0.0, 1.8, 0.0, 0.0, 0.0]])  # + a stander
    where = fp.where_of(grid, walker, min_speed=0.2)

    def at(x, y):
        return fp.WHERE[where[int((y + 2.0) / 0.1), int((x + 2.0) / 0.1)]]

    assert at(1.0, 0.05) == "ahead of a walker" and at(-1.0, 0.05) == "behind a walker"
    assert at(0.05, -1.0) == "beside a walker" and at(0.05, 1.5) == "standing"
    d = fp.cell_distances(grid, walker)
    assert d[20, 30] == pytest.approx(np.hypot(1.05, 0.05))


def test_field_profile_prices_each_shape_of_the_cost_against_the_labels(monkeypatch):
    fp = _tool("field_profile", monkeypatch)
    label = np.array([0.0, 50.0, 100.0])
    mse = fp.shaped_mse(label, label.copy(), (20.0, 80.0))
    assert mse["linear"] == 0.0
    assert mse["cost_exponent 2"] == pytest.approx(np.mean([0.0, 0.25**2, 0.0]))
    assert mse["ramp 20..80"] == pytest.approx(0.0)  # 0 -> 0, 50 -> 50, 100 -> 100


@needs_skimage
def test_made_maps_run_beside_the_layers_as_the_radial_diagnostic_makes_them(gap_run, tmp_path,
                                                                             monkeypatch):
    """run_benchmark(maps=...): tools/radial_map.py's maps (a cost by distance to the nearest
    person, the same on every side) are driven as a layer's are."""
    from sngnn_ros.offline.navigate.run import run_benchmark

    radial_map = _tool("radial_map", monkeypatch)
    d = (np.arange(int(radial_map.REACH / radial_map.STEP) + 1) + 0.5) * radial_map.STEP
    made = radial_map.RadialMap("made", 99.0 * np.exp(-d**2 / (2 * 0.7**2)))
    run = run_benchmark(gap_crowd(tmp_path / "seq"), [], [20.0], maps=[made])
    assert {r["layer"] for r in run["records"]} == {"walker", "made"}
    plain, social = _record(gap_run, "none"), _record(run, "made")
    assert social["success"] == 1.0 and social["group_passes"] == 0.0  # around the pair
    assert social["min_dist"] > plain["min_dist"] + 0.2


@needs_skimage
def test_cli_runs_on_a_tiny_folder(tmp_path):
    from sngnn_ros.cli import main

    gap_crowd(tmp_path / "data" / "seq")
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["navigate", "--data", str(tmp_path / "data"), "--episodes", "2",
                   "--layer", "none", "proxemics+motion", "--factors", "3", "--json",
                   "--figure", str(tmp_path / "ep.png"), "--out", str(tmp_path / "r.json")])
    assert rc == 0
    result = json.loads(out.getvalue().strip().splitlines()[-1])
    assert result["episodes"] == 2 and result["partial"] is False
    rows = {(r["layer"], r["folder"]) for r in result["summary"]}
    assert rows == {(layer, folder) for layer in ("none", "proxemics+motion", "walker")
                    for folder in ("seq", "all")}
    assert (tmp_path / "ep.png").stat().st_size > 0
    assert "| none | 3 | 2 |" in out.getvalue()
    again = io.StringIO()  # the saved result reported again, without running
    with contextlib.redirect_stdout(again):
        assert main(["navigate", "--from", str(tmp_path / "r.json"), "--json",
                     "--curves", str(tmp_path / "curves.png")]) == 0
    reported = json.loads(again.getvalue().strip().splitlines()[-1])
    assert json.dumps(reported["summary"]) == json.dumps(result["summary"])  # NaN == NaN
    assert (tmp_path / "curves.png").stat().st_size > 0
    assert result["settings"]["planner"]["search"] == "dijkstra"  # the record names its search


@needs_skimage
def test_both_searches_drive_the_robot_through_the_crowd(tmp_path, monkeypatch):
    """--search astar beside the default Dijkstra search: both find paths of the least cost,
    so on the gap's crowd both layers reach the goal on either; and tools/same_figures.py
    pairs the two runs record by record."""
    from sngnn_ros.cli import main

    gap_crowd(tmp_path / "data" / "seq")
    runs = {}
    for search in ("astar", "dijkstra"):
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            assert main(["navigate", "--data", str(tmp_path / "data"), "--episodes", "2",
                         "--layer", "none", "proxemics", "--factors", "3", "--json",
                         "--search", search, "--out", str(tmp_path / f"{search}.json")]) == 0
        runs[search] = json.loads(out.getvalue().strip().splitlines()[-1])
        assert runs[search]["settings"]["planner"]["search"] == search
    for search, run in runs.items():
        reached = [r["success"] for r in run["records"] if r["layer"] != "walker"]
        assert len(reached) == 4 and all(reached), search
    same = _tool("same_figures", monkeypatch)
    a, b = (same._records(str(tmp_path / f"{s}.json")) for s in ("dijkstra", "astar"))
    rows = same.compare(a, b, ("success", "within_1.2"))
    assert {(r["layer"], r["n"]) for r in rows} == {("none", 2), ("proxemics", 2)}
    assert all(r["success"][2] == 0.0 for r in rows)  # both reach the goal every time
    itself = same.compare(a, a, ("success", "within_1.2"))
    assert all(r["identical"] == r["n"] and r["within_1.2"][2:] == (0.0, 0.0, 0.0)
               for r in itself)
    # --rename: a layer of another name in A (an option spelt out) pairs with B's
    spelt = json.loads((tmp_path / "dijkstra.json").read_text())
    for r in spelt["records"]:
        r["layer"] = "proxemics{grid_mode=room}" if r["layer"] == "proxemics" else r["layer"]
    (tmp_path / "spelt.json").write_text(json.dumps(spelt))
    renamed = same._records(str(tmp_path / "spelt.json"), {"proxemics{grid_mode=room}":
                                                           "proxemics"})
    rows = same.compare(renamed, a, ("success",))
    assert {(r["layer"], r["n"], r["identical"]) for r in rows} == {("none", 2, 2),
                                                                    ("proxemics", 2, 2)}


def test_layer_names_give_model_motion_and_cost_exponent():
    from sngnn_ros.offline.navigate.layers import Layer, layer_config

    layer = Layer.parse("gat+motion^2")
    assert (layer.model, layer.motion, layer.exponent) == ("gat", True, 2.0)
    cfg = layer_config(layer)
    assert cfg.cost_exponent == 2.0 and cfg.motion_horizon_s > 0
    assert Layer.parse("proxemics").exponent == 1.0
    for bad in ("none^2", "gat^0", "gat^x", "gat^9", "^2"):
        with pytest.raises(ValueError):
            Layer.parse(bad)


def test_a_layer_sets_other_node_parameters_checked_as_the_node_checks_them():
    """{NAME=VALUE,...} after the name: those parameters for that layer's maps only; one the
    node would refuse, or one the name or the benchmark sets, is refused."""
    from sngnn_ros.offline.navigate.layers import Layer, layer_config

    layer = Layer.parse("gat+motion^2{nearest_people=4, heading_mode=mean}")
    assert (layer.model, layer.motion, layer.exponent) == ("gat", True, 2.0)
    cfg = layer_config(layer)
    assert (cfg.nearest_people, cfg.heading_mode, cfg.cost_exponent) == (4, "mean", 2.0)
    assert cfg.motion_horizon_s > 0 and not cfg.inference_process
    assert layer_config(Layer.parse("gat+motion")).nearest_people == 20  # the node's default
    for bad, why in (("gat{nearest_people=-1}", "outside"), ("gat{colour=1}", "unknown"),
                     ("none{nearest_people=4}", "no map"), ("gat{cost_exponent=2}", "set by"),
                     ("gat{motion_horizon_s=1}", "set by"), ("gat{}", "last"),
                     ("gat{nearest_people}", "NAME=VALUE"),
                     ("gat{nearest_people=4}^2", "none, proxemics, gat")):
        with pytest.raises(ValueError, match=why):
            Layer.parse(bad)


def test_cli_refuses_an_unknown_layer(tmp_path, capsys):
    from sngnn_ros.cli import main

    gap_crowd(tmp_path / "seq")
    if importlib.util.find_spec("skimage") is None:
        assert main(["navigate", "--data", str(tmp_path / "seq")]) == 2
        assert "scikit-image" in capsys.readouterr().err
        return
    assert main(["navigate", "--data", str(tmp_path / "seq"), "--layer", "kalman"]) == 2
    assert "none, proxemics, gat" in capsys.readouterr().err


def test_rest_runs_exactly_the_episodes_a_capped_run_leaves_out():
    """--rest (settings chosen on episodes the reported run does not use): the capped pick and
    its rest split the list, each in the list's order; no cap leaves no rest."""
    from sngnn_ros.offline.navigate.run import pick

    eps = list(range(414))
    chosen, rest = pick(eps, 300), pick(eps, 300, rest=True)
    assert len(chosen) == 300 and len(rest) == 114
    assert sorted(chosen + rest) == eps and not set(chosen) & set(rest)
    assert chosen == sorted(chosen) and rest == sorted(rest)
    assert pick(eps, 0, rest=True) == [] and pick(eps, 500, rest=True) == []


@needs_skimage
def test_cli_refuses_rest_without_a_cap(tmp_path, capsys):
    from sngnn_ros.cli import main

    gap_crowd(tmp_path / "seq")
    assert main(["navigate", "--data", str(tmp_path / "seq"), "--rest"]) == 2
    assert "--rest needs --episodes" in capsys.readouterr().err


@needs_skimage
def test_a_run_split_in_shards_joins_back_to_the_whole_run(tmp_path):
    from sngnn_ros.cli import main

    write_sequence(tmp_path / "data" / "seq", {  # three walkers abreast past two standing
        1: walk(0.0, 0.0, 1.0, 0.0), 2: walk(0.0, 1.5, 1.0, 0.0), 3: walk(0.0, -1.5, 1.0, 0.0),
        4: [(2.0, 0.8)] * 25, 5: [(2.0, -0.8)] * 25})
    common = ["navigate", "--data", str(tmp_path / "data"), "--layer", "none",
              "--factors", "3", "--json"]

    def run(*extra: str) -> dict:
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            assert main([*extra]) == 0
        return json.loads(out.getvalue().strip().splitlines()[-1])

    whole = run(*common)
    assert whole["episodes"] >= 3  # so that both shards hold episodes, one of them two
    for k in (0, 1):
        part = run(*common, "--shard", f"{k}/2", "--out", str(tmp_path / f"s{k}.json"))
        assert part["episodes"] == len(range(k, whole["episodes"], 2))
    joined = run("navigate", "--json", "--from", str(tmp_path / "s1.json"),
                 str(tmp_path / "s0.json"))
    assert joined["episodes"] == whole["episodes"]
    assert json.dumps(joined["records"]) == json.dumps(whole["records"])  # order; NaN == NaN
    assert json.dumps(joined["summary"]) == json.dumps(whole["summary"])
    with contextlib.redirect_stderr(io.StringIO()) as err:  # one shard twice: refused
        assert main(["navigate", "--from", str(tmp_path / "s0.json"),
                     str(tmp_path / "s0.json")]) == 2
    assert "shards 0/2 .. 1/2" in err.getvalue()
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main([*common, "--shard", "2/2"]) == 2
    assert "0 <= K < N" in err.getvalue()
    # a run of another layer on the same episodes joins the shards side by side
    other = [*common[:3], "--layer", "proxemics", "--factors", "3", "--json"]
    run(*other, "--out", str(tmp_path / "p.json"))
    both = run("navigate", "--json", "--from", str(tmp_path / "s0.json"),
               str(tmp_path / "s1.json"), str(tmp_path / "p.json"))
    n = {layer: sum(r["layer"] == layer for r in both["records"])
         for layer in ("none", "proxemics", "walker")}
    assert n == dict.fromkeys(n, whole["episodes"])
    # and a run of the same layer at another factor adds that factor to its curve
    run(*other[:-3], "--factors", "8", "--json", "--out", str(tmp_path / "p8.json"))
    more = run("navigate", "--json", "--from", str(tmp_path / "p.json"),
               str(tmp_path / "p8.json"))
    assert more["factors"] == [3.0, 8.0]
    assert sorted({r["factor"] for r in more["records"] if r["layer"] == "proxemics"}) == [3, 8]
    run(*other, "--episodes", "1", "--out", str(tmp_path / "p1.json"))
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(["navigate", "--from", str(tmp_path / "s0.json"), str(tmp_path / "s1.json"),
                     str(tmp_path / "p1.json")]) == 2
    assert "the same episodes" in err.getvalue()


# ------------------------------------------------------------------ curves at equal SPL
def _curve_records(rng, n: int, shift: float) -> list[dict]:
    """Records of two layers over n episodes: for each, SPL falls and time near people
    falls with the factor; layer 'b' spends `shift` more of the time near people than 'a'
    at the same SPL, episode by episode, with a wide spread between episodes."""
    out = []
    for e in range(n):
        crowd = rng.uniform(0.1, 0.5)  # this episode's own density: common to both layers
        for layer, extra in (("a", 0.0), ("b", shift)):
            for w, spl in ((1.0, 0.95), (3.0, 0.85), (8.0, 0.7), (20.0, 0.55)):
                spl_e = spl + rng.normal(0, 0.02)
                out.append({"folder": "s", "person": e, "start": 0, "layer": layer,
                            "factor": w, "spl": spl_e,
                            "within_1.2": crowd * spl_e + extra + rng.normal(0, 0.005)})
    return out


def test_curves_are_compared_at_equal_spl_paired_over_episodes():
    from sngnn_ros.offline.navigate.curves import compare_curves, curve_at

    assert curve_at(np.array([0.9, 0.5]), np.array([0.3, 0.1]), 0.7) == pytest.approx(0.2)
    assert math.isnan(curve_at(np.array([0.9, 0.5]), np.array([0.3, 0.1]), 0.95))
    rng = np.random.default_rng(3)
    worse = compare_curves(_curve_records(rng, 40, 0.02), "b", "a", "within_1.2")
    assert [d.level for d in worse] == [0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9]
    for d in worse:  # 2 points more near people, resolved although episodes spread by 40
        assert d.mean == pytest.approx(0.02, abs=0.005) and 0 < d.low < d.mean < d.high
    same = compare_curves(_curve_records(rng, 40, 0.0), "a", "b", "within_1.2")
    assert all(d.low < 0 < d.high for d in same)
    with pytest.raises(ValueError, match="no records"):
        compare_curves(_curve_records(rng, 3, 0.0), "a", "c", "within_1.2")


# ------------------------------------------------------------------ --ros's pieces (no ROS here)
def _rec(person: int, layer: str, **metrics: float) -> dict:
    return {"folder": "seq", "person": person, "start": 0, "layer": layer, "factor": 3.0,
            **metrics}


def test_agreement_pairs_episodes_and_reads_each_mean_against_the_others_interval():
    from sngnn_ros.offline.navigate.agreement import agreement, format_agreement

    records = [_rec(p, "gat", min_dist=d, success=1.0) for p, d in enumerate([0.5, 0.7, 0.9])]
    records += [_rec(p, "gat (ros)", min_dist=d + 0.01, success=float(p != 2))
                for p, d in enumerate([0.5, 0.7, 0.9])]
    records.append(_rec(9, "gat (ros)", min_dist=5.0, success=1.0))  # not in process: left out
    rows = {r["metric"]: r for r in agreement(records, "gat", "gat (ros)", 3.0,
                                               ("min_dist", "success"))}
    assert rows["min_dist"]["n"] == 3 and rows["min_dist"]["agree"]
    assert rows["min_dist"]["diff"][0] == pytest.approx(0.01)
    assert rows["min_dist"]["offline"][0] == pytest.approx(0.7)
    assert not rows["success"]["agree"]  # [1, 1] against a mean of 2/3
    table = format_agreement(list(rows.values()), "gat", "gat (ros)")
    assert "| success % | 3 | 100.0 [100.0, 100.0] |" in table and "| no |" in table


def test_the_node_is_given_the_in_process_maps_configuration():
    from sngnn_ros.offline.navigate.layers import Layer, layer_config
    from sngnn_ros.ros.navigate_replay import node_params

    params = dict(p.split(":=") for p in node_params(Layer.parse("gat+motion"), 10.0, 0.3))
    cfg = layer_config(Layer.parse("gat+motion"))
    assert params["motion_horizon_s"] == repr(cfg.motion_horizon_s) != "0.0"
    assert params["resolution"] == "0.05" and params["grid_width_m"] == "8.0"
    assert params["grid_mode"] == "auto" and params["room_grid_max_cells"] == "65536"
    assert params["rate_hz"] == "10.0" and params["people_type"] == "people_msgs"
    assert params["threads"] == "1" and params["infer_interactions"] == "true"
    assert params["cost_exponent"] == "1.0"
    assert dict(p.split(":=") for p in node_params(Layer.parse("gat+motion^2"), 10.0, 0.3)
                )["cost_exponent"] == "2.0"
    assert "model_path" not in params  # the shipped model, as in process
    tuned = dict(p.split(":=") for p in node_params(
        Layer.parse("gat+motion{nearest_people=4,markers=true}"), 10.0, 0.3))
    assert tuned["nearest_people"] == "4" and tuned["markers"] == "true"
    assert "markers" not in params
    still = dict(p.split(":=") for p in node_params(Layer.parse("gat"), 10.0, 0.3))
    assert still["motion_horizon_s"] == "0.0"
    with pytest.raises(ValueError, match="not the estimator's network"):
        node_params(Layer.parse("proxemics+motion"), 10.0, 0.3)


def test_the_people_msgs_prefix_goes_first_on_the_childs_paths(tmp_path):
    from sngnn_ros.commands.navigate_ros import overlay_env

    site = tmp_path / "lib" / "python3.11" / "site-packages" / "people_msgs"
    site.mkdir(parents=True)
    env = overlay_env(str(tmp_path), {"LD_LIBRARY_PATH": "/venv/lib", "AMENT_PREFIX_PATH": "/v"})
    assert env["LD_LIBRARY_PATH"] == f"{tmp_path}/lib:/venv/lib"
    assert env["PYTHONPATH"] == str(site.parent)
    assert env["AMENT_PREFIX_PATH"] == f"{tmp_path}:/v"
    assert overlay_env(None, {"A": "1"}) == {"A": "1"}
    with pytest.raises(ValueError, match="no people_msgs"):
        overlay_env(str(tmp_path / "nowhere"), {})


def test_cli_compares_two_layers_of_a_saved_run(tmp_path, capsys):
    from sngnn_ros.cli import main

    rng = np.random.default_rng(5)
    records = _curve_records(rng, 30, 0.03)
    from sngnn_ros.offline.navigate.metrics import METRICS

    for r in records:
        r.update({m: 1.0 for m in METRICS if m not in r}, **{"within_0.5": 0.1 * r["within_1.2"]})
    (tmp_path / "r.json").write_text(json.dumps({"records": records, "episodes": 30}))
    assert main(["navigate", "--from", str(tmp_path / "r.json"), "--compare", "b", "a",
                 "--json"]) == 0
    out = capsys.readouterr().out
    assert "b minus a at equal SPL" in out and "| within_1.2 | >+" in out
    rows = json.loads(out.strip().splitlines()[-1])["compare"]
    assert {r["metric"] for r in rows} == {"within_0.5", "within_1.2"}
    assert all(r["low"] > 0 for r in rows if r["metric"] == "within_1.2")


def test_cli_compares_each_sequence_on_its_own_with_by_sequence(tmp_path, capsys):
    """--by-sequence: a gap that is only in one sequence shows there and not in the other."""
    from sngnn_ros.cli import main
    from sngnn_ros.offline.navigate.metrics import METRICS

    rng = np.random.default_rng(7)
    records = _curve_records(rng, 30, 0.03)
    for r in _curve_records(rng, 30, 0.0):  # a second sequence where b is a's twin
        records.append(r | {"folder": "t", "person": r["person"] + 100})
    for r in records:
        r.update({m: 1.0 for m in METRICS if m not in r}, **{"within_0.5": 0.1 * r["within_1.2"]})
    (tmp_path / "r.json").write_text(json.dumps({"records": records, "episodes": 60}))
    assert main(["navigate", "--from", str(tmp_path / "r.json"), "--compare", "b", "a",
                 "--by-sequence", "--json"]) == 0
    out = capsys.readouterr().out
    assert "b minus a at equal SPL, s only" in out and "b minus a at equal SPL, t only" in out
    rows = json.loads(out.strip().splitlines()[-1])["compare"]
    assert {r["folder"] for r in rows} == {"all", "s", "t"}
    gap = [r for r in rows if r["metric"] == "within_1.2" and math.isfinite(r["low"])]
    assert all(r["low"] > 0 for r in gap if r["folder"] == "s")
    twin = [r for r in gap if r["folder"] == "t"]
    assert twin and all(r["low"] < 0 < r["high"] for r in twin)


@needs_skimage
@pytest.mark.slow
def test_a_crowd_run_on_two_processes_gives_the_records_of_one(gap_run, tmp_path_factory):
    from sngnn_ros.offline.navigate.layers import Layer
    from sngnn_ros.offline.navigate.run import run_benchmark

    folder = gap_crowd(tmp_path_factory.mktemp("crowd2") / "seq")
    layers = [Layer.parse(s) for s in ("none", "proxemics", "gat")]
    two = run_benchmark(folder, layers, [20.0], keep=0, jobs=2, quiet=True)
    assert json.dumps(two["records"]) == json.dumps(gap_run["records"])  # NaN == NaN
    assert two["kept"] == gap_run["kept"]
    counts = ("runs", "periods", "maps", "poses")  # the same work, tallied in two processes
    assert {k: {c: t.get(c) for c in counts} for k, t in two["timings"].items()} == \
        {k: {c: t.get(c) for c in counts} for k, t in gap_run["timings"].items()}
