"""The DDS domain a test's nodes use: this test process's own (test/conftest.py).

tools/test runs the suite on several pytest-xdist workers; conftest gives each a
ROS_DOMAIN_ID of its own before any test starts rclpy. A test that needs a second,
separate graph (a node that must not see the first one's topics) asks for an
`offset`: workers differ by 1, so offsets of 25 and more never meet another worker's
domain while fewer than 25 workers run.
"""

from __future__ import annotations

import os

__all__ = ["ros_domain"]


def ros_domain(offset: int = 0) -> int:
    """This worker's domain id plus `offset`, in 0..101."""
    return (int(os.environ["ROS_DOMAIN_ID"]) + offset) % 102
