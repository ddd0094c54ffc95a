"""test/reaper.py: a test run stopped by SIGINT or SIGTERM leaves no process behind.

An inner pytest run (with and without xdist workers, under this project's conftest)
whose test starts what the suite's fixtures start: a process in a session of its own
(as `harness.Collected` does for estimators and scene players) and a daemon that
leaves its parent (as a database server does). The outer test stops the inner run
while its test still waits, and looks whether any of them is still there.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from harness import wait_for
from reaper import alive, descendants

HERE = Path(__file__).resolve().parent

INNER = '''
import os, subprocess, time

def test_waits_with_children():
    own = subprocess.Popen(["sleep", "300"], start_new_session=True)
    subprocess.run(["sh", "-c", "sleep 300 >/dev/null 2>&1 & echo $! > {pids}.daemon"],
                   check=True)
    with open("{pids}.tmp", "w") as f:
        f.write(f"{{os.getpid()}} {{own.pid}}")
    os.rename("{pids}.tmp", "{pids}")
    time.sleep(300)
'''


@pytest.mark.parametrize("workers", [0, 2])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_leaves_no_process(tmp_path: Path, workers: int, sig: int) -> None:
    pids = tmp_path / "pids"
    (tmp_path / "test_inner.py").write_text(INNER.format(pids=pids))
    (tmp_path / "conftest.py").write_text((HERE / "conftest.py").read_text())
    args = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
            "--import-mode=importlib", "-c", os.devnull, "--rootdir", str(tmp_path),
            str(tmp_path / "test_inner.py")]
    if workers:
        args += ["-n", str(workers)]
    env = {**os.environ, "PYTHONPATH": str(HERE)}
    run = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        wait_for(lambda: pids.exists() or run.poll() is not None, timeout=60,
                 what="the inner test's processes")
        assert run.poll() is None, run.communicate()[0]
        worker, own = map(int, pids.read_text().split())
        daemon = int(Path(f"{pids}.daemon").read_text())
        started = [worker, own, daemon] + descendants(run.pid)
        assert all(alive(p) for p in (own, daemon))
        run.send_signal(sig)  # to the run's first process only, as `kill PID` does
        out = run.communicate(timeout=60)[0]
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(p) for p in started if p != run.pid):
        time.sleep(0.1)
    left = [p for p in set(started) if p != run.pid and alive(p)]
    assert not left, (left, out)
    assert run.returncode != 0  # interrupted, not passed
