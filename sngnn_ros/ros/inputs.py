"""The estimator's input subscriptions: message -> adapter -> `SceneInputs`, or a counted rejection.

A callback does three things and nothing else: adapt the message (in
`sngnn_ros.msg_adapters`), store the result as the latest input of its kind,
and tell the map scheduler that inputs changed. All the work of making a map
happens elsewhere (`sngnn_ros.estimator.scheduler`, `sngnn_ros.estimator.scorer`), so a high
input rate costs one cheap callback per message, never a map.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile

from sngnn_ros.msg_adapters import AdapterError

from ..estimator.frames import FrameError
from ..estimator.health import InputTally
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
        stamps_ns: input kind -> the node-clock time of the last accepted message (its
            stamp, or its arrival when unstamped): its age is judged on the node's clock,
            as the maps judge it (a paused simulated clock ages nothing).
        refusals: input kind -> why its last message was refused, while none has been
            accepted since.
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
        self.stamps_ns: dict[str, int] = {}
        self.refusals: dict[str, str] = {}
        self.callbacks: dict[str, Callable[[Any], None]] = {}  # topic -> message callback

    def add(self, msg_type: Any, topic: str, kind: str, adapt: Callable[[Any], Any],
            latched_too: bool = False, qos: QoSProfile = INPUT_QOS) -> None:
        """Subscribe to `topic` with `qos`; `adapt(msg)` returns a `Stamped` value of input
        `kind`.

        An `adapt` that stores the message's content itself returns None.

        With `latched_too`, a second RELIABLE + TRANSIENT_LOCAL subscription also
        receives the last sample of a latched publisher that started earlier.
        """
        def callback(msg: Any) -> None:
            self.feed(kind, msg, adapt)

        self.callbacks[topic] = callback

        self._subs.append(self._node.create_subscription(msg_type, topic, callback, qos))
        if latched_too:  # silent about the (expected) mismatch with volatile publishers
            quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
            self._subs.append(self._node.create_subscription(
                msg_type, topic, callback, LATCHED_INPUT_QOS, event_callbacks=quiet))

    def feed(self, kind: str, msg: Any, adapt: Callable[[Any], Any]) -> bool:
        """Adapt `msg` and store it as the latest `kind` (a callback's work); False if rejected.

        Also used without a subscription (the robot pose from tf, on a timer).
        """
        now_ns = self._node.get_clock().now().nanoseconds
        try:
            item = adapt(msg)
            if item is not None:
                self._inputs.put(kind, item, now_ns, self._config().max_input_age_s)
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
            self.stamps_ns[kind] = getattr(item, "stamp_ns", 0) or now_ns
            self.refusals.pop(kind, None)
        self._on_accept(kind)
        return True

    def reject(self, kind: str, reason: str, message: str) -> None:
        """Count a rejected `kind` message for `reason` and log `message` (rate-limited)."""
        with self._lock:
            self.rejected[(kind, reason)] += 1
            self.refusals[kind] = message
        self._log(f"{kind}/{reason}", f"ignored a {kind} message: {message}")

    def given(self, kind: str, now_ns: int) -> None:
        """An input stored without a message (a parameter's room) counts as received now."""
        with self._lock:
            self.stamps_ns[kind] = now_ns

    def rewind(self, now_ns: int, keep: tuple[str, ...]) -> None:
        """The clock jumped back to `now_ns`: forget the times and refusals of every kind
        but `keep`, whose values stay (`SceneInputs.rewind`), as if received now."""
        with self._lock:
            self.stamps_ns = {k: now_ns for k in self.stamps_ns if k in keep}
            self.refusals.clear()

    def counts(self) -> InputTally:
        """Copies of the counts, taken together."""
        with self._lock:
            return InputTally(dict(self.accepted), dict(self.rejected), dict(self.stamps_ns),
                              dict(self.refusals))

    def destroy(self) -> None:
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        self._subs.clear()
