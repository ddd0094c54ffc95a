"""The `scene_player` executable's entry point: a clean stop on SIGINT or SIGTERM at any moment.

As `estimator_main` does for the estimator: a signal during the imports (rclpy
and the messages) exits at once with status 0, instead of a KeyboardInterrupt
traceback (SIGINT) or death by the signal (SIGTERM, exit status 143); from then
on both are a Ctrl-C, which `sngnn_ros.ros.entry.run_node` ends with the node's
teardown and status 0.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import NoReturn

from .quick_exit import run_stoppable

__all__ = ["main"]


def _load() -> Callable[[list[str] | None], int]:
    """The player's main, imported under the start-up handlers."""
    from .player import main as player_main

    return player_main


def main(args: list[str] | None = None) -> NoReturn:
    """Run the scene player (`sngnn_ros.ros.player.main`) and exit with its status."""
    run_stoppable(_load, args)


if __name__ == "__main__":
    sys.exit(main())
