"""The `estimator` executable's entry point: a clean stop on SIGINT or SIGTERM at any moment.

Kept free of heavy imports on purpose. The console script imports this module
first; the node (rclpy, torch, the messages: seconds of imports on a loaded
machine) is imported inside `main`. A signal during those imports exits at
once (nothing is running yet). Then SIGINT and SIGTERM both become a Ctrl-C
(`sngnn_ros.ros.entry.request_stop`: KeyboardInterrupt in the main thread),
so a signal during ``configure`` (the model loads, the inference process
starts), during a map or a service call, or while the node idles ends the
same way: the node's teardown stops the inference process, exit status 0, no
traceback (issue #25); the process then ends with ``os._exit`` (`_leave`).
rclpy's own handlers, installed by ``rclpy.init``, shut its context down and
then call these. The inference process re-imports the main script when it is
spawned: this module keeps that cheap too.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from typing import Any, NoReturn

__all__ = ["main"]


def _leave(status: int) -> NoReturn:
    """Flush and end the process now, skipping the interpreter's finalisation.

    Everything of the node is already torn down (the node destroyed, rclpy shut
    down, its log flushed, the inference process stopped). What finalisation
    would still do is destroy torch's and DDS's C++ state while threads may
    be alive, which is where "terminate called without an active exception"
    comes from, and it took longer than the node's own teardown (over a
    second on a loaded machine, against test_stop.py's 2 s limit).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:  # and C's: rcutils logs through C stdio, buffered with RCUTILS_LOGGING_BUFFERED_STREAM
        ctypes.CDLL(None).fflush(None)  # (a fatal "cannot start" line was lost at times)
    except (OSError, AttributeError):
        pass
    os._exit(status)


def _exit_now(signum: int, frame: Any) -> None:
    """A signal during the imports: nothing has started yet (no DDS, no child): leave.

    (An exception raised into a C extension's initialisation would surface as
    "ImportError: initialization failed" with a traceback instead.)
    """
    _leave(0)


def main(args: list[str] | None = None) -> NoReturn:
    """Run the estimator node (`sngnn_ros.ros.node.main`) and exit with its status."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _exit_now)
    from ..estimator.scorer import close_all
    from .entry import request_stop
    from .node import main as node_main

    for sig in (signal.SIGINT, signal.SIGTERM):  # from now on both are a Ctrl-C
        signal.signal(sig, request_stop)
    try:
        status = node_main(args)
    except KeyboardInterrupt:
        status = 0
    try:
        close_all()  # an inference process whose close a second signal cut short
    except KeyboardInterrupt:
        close_all()
    _leave(status)


if __name__ == "__main__":
    sys.exit(main())
