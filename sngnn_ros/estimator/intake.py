"""Messages into `SceneInputs`: adapt, store, count, without ROS.

`InputIntake.feed(kind, msg, adapt)` is what the node does with every message
(`sngnn_ros.ros.inputs.InputSubscriptions`, which adds the subscriptions) and
what `sngnn bag` does with every recorded one: adapt it, store the result as
the latest input of its kind (judged on the node's clock), tell the map
scheduler, and count it as accepted or rejected by reason.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable
from typing import Any

from sngnn_ros.msg_adapters.common import AdapterError

from .frames import FrameError
from .health import InputTally
from .node_config import EstimatorConfig
from .pipeline import InputError, SceneInputs

__all__ = ["InputIntake"]


class InputIntake:
    """Feeds one `SceneInputs`; counts accepted and rejected messages (thread-safe).

    Args:
        inputs: where accepted inputs go.
        config: the current configuration (``max_input_age_s``).
        on_accept: called with the input kind after every accepted message.
        log: ``log(key, message)``, a rate-limited warning.
        now_ns: the node's clock [ns] (the simulated one under ``use_sim_time``).

    Attributes:
        rejected: (input kind, reason) -> count; reasons are 'invalid', 'frame'
            (not in the scene's frame, no transform), 'frame_<reason>' (a failed
            transform, `FrameError.reason`: frame_lookup, frame_connectivity,
            frame_extrapolation, frame_stale, frame_unavailable, frame_invalid),
            'stale', 'future' and 'error' (an unexpected exception in the adapter).
        accepted: input kind -> count.
        stamps_ns: input kind -> the node-clock time of the last accepted message (its
            stamp, or its arrival when unstamped): its age is judged on the node's clock,
            as the maps judge it (a paused simulated clock ages nothing).
        refusals: input kind -> why its last message was refused, while none has been
            accepted since.
    """

    def __init__(self, inputs: SceneInputs, config: Callable[[], EstimatorConfig],
                 on_accept: Callable[[str], None], log: Callable[[str, str], None],
                 now_ns: Callable[[], int]) -> None:
        self._inputs = inputs
        self._config = config
        self._on_accept = on_accept
        self._log = log
        self._now_ns = now_ns
        self._lock = threading.Lock()
        self.rejected: Counter[tuple[str, str]] = Counter()
        self.accepted: Counter[str] = Counter()
        self.stamps_ns: dict[str, int] = {}
        self.refusals: dict[str, str] = {}

    def feed(self, kind: str, msg: Any, adapt: Callable[[Any], Any]) -> bool:
        """Adapt `msg` and store it as the latest `kind` (a callback's work); False if rejected.

        An `adapt` that stores the message's content itself returns None.
        """
        now_ns = self._now_ns()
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
