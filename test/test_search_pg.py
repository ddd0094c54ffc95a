"""`sngnn search` workers sharing one study on a real PostgreSQL server (issue #27).

The multi-machine recipe of docs/architectures.md, on one machine: a server from
Debian's `postgresql` package (tools/pg_scratch.py: initdb into a temporary folder,
a free localhost port, stopped at the end), the psycopg 3 driver of the `search`
extra, the docs' URL forms (password in the URL, and without it from a libpq
password file). Two workers split the trials, each (arch, k) once; a worker killed
mid-trial leaves the study resumable (its trial failed and run again, never lost or
counted twice); `sngnn table` reads the result. On the SocNav1 fixture, tiny epochs.
Skips (saying why) only where PostgreSQL's server is not installed.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # worker processes and a server: 30-60 s on 2 cores

optuna = pytest.importorskip("optuna", reason="needs Optuna (the `search` extra)")

from optuna.trial import TrialState  # noqa: E402

from sngnn_ros.offline.search.study import (  # noqa: E402
    SearchConfig,
    open_storage,
    open_study,
    study_name,
)

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("pg_scratch", REPO / "tools" / "pg_scratch.py")
pg_scratch = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pg_scratch)


@pytest.fixture(scope="module")
def pg():
    """A PostgreSQL server of its own for this module, stopped and deleted at the end."""
    try:
        server = pg_scratch.ScratchServer()
    except pg_scratch.NoServer as exc:
        pytest.skip(f"PostgreSQL server not installed: {exc}")
    with server:
        yield server


def _sngnn() -> str:
    exe = shutil.which("sngnn") or str(Path(sys.executable).with_name("sngnn"))
    if not Path(exe).exists():
        pytest.skip("sngnn entry point not installed (run tools/bootstrap)")
    return exe


def _worker(url: str, fixture_path: Path, study: str, *args: str,
            env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [_sngnn(), "search", "--train", str(fixture_path), "--dev", str(fixture_path),
         "--transform", "2", "--epochs", "15", "--pruner", "none", "--storage", url,
         "--study", study, *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


def _trials(storage, study: str, arch: str) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name=study_name(study, arch, 2), storage=storage).get_trials()


def _worker_id(proc: subprocess.Popen) -> str:
    return f"{socket.gethostname()}:{proc.pid}"


def _table(url: str, study: str, capsys) -> str:
    """What `sngnn table --storage URL --study STUDY` prints (in this process: no start-up)."""
    from sngnn_ros.cli import main

    capsys.readouterr()
    assert main(["table", "--storage", url, "--study", study]) == 0, capsys.readouterr().err
    return capsys.readouterr().out


def test_two_workers_split_the_trials(pg, fixture_path, capsys):
    """Two workers on one study: every (arch, k) complete exactly once, both did some."""
    # 6 trials of 15 epochs: enough that the later of the two to start still finds some
    archs, storage = ("gcn", "rgcn"), open_storage(pg.url)
    workers = [_worker(pg.url, fixture_path, "split", "--arch", ",".join(archs), "--trials",
                       "3") for _ in range(2)]
    outs = [w.communicate(timeout=240)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], outs
    ran_by: dict[str, int] = {}
    for arch in archs:
        trials = _trials(storage, "split", arch)
        complete = [t for t in trials if t.state == TrialState.COMPLETE]
        assert sorted(t.user_attrs["k"] for t in complete) == [0, 1, 2], [
            (t.number, t.state, t.user_attrs.get("k"), t.user_attrs.get("worker")) for t in trials]
        assert all("skipped" in t.user_attrs for t in trials if t.state != TrialState.COMPLETE)
        for t in complete:
            ran_by[t.user_attrs["worker"]] = ran_by.get(t.user_attrs["worker"], 0) + 1
    assert set(ran_by) == {_worker_id(w) for w in workers}, (ran_by, outs)  # both took trials
    assert sum(ran_by.values()) == 6
    lines = [sum(line.startswith("[") for line in out.splitlines()) for out in outs]
    assert sorted(lines) == sorted(ran_by.values()), outs  # each reported what it ran
    table = _table(pg.url, "split", capsys)
    assert "| gcn | 2 | 3 |" in table and "| rgcn | 2 | 3 |" in table, table
    # the password is in no output and in no record (the table shows the recorded command)
    assert all(pg.password not in out for out in outs) and pg.password not in table
    assert "sngnn:***@127.0.0.1" in table


def test_a_killed_worker_leaves_the_study_resumable(pg, fixture_path, tmp_path, capsys,
                                                    monkeypatch):
    """Two workers; one is SIGKILLed mid-trial. The other finishes its own trials, waits for
    the lost one to fall silent for `--grace` s and runs it again: it returns with the
    study complete, the lost trial failed and not counted, no k run twice. The URL has no
    password: libpq reads it from PGPASSFILE."""
    env = {**os.environ, "PGPASSFILE": str(pg.passfile(tmp_path / "pgpass"))}
    url, args = pg.url_without_password, ("--arch", "gcn", "--trials", "2", "--grace", "4")
    storage = open_storage(pg.url)  # its tables made here: the workers find them
    workers = {_worker_id(w): w for w in (_worker(url, fixture_path, "killed", *args, env=env)
                                          for _ in range(2))}
    deadline, victim = time.monotonic() + 120, None
    while victim is None:
        assert all(w.poll() is None for w in workers.values()), "a worker ended unkilled"
        assert time.monotonic() < deadline, "no trial ran an epoch"
        time.sleep(0.1)
        made = study_name("killed", "gcn", 2) in optuna.get_all_study_names(storage)
        victim = next((t for t in (_trials(storage, "killed", "gcn") if made else [])
                       if t.state == TrialState.RUNNING and t.user_attrs.get("worker") in workers
                       and t.intermediate_values), None)  # mid-trial: an epoch reported
    killed = workers.pop(victim.user_attrs["worker"])
    killed.send_signal(signal.SIGKILL)
    killed.communicate(timeout=30)
    [(survivor_id, survivor)] = workers.items()
    out = survivor.communicate(timeout=180)[0]
    assert survivor.returncode == 0, out
    trials = {t.number: t for t in _trials(storage, "killed", "gcn")}
    lost = trials[victim.number]
    assert lost.state == TrialState.FAIL and "error" not in lost.user_attrs, lost
    complete = [t for t in trials.values() if t.state == TrialState.COMPLETE]
    assert sorted(t.user_attrs["k"] for t in complete) == [0, 1], trials  # each k once
    rerun = [t for t in complete if t.user_attrs["k"] == victim.user_attrs["k"]]
    assert [t.user_attrs["worker"] for t in rerun] == [survivor_id]  # run again, by the other
    assert all("skipped" in t.user_attrs for t in trials.values()
               if t.state == TrialState.FAIL and t.number != victim.number), trials
    monkeypatch.setenv("PGPASSFILE", env["PGPASSFILE"])
    table = _table(url, "killed", capsys)
    assert "| gcn | 2 | 2 |" in table and "failed" not in table, table  # the lost one not counted


def test_a_storage_outlives_the_servers_dropping_its_connections(pg):
    """A search runs for hours; a server restart, an idle timeout or a network blip drops
    the connections its storage pools. Each is checked when taken from the pool, so the
    next heartbeat or trial gets a new one instead of failing."""
    psycopg = pytest.importorskip("psycopg", reason="needs psycopg 3 (the `search` extra)")
    storage = open_storage(pg.url)
    optuna.create_study(storage=storage, study_name="dropped")
    assert "dropped" in [s.study_name for s in optuna.get_all_study_summaries(storage)]
    conninfo = pg.url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(conninfo, autocommit=True) as admin:
        dropped = admin.execute(
            "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
            "WHERE pid <> pg_backend_pid() AND datname = current_database()").fetchone()[0]
    assert dropped >= 1  # the storage's pooled connection is gone
    assert "dropped" in [s.study_name for s in optuna.get_all_study_summaries(storage)]
    optuna.delete_study(study_name="dropped", storage=storage)


def test_a_trial_whose_worker_died_before_its_first_heartbeat_is_run_again(pg, fixture_path):
    """A worker that dies between Optuna's pop and the trial's first heartbeat leaves a
    RUNNING trial with no heartbeat to go stale. The next worker fails it once it has run
    for the grace period without naming a worker, and runs its k: the study completes."""
    storage = open_storage(pg.url, grace=2)
    # the study as `_worker` makes it (--transform 2 --epochs 15 --pruner none, defaults)
    study = open_study(storage, study_name("unstarted", "gcn", 2), "gcn", 2,
                       SearchConfig(epochs=15), "paired", "none", 2)
    popped = study.ask()  # what a worker does first; then it dies, before any heartbeat
    assert popped.user_attrs["k"] == 0
    time.sleep(2.5)  # past the grace period
    worker = _worker(pg.url, fixture_path, "unstarted", "--arch", "gcn", "--trials", "2",
                     "--grace", "2")
    out = worker.communicate(timeout=180)[0]
    assert worker.returncode == 0, out
    trials = {t.number: t for t in _trials(storage, "unstarted", "gcn")}
    lost = trials[popped.number]
    assert lost.state == TrialState.FAIL and "before the trial's first heartbeat" in \
        lost.user_attrs["lost"], lost
    complete = [t for t in trials.values() if t.state == TrialState.COMPLETE]
    assert sorted(t.user_attrs["k"] for t in complete) == [0, 1], trials
    assert not [t for t in trials.values() if t.state == TrialState.RUNNING]
