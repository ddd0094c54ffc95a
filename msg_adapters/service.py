"""sngnn_interfaces/srv/GetCompliance: request poses -> arrays, scores -> response."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from sngnn_ros.core.costmap import cost_fraction

from .common import header_of, stamp_to_ns
from .geometry import pose_to_xyyaw

__all__ = ["fill_response", "pose_stamps_from_request", "poses_from_request"]


def poses_from_request(request: Any) -> tuple[list[str], NDArray[np.float64]]:
    """The frame of each requested pose and the poses (P, 3) [m, m, rad].

    Raises:
        AdapterError: a pose with an empty frame, NaN/inf, or a bad quaternion
            (the message names its index).
    """
    frames: list[str] = []
    rows = []
    for k, ps in enumerate(request.poses):
        frame, _ = header_of(ps.header, f"poses[{k}]")
        frames.append(frame)
        rows.append(pose_to_xyyaw(ps.pose, f"poses[{k}]"))
    return frames, np.array(rows, dtype=np.float64).reshape(-1, 3)


def pose_stamps_from_request(request: Any) -> list[int]:
    """The ``header.stamp`` of each requested pose [ns] (0 = none: the latest transform)."""
    return [stamp_to_ns(ps.header.stamp) for ps in request.poses]


def fill_response(response: Any, success: bool, message: str = "",
                  compliance: NDArray[np.floating] | None = None, exponent: float = 1.0,
                  shape: str = "power") -> Any:
    """Fill a GetCompliance response: compliance clipped to 0..1, and costs as the map
    shapes them (100 * `cost_fraction` with the node's cost_exponent and cost_shape, not
    rounded, not capped)."""
    comp = np.zeros(0, np.float32) if compliance is None else np.asarray(compliance, np.float32)
    comp = np.clip(comp, 0.0, 1.0)
    response.success = bool(success)
    response.message = message
    response.compliance = comp.tolist()
    response.costs = (100.0 * cost_fraction(comp, exponent, shape)).astype(np.float32).tolist()
    return response

