"""A `sngnn_ros.estimator.frames.TransformSource` over tf2_ros, imported only when it is used.

tf2_ros is not on PyPI (so not in a wheel-based venv) but every ROS 2 install
has it. This module imports it lazily and uses only its public API:
``tf2_ros.Buffer(cache_time=Duration, node=None)``,
``tf2_ros.TransformListener(buffer, node, spin_thread=...)``, ``Buffer.clear()``,
``Buffer.lookup_transform(target_frame, source_frame, time, timeout)`` returning
a ``geometry_msgs/TransformStamped``, and the exceptions
``tf2_ros.LookupException`` / ``ConnectivityException`` /
``ExtrapolationException`` (plus the base ``TransformException`` for the rest,
e.g. ``InvalidArgumentException``, ``TimeoutException``). Every tf2 exception
becomes a `FrameError` naming both frames.

Typical use in the node::

    source = open_transform_source(node, required=needs_tf)   # None without tf2
    transformer = FrameTransformer(source, global_frame, transform_tolerance)
"""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.duration import Duration
from rclpy.time import Time

from sngnn_ros.estimator.frames import FrameError, Transform2D, normalize_frame
from sngnn_ros.msg_adapters import AdapterError
from sngnn_ros.msg_adapters.transforms import transform_stamped_to_2d

__all__ = ["Tf2TransformSource", "Tf2Unavailable", "open_transform_source", "tf2_available"]

#: tf2 exception class name -> FrameError.reason
_REASONS = {"LookupException": "lookup", "ConnectivityException": "connectivity",
            "ExtrapolationException": "extrapolation"}


class Tf2Unavailable(RuntimeError):
    """The configuration needs transforms but tf2_ros cannot be imported."""


def _import_tf2() -> Any:
    return importlib.import_module("tf2_ros")


def tf2_available() -> bool:
    """True when ``import tf2_ros`` works in this environment."""
    try:
        _import_tf2()
    except ImportError:
        return False
    return True


class Tf2TransformSource:
    """`TransformSource` backed by a ``tf2_ros.Buffer`` fed by a ``TransformListener``.

    Args:
        node: the rclpy node the listener subscribes with (``/tf``, ``/tf_static``).
        cache_s: how much history the buffer keeps [s] (tf2's default 10 s).
        timeout_s: how long one lookup may wait for data [s]; 0 = never block
            (callbacks stay fast; `sngnn_ros.estimator.frames.safe_lookup` falls back to
            the latest transform instead of waiting).
        spin_thread: give the listener its own thread (see tf2_ros).
        buffer: an existing ``tf2_ros.Buffer`` to use instead (no listener is made).
    """

    def __init__(self, node: Any, cache_s: float = 10.0, timeout_s: float = 0.0,
                 spin_thread: bool = False, buffer: Any = None) -> None:
        tf2_ros = _import_tf2()
        self._tf2 = tf2_ros
        self._timeout = Duration(seconds=float(timeout_s))
        if buffer is None:
            self.buffer = tf2_ros.Buffer(cache_time=Duration(seconds=float(cache_s)), node=node)
            self.listener = tf2_ros.TransformListener(self.buffer, node, spin_thread=spin_thread)
        else:
            self.buffer, self.listener = buffer, None
        named = tuple(getattr(tf2_ros, n) for n in _REASONS if hasattr(tf2_ros, n))
        base = getattr(tf2_ros, "TransformException", None)
        self._caught = named + ((base,) if base is not None else ())

    def clear(self) -> None:
        """Forget the buffer's history (``Buffer.clear()``; tf2 keeps static transforms)."""
        self.buffer.clear()

    def lookup(self, target: str, source: str, stamp_ns: int) -> Transform2D:
        """``T_target_source`` at `stamp_ns` [ns] (0 = latest); `FrameError` on any tf2 error."""
        tgt, src = normalize_frame(target), normalize_frame(source)
        try:
            msg = self.buffer.lookup_transform(tgt, src, Time(nanoseconds=int(stamp_ns)),
                                               self._timeout)
        except self._caught as exc:
            reason = next((r for name, r in _REASONS.items()
                           if isinstance(exc, getattr(self._tf2, name, ()))), "lookup")
            raise FrameError(tgt, src, reason, f"{type(exc).__name__}: {exc}") from exc
        try:
            return transform_stamped_to_2d(msg)
        except AdapterError as exc:
            raise FrameError(tgt, src, "invalid", str(exc)) from exc


def open_transform_source(node: Any, required: bool, cache_s: float = 10.0,
                          timeout_s: float = 0.0) -> Tf2TransformSource | None:
    """A tf2 source when tf2_ros is there, else None (single-frame behaviour).

    Args:
        required: the configuration needs transforms (a `robot_pose_source` 'tf',
            people type 'hri', or inputs expected in frames other than
            ``global_frame``): then a missing tf2_ros is an error.

    Raises:
        Tf2Unavailable: `required` and tf2_ros cannot be imported (the message
            says what needs it and how to get it).
    """
    try:
        _import_tf2()
    except ImportError as exc:
        if required:
            raise Tf2Unavailable(
                "this configuration needs tf2 transforms but the Python package tf2_ros "
                f"cannot be imported ({exc}); it ships with every ROS 2 install (source "
                "/opt/ros/jazzy/setup.bash, or apt install ros-jazzy-tf2-ros), it is not on "
                "PyPI") from exc
        return None
    return Tf2TransformSource(node, cache_s=cache_s, timeout_s=timeout_s)
