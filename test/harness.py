"""Helpers the ROS tests share: the DDS domain of this test process, waiting for a condition.

`ros_domain`: the domain a test's nodes use, this test process's own (test/conftest.py).

tools/test runs the suite on several pytest-xdist workers; conftest gives each a
ROS_DOMAIN_ID of its own before any test starts rclpy. A test that needs a second,
separate graph (a node that must not see the first one's topics) asks for an
`offset`: workers differ by 1, so offsets of 25 and more never meet another worker's
domain while fewer than 25 workers run.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

__all__ = ["WAIT", "ros_domain", "wait_for"]

WAIT = 20.0  # [s] generous: two cores, someone may be training


def ros_domain(offset: int = 0) -> int:
    """This worker's domain id plus `offset`, in 0..101."""
    return (int(os.environ["ROS_DOMAIN_ID"]) + offset) % 102


def wait_for(cond: Callable[[], Any], timeout: float = WAIT, what: str = "condition") -> Any:
    """Poll `cond` every 20 ms until it returns something true (returned); AssertionError
    naming `what` after `timeout` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
