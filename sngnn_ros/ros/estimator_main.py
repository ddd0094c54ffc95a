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
(`quick_exit.run_stoppable`).
rclpy's own handlers, installed by ``rclpy.init``, shut its context down and
then call these. The inference process re-imports the main script when it is
spawned: this module keeps that cheap too.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import NoReturn

from .quick_exit import run_stoppable

__all__ = ["main"]


def _load() -> Callable[[list[str] | None], int]:
    """The node's main, imported under the start-up handlers."""
    from .node import main as node_main

    return node_main


def _close_workers() -> None:
    """Stop an inference process whose close a second signal cut short."""
    from ..estimator.scorer import close_all

    try:
        close_all()
    except KeyboardInterrupt:
        close_all()


def main(args: list[str] | None = None) -> NoReturn:
    """Run the estimator node (`sngnn_ros.ros.node.main`) and exit with its status."""
    run_stoppable(_load, args, _close_workers)


if __name__ == "__main__":
    sys.exit(main())
