"""The node's parameters and topic names for `sngnn bag`, as the node takes them.

- ``--params FILE.yaml``: a ROS 2 parameters file (``--ros-args --params-file``): the
  ``ros__parameters`` of ``sngnn_estimator`` (or ``/sngnn_estimator``, or the
  wildcard ``/**``), e.g. config/estimator.yaml;
- ``-p NAME:=VALUE`` (``--ros-args -p``), applied after the file, the value read as
  YAML as ROS reads it (``5``, ``5.0``, ``true``, ``'[[0, 0], [4, 0], [4, 3]]'``); an
  integer for a double parameter is taken as the double (the node would refuse it);
- ``-r OLD:=NEW`` (``--ros-args -r``): a topic the node reads under OLD is read from
  the bag's NEW; names resolve as in the root namespace (``people`` is ``/people``).

Every value is checked as the node checks it (`EstimatorConfig.from_values`). One
default differs from the node's: ``markers`` is true, since a viewer is the point.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML, YAMLError

from ...estimator.node_config import PARAMETERS, EstimatorConfig

__all__ = ["OptionError", "bag_config", "parse_assignments", "remap", "resolve"]

NODE = "sngnn_estimator"
_SPECS = {s.name: s for s in PARAMETERS}
#: rclpy's own parameters, which a parameters file may hold: the bag's clock is the clock
ROS_OWN = ("use_sim_time",)
#: what `sngnn bag` sets unless told otherwise (its own process runs the network)
BAG_DEFAULTS: dict[str, Any] = {"markers": True}


class OptionError(ValueError):
    """A parameter, parameters file or remapping that cannot be used; says which and why."""


def parse_assignments(items: Sequence[str], what: str) -> list[tuple[str, str]]:
    """``['a:=b', ...]`` -> ``[('a', 'b'), ...]``; `OptionError` for an item without ``:=``."""
    out = []
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name.strip():
            raise OptionError(f"{what} {item!r} is not NAME:=VALUE")
        out.append((name.strip(), value))
    return out


def _yaml_value(text: str) -> Any:
    try:
        value = YAML(typ="safe").load(text)
    except YAMLError:
        return text
    return "" if value is None else value


def _typed(name: str, value: Any) -> Any:
    """`value` as parameter `name`'s type where ROS would read it so (int -> double)."""
    spec = _SPECS.get(name)
    if spec is None:
        raise OptionError(f"unknown parameter {name!r} (the node's parameters: docs/node.md)")
    if isinstance(spec.default, float) and isinstance(value, int) \
            and not isinstance(value, bool):
        return float(value)
    if isinstance(spec.default, str) and not isinstance(value, str):
        return str(value) if not isinstance(value, list) else _flow(value)
    return value


def _flow(value: list) -> str:
    """A YAML list given where a string is expected (``room_polygon``): as its JSON text."""
    return json.dumps(value)


def params_file(path: Path) -> dict[str, Any]:
    """The ``ros__parameters`` for the node in a ROS 2 parameters file.

    Raises:
        OptionError: unreadable, not YAML, or nothing for ``sngnn_estimator`` in it.
    """
    try:
        data = YAML(typ="safe").load(path.read_text())
    except (OSError, YAMLError) as exc:
        raise OptionError(f"--params {path}: cannot be read: {exc}") from exc
    if not isinstance(data, dict):
        raise OptionError(f"--params {path}: not a ROS 2 parameters file (no mapping)")
    out: dict[str, Any] = {}
    for key in ("/**", NODE, f"/{NODE}"):  # the wildcard first: the node's own entries win
        entry = data.get(key)
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            out |= entry["ros__parameters"]
    if not out:
        raise OptionError(f"--params {path}: no ros__parameters for {NODE} (or /**); "
                          f"its keys: {', '.join(map(str, data)) or 'none'}")
    return out


def bag_config(params: Sequence[str] = (), files: Sequence[Path] = (),
               notes: list[str] | None = None) -> EstimatorConfig:
    """The node's configuration from parameters files, then ``-p`` items (module doc).

    A file's parameters that the node does not declare are left out, as the node leaves
    them (`notes` says which; ``use_sim_time`` silently: the bag's clock is always used).

    Raises:
        OptionError: an unknown ``-p`` parameter, or a value the node would refuse.
    """
    values: dict[str, Any] = dict(BAG_DEFAULTS)
    for path in files:
        for name, value in params_file(Path(path)).items():
            if name in _SPECS:
                values[name] = value
            elif name not in ROS_OWN and notes is not None:
                notes.append(f"--params {path}: {name} is not a parameter of the node: "
                             "not used")
    for name, text in parse_assignments(params, "-p"):
        if name in ROS_OWN:
            continue
        values[name] = _yaml_value(text)
    typed = {name: _typed(name, value) for name, value in values.items()}
    try:
        cfg = EstimatorConfig.from_values(typed)
    except ValueError as exc:
        raise OptionError(f"invalid parameter: {exc}") from exc
    return replace(cfg, autostart=True)


def resolve(name: str) -> str:
    """A topic name as the node resolves it in the root namespace ('people' -> '/people')."""
    name = name.strip()
    return name if name.startswith("/") else "/" + name


def remap(rules: Sequence[str]) -> dict[str, str]:
    """``-r OLD:=NEW`` items -> {resolved OLD: resolved NEW}.

    Raises:
        OptionError: an item that is not OLD:=NEW, or a name given twice.
    """
    out: dict[str, str] = {}
    for old, new in parse_assignments(rules, "-r"):
        if not new.strip():
            raise OptionError(f"-r {old}:= names no topic")
        key = resolve(old)
        if key in out:
            raise OptionError(f"-r {old} is remapped twice")
        out[key] = resolve(new)
    return out
