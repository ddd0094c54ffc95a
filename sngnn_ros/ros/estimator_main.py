"""The `estimator` executable's entry point: a clean stop on SIGINT or SIGTERM at any moment.

Kept free of heavy imports on purpose. The console script imports this module
first; the node (rclpy, torch, the messages: seconds of imports on a loaded
machine) is imported inside `main`. A signal during those imports exits at
once (nothing is running yet). Then SIGINT and SIGTERM both become a Ctrl-C
(`sngnn_ros.ros.entry.request_stop`: KeyboardInterrupt in the main thread),
so a signal during ``configure`` (the model loads, the inference process
starts), during a map or a service call, or while the node idles ends the
same way: the node's teardown stops the inference process, exit status 0, no
traceback (issue #25); the process then ends with ``os._exit``
(`quick_exit.leave`).
rclpy's own handlers, installed by ``rclpy.init``, shut its context down and
then call these. The inference process re-imports the main script when it is
spawned: this module keeps that cheap too.
"""

from __future__ import annotations

import signal
import sys
from typing import NoReturn

from .quick_exit import exit_at_once, leave

__all__ = ["main"]


def main(args: list[str] | None = None) -> NoReturn:
    """Run the estimator node (`sngnn_ros.ros.node.main`) and exit with its status."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, exit_at_once)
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
    leave(status)


if __name__ == "__main__":
    sys.exit(main())
