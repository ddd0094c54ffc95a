"""The `scene_player` executable's entry point: a clean stop on SIGINT or SIGTERM at any moment.

As `estimator_main` does for the estimator: a signal during the imports (rclpy
and the messages) exits at once with status 0, instead of a KeyboardInterrupt
traceback (SIGINT) or death by the signal (SIGTERM, exit status 143); from then
on both are a Ctrl-C, which `sngnn_ros.ros.entry.run_node` ends with the node's
teardown and status 0.
"""

from __future__ import annotations

import signal
import sys
from typing import NoReturn

from .quick_exit import exit_at_once, leave

__all__ = ["main"]


def main(args: list[str] | None = None) -> NoReturn:
    """Run the scene player (`sngnn_ros.ros.player.main`) and exit with its status."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, exit_at_once)
    from .entry import request_stop
    from .player import main as player_main

    for sig in (signal.SIGINT, signal.SIGTERM):  # from now on both are a Ctrl-C
        signal.signal(sig, request_stop)
    try:
        status = player_main(args)
    except KeyboardInterrupt:
        status = 0
    leave(status)


if __name__ == "__main__":
    sys.exit(main())
