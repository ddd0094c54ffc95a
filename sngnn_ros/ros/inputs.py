"""The estimator's input subscriptions: message -> adapter -> `SceneInputs`, or a counted rejection.

A callback does three things and nothing else: adapt the message (in
`sngnn_ros.msg_adapters`), store the result as the latest input of its kind,
and tell the map scheduler that inputs changed. All the work of making a map
happens elsewhere (`sngnn_ros.estimator.scheduler`, `sngnn_ros.estimator.scorer`), so a high
input rate costs one cheap callback per message, never a map.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from sngnn_ros.msg_adapters import AdapterError

from ..estimator.frames import FrameError
from ..estimator.node_config import EstimatorConfig
from ..estimator.pipeline import InputError, SceneInputs
from .qos import INPUT_QOS, LATCHED_INPUT_QOS
from .throttle import ThrottledLog

__all__ = ["InputSubscriptions"]


class InputSubscriptions:
    """Subscriptions that feed one `SceneInputs`; counts accepted and rejected messages.

    Attributes:
        rejected: (input kind, reason) -> count; reasons are 'invalid', 'frame'
            (not in the scene's frame, no transform), 'frame_<reason>' (a failed
            transform, `FrameError.reason`: frame_lookup, frame_connectivity,
            frame_extrapolation, frame_stale, frame_unavailable, frame_invalid),
            'stale' and 'error' (an unexpected exception in the adapter).
        accepted: input kind -> count.
        last_arrival: input kind -> `time.monotonic()` of the last accepted message.
    """

    def __init__(self, node: Node, inputs: SceneInputs, config: Callable[[], EstimatorConfig],
                 on_accept: Callable[[str], None], log: ThrottledLog) -> None:
        self._node = node
        self._inputs = inputs
        self._config = config
        self._on_accept = on_accept
        self._log = log
        self._subs: list[Any] = []
        self._lock = threading.Lock()
        self.rejected: Counter[tuple[str, str]] = Counter()
        self.accepted: Counter[str] = Counter()
        self.last_arrival: dict[str, float] = {}
        self.callbacks: dict[str, Callable[[Any], None]] = {}  # topic -> message callback

    def add(self, msg_type: Any, topic: str, kind: str, adapt: Callable[[Any], Any],
            latched_too: bool = False) -> None:
        """Subscribe to `topic`; `adapt(msg)` returns a `Stamped` value of input `kind`.

        An `adapt` that stores the message's content itself returns None.

        With `latched_too`, a second RELIABLE + TRANSIENT_LOCAL subscription also
        receives the last sample of a latched publisher that started earlier.
        """
        def callback(msg: Any) -> None:
            self.feed(kind, msg, adapt)

        self.callbacks[topic] = callback

        self._subs.append(self._node.create_subscription(msg_type, topic, callback, INPUT_QOS))
        if latched_too:  # silent about the (expected) mismatch with volatile publishers
            quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
            self._subs.append(self._node.create_subscription(
                msg_type, topic, callback, LATCHED_INPUT_QOS, event_callbacks=quiet))

    def feed(self, kind: str, msg: Any, adapt: Callable[[Any], Any]) -> bool:
        """Adapt `msg` and store it as the latest `kind` (a callback's work); False if rejected.

        Also used without a subscription (the robot pose from tf, on a timer).
        """
        try:
            item = adapt(msg)
            if item is not None:
                self._inputs.put(kind, item, self._node.get_clock().now().nanoseconds,
                                 self._config().max_input_age_s)
        except AdapterError as exc:
            self.reject(kind, "invalid", str(exc))
            return False
        except FrameError as exc:  # the message names both frames
            self.reject(kind, f"frame_{exc.reason}", str(exc))
            return False
        except InputError as exc:
            self.reject(kind, exc.kind, str(exc))
            return False
        except Exception as exc:  # noqa: BLE001 - one bad message must never stop the node
            self.reject(kind, "error", f"{type(exc).__name__}: {exc}")
            return False
        with self._lock:
            self.accepted[kind] += 1
            self.last_arrival[kind] = time.monotonic()
        self._on_accept(kind)
        return True

    def reject(self, kind: str, reason: str, message: str) -> None:
        """Count a rejected `kind` message for `reason` and log `message` (rate-limited)."""
        with self._lock:
            self.rejected[(kind, reason)] += 1
        self._log(f"{kind}/{reason}", f"ignored a {kind} message: {message}")

    def counts(self) -> tuple[dict[str, int], dict[tuple[str, str], int], dict[str, float]]:
        """Copies of (accepted, rejected, last_arrival), taken together."""
        with self._lock:
            return dict(self.accepted), dict(self.rejected), dict(self.last_arrival)

    def destroy(self) -> None:
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        self._subs.clear()
