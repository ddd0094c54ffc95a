"""Helpers the tests share: the DDS domain of this test process, waiting for a condition,
a child process whose output is collected, a node of the test process spun in a thread,
an optional oracle module imported only by the tests that use it.

`ros_domain`: the domain a test's nodes use, this test process's own (test/conftest.py).

tools/test runs the suite on several pytest-xdist workers; conftest gives each a
ROS_DOMAIN_ID of its own before any test starts rclpy. A test that needs a second,
separate graph (a node that must not see the first one's topics) asks for an
`offset`: workers differ by 1, so offsets of 25 and more never meet another worker's
domain while fewer than 25 workers run.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = ["WAIT", "Collected", "installed_env", "people_msgs_prefix", "ros_domain",
           "spinning_node", "wait_for"]

WAIT = 20.0  # [s] generous: two cores, someone may be training


def ros_domain(offset: int = 0) -> int:
    """This worker's domain id plus `offset`, in 0..101."""
    return (int(os.environ["ROS_DOMAIN_ID"]) + offset) % 102


def wait_for(cond: Callable[[], Any], timeout: float = WAIT, what: str = "condition") -> Any:
    """Poll `cond` every 20 ms until it returns something true (returned); AssertionError
    naming `what` after `timeout` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def installed_env() -> dict[str, str]:
    """The environment for the installed executables: this worker's domain, this venv's
    ament prefix, unbuffered output, no PYTHONPATH (the source tree must not shadow them)."""
    e = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    e.update(ROS_DOMAIN_ID=str(ros_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             AMENT_PREFIX_PATH=sys.prefix, PYTHONUNBUFFERED="1",
             RCUTILS_LOGGING_BUFFERED_STREAM="1")
    return e


def people_msgs_prefix() -> str:
    """tools/build_people_msgs's install prefix of people_msgs (built the first time, then
    cached by its stamp; never in this venv). Skips the test when it cannot be built here."""
    import pytest

    script = Path(__file__).resolve().parents[1] / "tools" / "build_people_msgs"
    proc = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        pytest.skip(f"people_msgs cannot be built here: {proc.stderr.strip()[-400:]}")
    return proc.stdout.strip().splitlines()[-1]


class Collected:
    """A child process in a session of its own (signals to the group reach only it and its
    children), its stdout and stderr collected line by line by a thread."""

    def __init__(self, cmd: list[str], env: dict[str, str], cwd: Path) -> None:
        self.p = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def join_output(self, timeout: float = 5.0) -> None:
        """Wait until the output is read to its end (the process has exited)."""
        self._reader.join(timeout=timeout)


@contextlib.contextmanager
def spinning_node(name: str, domain_id: int) -> Iterator[Any]:
    """A node in an rclpy context of its own on `domain_id`, spun by a thread until the
    block ends; subscriptions and clients may be added to it inside the block."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)

    t = threading.Thread(target=spin, daemon=True)
    t.start()
    try:
        yield node
    finally:
        stop.set()
        t.join(timeout=5)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


class LazyModule:
    """An optional module, imported at its first attribute access in a test, which is
    skipped (with `reason`) where the module is not installed.

    Every pytest-xdist worker collects every test module, so a module-level import of
    an oracle such as PyTorch Geometric (~2 CPU-s on top of torch) would be paid by
    each worker, not only by the one that runs its tests.
    """

    def __init__(self, name: str, reason: str) -> None:
        self._name, self._reason = name, reason

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("_"):  # pytest's collection probes module members (__test__, ...)
            raise AttributeError(attr)
        import pytest

        return getattr(pytest.importorskip(self._name, reason=self._reason), attr)
