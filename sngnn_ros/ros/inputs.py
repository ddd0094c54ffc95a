"""The estimator's input subscriptions: message -> adapter -> `SceneInputs`, or a counted rejection.

A callback does three things and nothing else (`sngnn_ros.estimator.intake.InputIntake.feed`):
adapt the message (in `sngnn_ros.msg_adapters`), store the result as the latest input of
its kind, and tell the map scheduler that inputs changed. All the work of making a map
happens elsewhere (`sngnn_ros.estimator.scheduler`, `sngnn_ros.estimator.scorer`), so a high
input rate costs one cheap callback per message, never a map.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..estimator.intake import InputIntake
from ..estimator.node_config import EstimatorConfig
from ..estimator.pipeline import SceneInputs
from .qos import INPUT_QOS, LATCHED_INPUT_QOS
from .throttle import ThrottledLog

__all__ = ["InputSubscriptions"]


class InputSubscriptions(InputIntake):
    """Subscriptions that feed one `SceneInputs` (`InputIntake`: the counts, `feed`)."""

    def __init__(self, node: Node, inputs: SceneInputs, config: Callable[[], EstimatorConfig],
                 on_accept: Callable[[str], None], log: ThrottledLog) -> None:
        super().__init__(inputs, config, on_accept, log,
                         lambda: node.get_clock().now().nanoseconds)
        self._node = node
        self._subs: list[Any] = []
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

    def destroy(self) -> None:
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        self._subs.clear()
