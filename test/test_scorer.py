"""The scorers the node runs the network with: in-process and worker-process, same answers.

The worker process is the node's default; these tests start real ones (spawn)
with the shipped model and check them against `compute_costmap` in this
process: equal maps and scores, cancellation, errors that cross the process
boundary with their type, a bad model file, and a worker that dies.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.scene import Entity, Interaction, Scene
from sngnn_ros.estimator.scorer import (
    Cancelled,
    LocalScorer,
    MapJob,
    ProcessScorer,
    ScorerError,
)

ROOM = np.array([(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)])
SCENE = Scene((Entity(1, 1.0, 0.5, math.pi), Entity(2, 2.0, 0.5, 0.0)),
              (Entity(3, -2.0, -2.0, 0.0),), (Interaction(1, 2),), ROOM).validate()
GRID = GridGeometry(-3.0, -3.0, 0.2, 30, 30)


@pytest.fixture(scope="module")
def model(shipped_model_path: Path) -> str:
    return str(shipped_model_path)


@pytest.fixture(scope="module")
def worker(model: str):
    s = ProcessScorer(model, chunk=1024, workers=2)
    yield s
    s.close()


@pytest.fixture(scope="module")
def oracle(model: str) -> ComplianceEstimator:
    return ComplianceEstimator.load(model)


def job(key: object = 1, grid: GridGeometry = GRID, headings: HeadingPolicy | None = None,
        outside: int = -1) -> MapJob:
    return MapJob(key, SCENE, grid, headings or HeadingPolicy.fixed(0.3), outside,
                  robot=(0.0, 0.0, 0.3))


@pytest.mark.parametrize("kind", ["process", "local"])
def test_maps_and_scores_equal_the_core(kind: str, worker, model, oracle) -> None:
    scorer = worker if kind == "process" else LocalScorer(model, 1024, 2)
    for headings in (HeadingPolicy.fixed(0.3), HeadingPolicy.around(4, "min")):
        res = scorer.costmap(job(headings=headings))
        ref = compute_costmap(oracle, SCENE, GRID, headings)
        np.testing.assert_array_equal(res.costmap.cost, ref.cost)
        np.testing.assert_allclose(res.costmap.compliance, ref.compliance, atol=1e-6)
        assert res.compute_s > 0
    expected = oracle.score(SCENE, np.array([(0.0, 0.0, 0.3)]))[0]
    assert res.robot_score == pytest.approx(float(expected), abs=1e-6)
    poses = np.array([(0.5, 0.5, 0.0), (1.5, 0.5, 1.0), (-1.0, 2.0, -2.0)])
    np.testing.assert_allclose(scorer.score(7, SCENE, poses), oracle.score(SCENE, poses),
                               atol=1e-6)
    assert scorer.describe()["backend"] == oracle.backend


def test_a_cancelled_map_raises_and_the_worker_carries_on(worker) -> None:
    big = GridGeometry(-4.0, -4.0, 0.02, 400, 400)  # 160,000 poses: many slices
    calls = []

    def stop() -> bool:
        calls.append(time.monotonic())
        return len(calls) > 3

    t0 = time.monotonic()
    with pytest.raises(Cancelled):
        worker.costmap(job(key="big", grid=big), stop)
    assert time.monotonic() - t0 < 20
    res = worker.costmap(job(key="small"))  # the worker still answers
    assert res.costmap.cost.shape == (30, 30)


def test_errors_in_the_worker_keep_their_type(worker) -> None:
    with pytest.raises(ValueError, match="outside cost"):
        worker.costmap(job(outside=500))
    assert worker.costmap(job()).costmap.cost.shape == (30, 30)


@pytest.mark.parametrize("content", [None, b"not a checkpoint"])
def test_a_missing_or_corrupt_model_is_a_clear_error(tmp_path, content) -> None:
    path = tmp_path / "model.pt"
    if content is not None:
        path.write_bytes(content)
    for kind in (ProcessScorer, LocalScorer):
        with pytest.raises(ScorerError, match="model.pt"):
            kind(str(path), 1024, 1)


def test_a_dead_worker_is_reported_not_waited_for(model) -> None:
    s = ProcessScorer(model, 1024, 1)
    try:
        pid = s.describe()["pid"]
        assert pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        with pytest.raises(ScorerError, match="died|went away"):
            s.costmap(job())
        assert s.describe()["alive"] is False
    finally:
        s.close()


def test_a_worker_dead_before_the_request_is_sent_is_a_scorer_error(model) -> None:
    # the pipe is already broken when the request goes out: every call says so as a
    # ScorerError (what the node retries on a new process), never a bare BrokenPipeError
    s = ProcessScorer(model, 1024, 1)
    try:
        os.kill(s.describe()["pid"], signal.SIGKILL)
        s._proc.join(timeout=10)
        poses = np.array([(0.0, 0.0, 0.0)])
        for call in (lambda: s.costmap(job()), lambda: s.score("k", SCENE, poses),
                     lambda: s.set_chunk(512)):
            with pytest.raises(ScorerError, match="died|went away"):
                call()
        assert s.describe()["alive"] is False
    finally:
        s.close()


def test_a_worker_ignores_a_ctrl_c_from_its_first_instant(capfd) -> None:
    """Issue 25: SIGINT/SIGTERM sent to the worker while it is still starting (what a
    Ctrl-C to the process group does during the node's start-up) neither stops it nor
    prints a KeyboardInterrupt traceback; the parent stops it. A signal mask would not do
    this: the spawn resets it in the child."""
    import multiprocessing as mp
    import signal
    import time

    from sngnn_ros.estimator.scorer import _start_shielded

    for sig, delay in ((signal.SIGINT, 0.0), (signal.SIGINT, 0.05), (signal.SIGTERM, 0.02)):
        proc = mp.get_context("spawn").Process(target=time.sleep, args=(0.3,))
        folder = _start_shielded(proc)
        time.sleep(delay)
        os.kill(proc.pid, sig)
        proc.join(10)
        # within the first instant (before the shell's first line) the default action
        # ends it silently; from then on the signal is ignored
        assert proc.exitcode in ((0, -sig) if delay == 0 else (0,)), (sig, delay, proc.exitcode)
        if folder:
            shutil.rmtree(folder)
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


_MID_START = r"""
import multiprocessing as mp, os, signal, sys, time
from sngnn_ros.estimator.scorer import _start_shielded

class InterruptedMidStart:  # what _start_shielded calls: start()
    def __init__(self):
        self.proc = mp.get_context("spawn").Process(target=time.sleep, args=(0.1,))
        self.completed = False

    def start(self):
        self.proc.start()  # spawned, its data written; then the signal lands early
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.3)  # the rest of the start, with the interrupt pending
        self.completed = True

