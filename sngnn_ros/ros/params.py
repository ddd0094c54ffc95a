"""The estimator's ROS parameters: declared from `node_config.PARAMETERS`, validated, applied.

Every parameter is declared in one block with a ParameterDescriptor built from
its `ParamSpec` (description, range or choices, read-only). A change is
validated as a whole (`node_config.validate`) and rejected with the reason;
an accepted one replaces the frozen `EstimatorConfig` and is handed to the
node's ``on_change`` callback with the names that changed.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..estimator.node_config import PARAMETERS, EstimatorConfig, ParamSpec, validate

__all__ = ["NodeParameters", "ParameterError", "descriptor"]


class ParameterError(ValueError):
    """A parameter value given at start-up is unusable; the message says which and why."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter (type, description, range, read-only)."""
    kinds = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
    d = ParameterDescriptor(name=spec.name, type=kinds[type(spec.default)],
                            description=spec.description,
                            additional_constraints=spec.constraints, read_only=spec.read_only)
    if spec.range and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    elif spec.range and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        d.integer_range = [IntegerRange(
            from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    return d


class NodeParameters:
    """Declares the parameters on `node` and keeps the current `EstimatorConfig`.

    Raises:
        ParameterError: an override given at start-up has the wrong type or value.
    """

    def __init__(self, node: Node,
                 on_change: Callable[[EstimatorConfig, EstimatorConfig, set[str]], None]) -> None:
        self._node = node
        self._on_change = on_change
        self._lock = threading.Lock()
        try:
            node.declare_parameters("", [(s.name, s.default, descriptor(s)) for s in PARAMETERS])
        except ParameterException as exc:  # a wrong type or an out-of-range override
            raise ParameterError(f"invalid parameter: {exc}") from exc
        try:
            self._config = EstimatorConfig.from_values(self._values())
        except ValueError as exc:
            raise ParameterError(f"invalid parameter: {exc}") from exc
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    @property
    def config(self) -> EstimatorConfig:
        with self._lock:
            return self._config

    def _values(self) -> dict[str, object]:
        return {s.name: self._node.get_parameter(s.name).value for s in PARAMETERS}

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        current = {s.name: getattr(self.config, s.name) for s in PARAMETERS}
        changes = {p.name: p.value for p in params if p.name in current}
        reason = validate(current | changes)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply(self, params: list[Parameter]) -> None:
        names = {p.name for p in params} & {s.name for s in PARAMETERS}
        new = EstimatorConfig.from_values(self._values())
        with self._lock:
            old, self._config = self._config, new
        self._on_change(old, new, names)
