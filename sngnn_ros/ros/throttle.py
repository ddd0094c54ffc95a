"""Rate-limited logging: one line per reason per period, counting what was held back."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

__all__ = ["ThrottledLog"]


class ThrottledLog:
    """Logs each key at most once per `period_s`; the next line says how many were held back."""

    def __init__(self, logger: Any, period_s: float = 5.0) -> None:
        self._logger = logger
        self._period = period_s
        self._lock = threading.Lock()
        self._seen: dict[str, tuple[float, int]] = {}

    def __call__(self, key: str, message: str, level: str = "warning") -> None:
        now = time.monotonic()
        with self._lock:
            last, held = self._seen.get(key, (-math.inf, 0))
            if now - last < self._period:
                self._seen[key] = (last, held + 1)
                return
            self._seen[key] = (now, 0)
        more = f" ({held} more like it since the last report)" if held else ""
        # one call site per severity: rclpy refuses a call site that changes severity
        if level == "info":
            self._logger.info(message + more)
        elif level == "error":
            self._logger.error(message + more)
        else:
            self._logger.warning(message + more)
