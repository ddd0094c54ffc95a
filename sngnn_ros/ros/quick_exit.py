"""Ending an executable's process at once: during its imports, and after its node's teardown.

Kept free of heavy imports on purpose: the executables' entry modules
(`estimator_main`, `player_main`) import this first, install `exit_at_once`
for SIGINT and SIGTERM, and only then import rclpy, the messages and (the
estimator's worker process) torch, which take seconds on a loaded machine.
"""

from __future__ import annotations

import ctypes
import os
import sys
from typing import Any, NoReturn

__all__ = ["exit_at_once", "leave"]


def leave(status: int) -> NoReturn:
    """Flush and end the process now, skipping the interpreter's finalisation.

    Everything of the node is already torn down (the node destroyed, rclpy shut
    down, its log flushed, the estimator's inference process stopped). What
    finalisation would still do is destroy torch's and DDS's C++ state while
    threads may be alive, which is where "terminate called without an active
    exception" comes from, and it took longer than the node's own teardown
    (over a second on a loaded machine, against test_stop.py's 2 s limit).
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


def exit_at_once(signum: int, frame: Any) -> None:
    """Signal handler for the imports: nothing has started yet (no DDS, no child): leave.

    (An exception raised into a C extension's initialisation would surface as
    "ImportError: initialization failed" with a traceback instead.)
    """
    leave(0)
