"""The shared shape of the package's executables: build the node, spin it, shut down."""

from __future__ import annotations

import re
import sys
import threading
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException

_STOP = threading.Event()


def request_stop(signum: int, frame: Any) -> None:
    """Signal handler for SIGINT and SIGTERM alike: a stop, as Ctrl-C (KeyboardInterrupt).

    Remembered, so that whatever the interrupt turns into where it lands (an
    exception raised inside a message's conversion comes out as another error)
    is known to be the stop (`run_node`). rclpy's handlers call it after
    shutting their context down, which they do in a thread of their own.
    """
    _STOP.set()
    raise KeyboardInterrupt(f"signal {signum}")


def quiet_after_stop(hook: Callable[[Any], None]) -> Callable[[Any], None]:
    """A `sys.unraisablehook` that drops what a stop leaves behind and passes the rest on
    to `hook`: once a signal asked for the stop (`request_stop`), the KeyboardInterrupt can
    land inside a constructor (rclpy's executor, made by ``rclpy.spin``), whose object's
    ``__del__`` then fails on the attributes it never got. That traceback is the stop,
    not an error (module `run_node`)."""

    def unraisable(args: Any) -> None:
        if not _STOP.is_set():
            hook(args)

    return unraisable


def stopping() -> bool:
    """A stop was asked for (`request_stop`), or rclpy's context is shut down."""
    return _STOP.is_set() or not rclpy.ok()


def init_ros(executable: str, args: list[str] | None) -> bool:
    """`rclpy.init(args=args)`; False, with one line on stderr, where the ROS arguments
    cannot be parsed (an unknown `--ros-args` flag, `-p` without a `name:=value`): a
    typo on the command line is a usage error (the caller exits with 2), not a traceback.
    """
    try:
        rclpy.init(args=args)
    except RuntimeError as exc:  # rclpy's RCLError and UnknownROSArgsError
        if rclpy.ok():
            raise
        bad_ros_arguments(executable, exc)
        return False
    return True


def bad_ros_arguments(executable: str, exc: RuntimeError) -> None:
    """Say on stderr that rclpy refused the command line's ROS arguments, and why."""
    why = str(exc)
    if type(exc).__name__ == "UnknownROSArgsError":  # its text is the list of them, repr'd
        why = "unknown " + " ".join(re.findall(r"'([^']*)'", why) or [why])
    print(f"{executable}: bad ROS arguments: {why}", file=sys.stderr)


def run_node(name: str, build: Callable[[], Any], spin: Callable[[Any], None],
             startup_errors: tuple[type[BaseException], ...]) -> int:
    """Build a node (rclpy already initialised), spin it until shutdown; the exit status.

    One of `startup_errors` raised by `build` or `spin` is logged as fatal
    ("cannot start: ...") and gives status 1; Ctrl-C and an external shutdown end
    quietly with 0. The node is destroyed and rclpy shut down in every case.

    SIGINT and SIGTERM (rclpy's signal handlers: SIGINT also raises
    KeyboardInterrupt, SIGTERM only shuts the context down) are a clean stop at
    any moment, start-up included: whatever a node's construction raises once
    the context is shut down (an interrupted model load, "publisher's context is
    invalid" from a lifecycle transition) is the stop, not an error: status 0.
    """
    node = None
    status = 0
    try:
        node = build()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not stopping():
            if not isinstance(exc, startup_errors):
                raise
            rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
            status = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
