"""`sngnn search` / `sngnn table` on Optuna (issue #15): paired trials, resumable SQLite
storage, two worker processes sharing one study, pruning recorded and replayable, the
old JSON-lines record imported, and the committed tables regenerated from the study.
All on the SocNav1 fixture with tiny epochs.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna", reason="needs Optuna (the `search` extra)")

from sngnn_ros.offline.search import study as search_mod  # noqa: E402
from sngnn_ros.offline.search.defaults import (  # noqa: E402
    DEFAULT_PRUNER,
    PRUNER_NAMES,
    hide_password,
)
from sngnn_ros.offline.search.pruners import PRUNERS, make_pruner, replay  # noqa: E402
from sngnn_ros.offline.search.study import (  # noqa: E402
    SPACES,
    SearchConfig,
    distributions,
    run_search,
    sample_hyper,
    study_name,
    trial_configs,
)
from sngnn_ros.offline.search.table import (  # noqa: E402
    MARK_BEGIN,
    MARK_END,
    PRUNE_BEGIN,
    PRUNE_END,
    import_jsonl,
    read_study,
    render_pruners,
    render_table,
    write_between,
)

REPO = Path(__file__).resolve().parents[1]


def _url(tmp_path: Path, name: str = "s.db") -> str:
    return f"sqlite:///{tmp_path / name}"


def _run(fixture_scenes, url, archs=("gcn", "rgcn"), trials=1, epochs=1, pruner="none", **kw):
    return run_search(fixture_scenes[40:], fixture_scenes[:40], archs, (2,), trials,
                      SearchConfig(epochs=epochs), storage=url, pruner=pruner,
                      log=io.StringIO(), **kw)


def test_trials_are_seeded_paired_and_in_range():
    for space in SPACES:
        search = SearchConfig(space=space, lr_range="paper")
        dists = distributions(search)
        for k in range(20):
            h = sample_hyper(search, k)
            assert h == sample_hyper(search, k)
            assert set(h) == set(dists) and all(dists[n]._contains(v) for n, v in h.items())
            for name, (lo, hi) in SPACES[space].items():
                assert lo <= h[name] <= hi
            assert 1e-6 <= h["lr"] <= 1e-4 and 0 <= h["weight_decay"] <= 1e-6
            assert 0.1 <= h["alpha"] <= 0.3
    search = SearchConfig()
    gat, tc_gat = trial_configs("gat", 1, 3, search)
    rgcn, tc_rgcn = trial_configs("rgcn", 2, 3, search)
    assert tc_gat == tc_rgcn and 1e-4 <= tc_gat.lr <= 5e-3  # the same trial k for every arch
    assert gat.hidden == rgcn.hidden // rgcn.heads and gat.layers == rgcn.layers  # units/head
    assert (gat.transform, rgcn.transform) == (1, 2)
    assert tuple(PRUNERS) == PRUNER_NAMES


def test_search_is_paired_resumes_and_tables(fixture_scenes, tmp_path):
    url = _url(tmp_path)
    done = _run(fixture_scenes, url, trials=2, command="sngnn search ...")
    assert [(t.user_attrs["arch"], t.user_attrs["k"]) for t in done] == [
        ("gcn", 0), ("rgcn", 0), ("gcn", 1), ("rgcn", 1)]  # round-robin, k first
    assert all(t.state == optuna.trial.TrialState.COMPLETE and t.value > 0 for t in done)
    for k in (0, 1):  # trial k: the same seeded draw in every study
        params = [t.params for t in done if t.user_attrs["k"] == k]
        assert params[0] == params[1] == pytest.approx(sample_hyper(SearchConfig(), k))
    assert _run(fixture_scenes, url, trials=2) == []  # a rerun resumes: nothing left
    assert [t.user_attrs["k"] for t in _run(fixture_scenes, url, trials=3)] == [2, 2]
    with pytest.raises(ValueError, match="other settings"):
        _run(fixture_scenes, url, epochs=2)

    rows = read_study(url, "sngnn")
    assert len(rows) == 6 and {r["state"] for r in rows} == {"complete"}
    assert all(r["host"]["cpu"] and len(r["history"]) == 1 for r in rows)
    doc = tmp_path / "doc.md"
    doc.write_text(f"# Title\n\nintro\n\n{MARK_BEGIN}\nold\n{MARK_END}\n\noutro\n")
    write_between(doc, render_table(rows))
    text = doc.read_text()
    assert text.startswith("# Title\n\nintro") and text.endswith("outro\n") and "old" not in text
    line = {row.split("|")[1].strip(): row for row in text.splitlines() if row.startswith("| ")}
    assert "0.02827" in line["rgcn"] and line["gcn"].rstrip().endswith("| — |")
    assert "| 3 |" in line["gcn"] and "sngnn search ..." in text and "Host: " in text


def test_pruned_trials_stay_in_the_record(fixture_scenes, tmp_path, monkeypatch):
    """A pruned trial ends after the epoch its pruner said so, and is marked pruned."""
    monkeypatch.setattr(search_mod, "make_pruner", lambda name, epochs:
                        optuna.pruners.ThresholdPruner(upper=0.0, n_warmup_steps=2))
    done = _run(fixture_scenes, _url(tmp_path), archs=("gcn",), trials=2, epochs=4)
    assert [t.state for t in done] == [optuna.trial.TrialState.PRUNED] * 2
    assert all(t.user_attrs["epochs_run"] == 2 and len(t.intermediate_values) == 2 for t in done)
    rows = read_study(_url(tmp_path), "sngnn")
    assert [r["state"] for r in rows] == ["pruned", "pruned"]
    assert "| gcn | 2 | 2 (2 pruned) | — |" in render_table(rows)


def test_replay_is_what_live_pruning_does(fixture_scenes, tmp_path):
    """The pruner measurement replays unpruned curves; on one machine that must be exactly
    what the pruner does live (training is deterministic)."""
    free = _run(fixture_scenes, _url(tmp_path), archs=("gcn",), trials=6, epochs=3)
    curves = [[v for _, v in sorted(t.intermediate_values.items())] for t in free]
    replayed = replay(curves, make_pruner("halving", 3))
    live = _run(fixture_scenes, _url(tmp_path), archs=("gcn",), trials=6, epochs=3,
                pruner="halving", study="live")
    assert [(t.state == optuna.trial.TrialState.PRUNED, len(t.intermediate_values))
            for t in live] == [(r.pruned, r.epochs) for r in replayed]
    assert any(r.pruned for r in replayed) and not all(r.pruned for r in replayed)
    table = render_pruners(read_study(_url(tmp_path), "sngnn"))
    assert all(f"| {name} |" in table for name in PRUNERS)


def _worker(url: str, fixture_path: Path) -> subprocess.Popen:
    exe = shutil.which("sngnn") or str(Path(sys.executable).with_name("sngnn"))
    if not Path(exe).exists():
        pytest.skip("sngnn entry point not installed (run tools/bootstrap)")
    # 15 epochs: the trials must outlast the second process's start-up (torch's import) on a
    # loaded machine, or the first may take them all (with 6, the test failed once under
    # full-suite load, most likely so)
    return subprocess.Popen(
        [exe, "search", "--train", str(fixture_path), "--dev", str(fixture_path), "--arch",
         "gcn,rgcn", "--transform", "2", "--trials", "5", "--epochs", "15", "--storage", url,
         "--pruner", "none"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_two_processes_share_one_study(fixture_path, tmp_path):
    """Two `sngnn search` processes on one SQLite file split the trials: each (arch, k) runs
    exactly once, and both processes do some of them."""
    url = _url(tmp_path)
    workers = [_worker(url, fixture_path) for _ in range(2)]
    outs = [w.communicate(timeout=300)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], outs
    ran = [sum(line.startswith("[") for line in out.splitlines()) for out in outs]
    assert sum(ran) == 10 and min(ran) >= 1, outs
    storage = search_mod.open_storage(url)
    for arch in ("gcn", "rgcn"):
        trials = optuna.load_study(study_name=study_name("sngnn", arch, 2),
                                   storage=storage).get_trials()
        complete = sorted(t.user_attrs["k"] for t in trials
                          if t.state == optuna.trial.TrialState.COMPLETE)
        assert complete == [0, 1, 2, 3, 4], [(t.number, t.state, t.user_attrs) for t in trials]
        assert all("skipped" in t.user_attrs for t in trials
                   if t.state != optuna.trial.TrialState.COMPLETE)


def _legacy_rows(fixture_scenes, tmp_path) -> Path:
    """A results file in the old JSON-lines format (what `sngnn search` wrote before Optuna)."""
    search = SearchConfig(epochs=1)
    lines = []
    for k in range(2):
        mc, tc = trial_configs("gcn", 2, k, search)
        lines.append(json.dumps({
            "arch": "gcn", "transform": 2, "trial": k, "search": search.__dict__,
            "model_config": mc.__dict__, "train_config": tc.__dict__, "dev_mse": 0.03 - k / 100,
            "best_epoch": 1, "epochs_run": 1, "seconds": 2.0, "params": 10,
            "history": [[1, 0.05, 0.03 - k / 100]], "command": "sngnn search --old",
            "host": {"machine": "x86_64", "cpus": 2, "threads": 1, "torch": "2.13.0+cpu"}}))
    path = tmp_path / "old.jsonl"
    path.write_text("\n".join(lines) + '\n{"arch": "gcn", "torn')  # a kill while writing
    return path


def test_old_results_are_imported_once(fixture_scenes, tmp_path):
    old, url = _legacy_rows(fixture_scenes, tmp_path), _url(tmp_path)
    assert import_jsonl(old, url, "sngnn") == 2
    assert import_jsonl(old, url, "sngnn") == 0  # again: nothing added
    rows = read_study(url, "sngnn")
    assert sorted(r["dev_mse"] for r in rows) == pytest.approx([0.02, 0.03])
    assert {r["imported_from"] for r in rows} == {"old.jsonl"}
    table = render_table(rows)
    assert "| gcn | 2 | 2 | 0.02000 |" in table and "CPU model not recorded" in table
    # the imported trials are the paired ones: a search with their settings skips them
    assert _run(fixture_scenes, url, archs=("gcn",), trials=2) == []
    bad = tmp_path / "bad.jsonl"
    row = json.loads(old.read_text().splitlines()[0])
    row["train_config"]["lr"] *= 2
    bad.write_text(json.dumps(row) + "\n")
    with pytest.raises(ValueError, match="paired draw"):
        import_jsonl(bad, _url(tmp_path, "b.db"), "sngnn")


def test_committed_tables_come_from_the_committed_study():
    """docs/architectures.md holds what `sngnn table` renders from docs/architectures.db."""
    db = REPO / "docs" / "architectures.db"
    doc = (REPO / "docs" / "architectures.md").read_text()
    rows = read_study(f"sqlite:///{db}", "sngnn")
    assert rows and f"{MARK_BEGIN}\n{render_table(rows)}{MARK_END}" in doc
    assert not math.isnan(min(r["dev_mse"] for r in rows if r["state"] == "complete"))
    pruning = render_pruners(read_study(f"sqlite:///{db}", "pruning"))
    assert f"{PRUNE_BEGIN}\n{pruning}{PRUNE_END}" in doc
    assert f"The default is **`{DEFAULT_PRUNER}`**" in doc


def test_the_node_never_imports_optuna(tmp_path):
    """The node, the player and the CLI's parser load without Optuna (it is the search extra)."""
    from importlib.metadata import entry_points

    mods = sorted({ep.module for ep in entry_points(group="console_scripts")
                   if ep.value.startswith("sngnn_ros")})
    if len(mods) < 3:
        pytest.skip(f"sngnn_ros entry points not installed (found {mods}; run tools/bootstrap)")
    code = (f"import sys; import {', '.join(mods)}; import sngnn_ros.cli; "
            "sngnn_ros.cli.build_parser(); assert 'optuna' not in sys.modules, 'optuna imported'")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)  # not the repo: the installed package
    assert res.returncode == 0, res.stderr


