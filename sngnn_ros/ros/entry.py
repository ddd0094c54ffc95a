"""The shared shape of the package's executables: build the node, spin it, shut down."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException


def run_node(name: str, build: Callable[[], Any], spin: Callable[[Any], None],
             startup_errors: tuple[type[BaseException], ...]) -> int:
    """Build a node (rclpy already initialised), spin it until shutdown; the exit status.

    One of `startup_errors` raised by `build` or `spin` is logged as fatal
    ("cannot start: ...") and gives status 1; Ctrl-C and an external shutdown end
    quietly with 0. The node is destroyed and rclpy shut down in every case.
    """
    node = None
    status = 0
    try:
        node = build()
        spin(node)
    except startup_errors as exc:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