if __name__ == "__main__":
    start = InterruptedMidStart()
    try:
        _start_shielded(start)
        print("no interrupt")
    except KeyboardInterrupt:
        start.proc.join(10)
        print("completed" if start.completed else "cut short", start.proc.exitcode)
"""


def test_a_ctrl_c_to_the_parent_during_the_spawn_lets_the_child_start(tmp_path) -> None:
    """Issue 25, seen in CI: a Ctrl-C to the node between the child's spawn and the write
    of its start-up data left the child reading an empty pipe ("EOFError: Ran out of
    input" with a traceback). The start completes and the interrupt comes after it.
    (In a process of its own: a signal handler runs in the main thread, which a pytest
    worker's test may not be on.)"""
    import subprocess
    import sys

    script = tmp_path / "mid_start.py"
    script.write_text(_MID_START)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=60)
    assert res.stdout.split() == ["completed", "0"], (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr


def test_a_scorer_leaves_no_start_script_behind(model, tmp_path, monkeypatch) -> None:
    # the /bin/sh script of the spawn lives only until the worker runs Python: the
    # estimator exits with os._exit (no atexit), and each start used to leave a folder
    # in /tmp (a temporary folder of this test's own: other tests start scorers meanwhile)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def scripts() -> set[Path]:
        return set(tmp_path.glob("sngnn-spawn-*"))

    before = scripts()
    s = ProcessScorer(model, 1024, 1)
    try:
        assert scripts() - before == set()
        assert s.score("k", SCENE, np.array([(0.5, 0.0, 0.0)])).shape == (1,)
    finally:
        s.close()
    assert scripts() - before == set()