def test_cli_errors_name_the_problem(tmp_path, capsys):
    from sngnn_ros.cli import main

    assert main(["table", "--storage", _url(tmp_path, "missing.db")]) == 2
    assert "no such study storage" in capsys.readouterr().err
    assert not (tmp_path / "missing.db").exists()
    assert main(["search", "--import-jsonl", str(tmp_path / "none.jsonl"), "--storage",
                 _url(tmp_path)]) == 2
    assert "--import-jsonl" in capsys.readouterr().err


def test_storage_urls_name_their_problem_and_hide_the_password(tmp_path, capsys):
    """The issue-27 failure (a postgresql URL whose driver is missing) says which driver to
    install; an unreachable server is named; a password is never printed."""
    from sngnn_ros.cli import main

    assert hide_password("postgresql+psycopg://sngnn:s3cr:t@db:5432/search") == \
        "postgresql+psycopg://sngnn:***@db:5432/search"
    for url in ("postgresql+psycopg://sngnn@db/search", "sqlite:///a@b.db"):
        assert hide_password(url) == url
    with pytest.raises(ValueError, match=r"no database driver .*psycopg2.*pip install"):
        search_mod.open_storage("postgresql+psycopg2://sngnn:s3cret@127.0.0.1/search")
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["table", "--storage", f"postgresql+psycopg://sngnn:s3cret@127.0.0.1:{port}/x",
                 "--study", "s"]) == 2
    err = capsys.readouterr().err
    assert "cannot open the storage postgresql+psycopg://sngnn:***@127.0.0.1" in err, err
    assert "s3cret" not in err
