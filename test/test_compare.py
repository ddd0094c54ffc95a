"""`sngnn compare`: every seed of every row trained once, resumable, tabulated, costed.

The rows here are tiny and train for two epochs on the bundled fixture; the real
plan is the same code with the teacher's recipe (docs/architectures.md).
"""

from __future__ import annotations

import io
import shutil

import pytest

from sngnn_ros.offline.search.compare import (
    PLAN,
    Row,
    measure_costs,
    read_record,
    run_plan,
    select_rows,
    table,
)


@pytest.fixture
def short(fixture_path):
    return ["--train", str(fixture_path), "--dev", str(fixture_path), "--epochs", "2"]


def test_each_seed_is_trained_once_and_a_rerun_trains_nothing(tmp_path, short, fixture_path):
    row = Row("gcn", 1, hidden=8, layers=2)
    results, runs = tmp_path / "r.jsonl", tmp_path / "runs"
    assert run_plan([row], (1, 2), results, runs, jobs=2, train_args=short,
                    log=io.StringIO()) == 0
    recs = read_record(results)
    assert sorted(r["seed"] for r in recs) == [1, 2]
    assert recs[0]["sha256"] != recs[1]["sha256"], "two seeds gave the same weights"
    assert all(r["parameters"] > 0 and r["epochs_run"] == 2 for r in recs)
    assert "--seed 1" in [r for r in recs if r["seed"] == 1][0]["command"]
    stamps = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.pt")}

    log = io.StringIO()
    assert run_plan([row], (1, 2), results, runs, train_args=short, log=log) == 0
    assert "2 runs recorded, 0 to go" in log.getvalue()
    # the record lost a line (driver killed after the run): the checkpoint is adopted
    lines = results.read_text().splitlines()
    results.write_text(lines[0] + "\n")
    assert run_plan([row], (1, 2), results, runs, train_args=short, log=io.StringIO()) == 0
    assert len(read_record(results)) == 2
    assert {p.name: p.stat().st_mtime_ns for p in runs.glob("*.pt")} == stamps

    text = table([row], results)
    assert "| gcn | 1 | 2×8 |" in text and " ± " in text and "| — |" in text  # no cost yet
    measure_costs([row], results, fixture_path, log=io.StringIO())
    cost = [r for r in read_record(results) if r["kind"] == "cost"]
    assert len(cost) == 1 and cost[0]["us_per_pose"] > 0 and cost[0]["poses"] == 6400
    assert f"| {cost[0]['us_per_pose']:.1f} |" in table([row], results)
    measure_costs([row], results, fixture_path, log=io.StringIO())  # measured once only
    assert len([r for r in read_record(results) if r["kind"] == "cost"]) == 1
    # re-timed after an engine change: the record keeps both, the table shows the newest
    measure_costs([row], results, fixture_path, log=io.StringIO(), again=True)
    costs = [r for r in read_record(results) if r["kind"] == "cost"]
    assert len(costs) == 2
    assert f"| {costs[-1]['us_per_pose']:.1f} |" in table([row], results)


def test_a_checkpoint_of_another_seed_is_not_adopted(tmp_path, short):
    row = Row("gcn", 1, hidden=8, layers=2)
    results, runs = tmp_path / "r.jsonl", tmp_path / "runs"
    assert run_plan([row], (1,), results, runs, train_args=short, log=io.StringIO()) == 0
    shutil.copy(runs / "gcn_t1_s1.pt", runs / "gcn_t1_s2.pt")
    assert run_plan([row], (2,), results, runs, train_args=short, log=io.StringIO()) == 0
    a, b = read_record(results)
    assert b["seed"] == 2 and a["sha256"] != b["sha256"], "seed 1's weights were taken for seed 2"


def test_a_failed_run_is_reported_and_not_recorded(tmp_path, fixture_path):
    log = io.StringIO()
    bad = ["--train", str(tmp_path / "missing.json"), "--dev", str(fixture_path)]
    assert run_plan([Row("gcn", 1, hidden=8, layers=2)], (1,), tmp_path / "r.jsonl",
                    tmp_path / "runs", train_args=bad, log=log) == 1
    assert "FAILED" in log.getvalue() and read_record(tmp_path / "r.jsonl") == []


def test_the_plan_covers_the_papers_table_on_its_transforms() -> None:
    required = {(r.arch, r.transform) for r in select_rows("all", optional=False)}
    assert required == {("gat", 1), ("gcn", 1), ("rgcn", 2), ("ggnn", 2),
                        ("rgcn_gat_stacked", 2), ("rgcn_gat_interleaved", 2),
                        ("rgcn_gat_decreasing", 2)}
    assert len(select_rows("all", optional=True)) == len(PLAN) == 9
    assert [r.name for r in select_rows("gat_t1,ggnn_t1", False)] == ["gat_t1", "ggnn_t1"]
    with pytest.raises(ValueError, match="unknown row"):
        select_rows("gat_t3", False)
    # every row is 5 layers of width 64, the shape of the shipped teacher (2 heads x 32)
    assert {(r.layers, r.hidden * (r.heads if r.arch == "gat" else 1)) for r in PLAN} == {(5, 64)}
