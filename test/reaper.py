"""A pytest plugin: the test run leaves no process behind, however it ends.

Tests start estimators, scene players, soaks, search workers and a PostgreSQL
server, most in sessions of their own (so that a signal meant for one reaches
only it). A fixture stops its processes in its teardown, but an interrupted run
does not always get there: pytest does not handle SIGTERM at all (the process
just ends), a pytest-xdist worker can be killed by its controller before its
fixtures are torn down, and a server that daemonised has no parent to wait
for it.

So the run's first process (the xdist controller, or pytest itself without
xdist) makes itself the *child subreaper* of everything under it (Linux
``prctl(PR_SET_CHILD_SUBREAPER)``): a process whose parent died is handed to it
instead of to init. SIGTERM becomes KeyboardInterrupt, the path of Ctrl-C,
which ends the session and runs the teardown it still can. When the process
exits, whatever still runs under it gets SIGTERM, then SIGKILL after
`GRACE_S`. test/conftest.py loads it (``pytest_plugins``).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

PR_SET_CHILD_SUBREAPER = 36  # linux/prctl.h
GRACE_S = 3.0  # between SIGTERM and SIGKILL [s]


def descendants(pid: int) -> list[int]:
    """Every process under `pid` (children first), read from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # ended meanwhile
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def alive(pid: int) -> bool:
    """The process `pid` runs (exists and is not a zombie)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _reap() -> None:
    """Collect the children that ended (zombies handed to this process)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def stop_descendants(grace_s: float = GRACE_S) -> list[int]:
    """SIGTERM to every process under this one, SIGKILL to those left after `grace_s`;
    the pids that were running."""
    me = os.getpid()
    running = [p for p in descendants(me) if alive(p)]
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in running:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + (grace_s if sig == signal.SIGTERM else 1.0)
        while time.monotonic() < deadline:
            _reap()
            if not any(alive(p) for p in descendants(me)):
                break
            time.sleep(0.05)
        running = [p for p in descendants(me) if alive(p)]
        if not running:
            break
    _reap()
    return running


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: the controller reaps for it
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    signal.signal(signal.SIGTERM, _terminate)
    atexit.register(stop_descendants)


def pytest_unconfigure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput"):
        stop_descendants()
