"""The executables' clean stop: ending the process at once during its imports, and after
its node's teardown.

Kept free of heavy imports on purpose: the executables' entry modules
(`estimator_main`, `player_main`) run `run_stoppable`, which installs
`_exit_at_once` for SIGINT and SIGTERM before anything imports rclpy, the
messages or torch (seconds on a loaded machine).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable
from typing import Any, NoReturn

__all__ = ["run_stoppable"]
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _leave(status: int) -> NoReturn:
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


def _exit_at_once(signum: int, frame: Any) -> None:
    """Signal handler for the imports: nothing has started yet (no DDS, no child): leave.

    (An exception raised into a C extension's initialisation would surface as
    "ImportError: initialization failed" with a traceback instead.)
    """
    _leave(0)


def run_stoppable(load: Callable[[], Callable[[list[str] | None], int]], args: list[str] | None,
                  after: Callable[[], None] | None = None) -> NoReturn:
    """Run an executable's main so that SIGINT or SIGTERM at any moment is a clean stop.

    A signal during `load()` (the heavy imports; it returns the main) exits at
    once with status 0. From then on both signals are a Ctrl-C
    (`sngnn_ros.ros.entry.request_stop`: KeyboardInterrupt in the main thread,
    after rclpy's own handlers, installed by ``rclpy.init``, have shut its
    context down), which the main's teardown turns into status 0, and what the
    interrupt leaves half-built reports nothing (`entry.quiet_after_stop`). `after()`
    runs once the main has returned (cleanup a second signal may have cut
    short); then the process ends with `_leave`.
    """
    for sig in _SIGNALS:
        signal.signal(sig, _exit_at_once)
    main = load()
    from .entry import quiet_after_stop, request_stop

    for sig in _SIGNALS:
        signal.signal(sig, request_stop)
    sys.unraisablehook = quiet_after_stop(sys.unraisablehook)
    try:
        status = main(args)
    except KeyboardInterrupt:
        status = 0
    if after is not None:
        after()
    _leave(status)
