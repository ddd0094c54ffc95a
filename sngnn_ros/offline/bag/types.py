"""The message types of a bag without ROS: a rosbags typestore, and classes to build with.

`bag_typestore` registers, in this order (a later definition of a type wins):

1. ROS 2 Jazzy's standard types, as rosbags ships them (std_msgs, geometry_msgs,
   nav_msgs, tf2_msgs, visualization_msgs, diagnostic_msgs, ...);
2. the definitions this repository ships for the optional packages the node reads
   (`SHIPPED`: tools/people_msgs, tools/hri_msgs, tools/vision_msgs, installed under
   share/sngnn_ros/msg);
3. the bag's own definitions (MCAP always carries them; a `.db3` of Iron or later too).

`RosbagsClasses` is the `sngnn_ros.msg_adapters.classes.MessageClasses` of a
typestore: the adapters that build the node's messages (costmap, markers,
diagnostics) build rosbags objects through it, which the typestore serialises.
Fields a builder leaves out get the ROS defaults (0, '', empty sequences, nested
defaults), as rclpy's constructors give them; rclpy's representations of
``byte`` (bytes of length 1) and of numeric arrays (``array.array``, lists) are
turned into rosbags' (int, numpy arrays).
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache
from typing import Any

import numpy as np
from rosbags.interfaces import Connection, MessageDefinitionFormat, Nodetype
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _store_of
from rosbags.typesys.store import Typestore

from ...core.resources import ResourceError, find_message_definition

__all__ = ["SHIPPED", "RosbagsClasses", "TypeError_", "bag_typestore"]

#: package -> the message types whose .msg files this repository ships (dependencies first)
SHIPPED: dict[str, tuple[str, ...]] = {
    "people_msgs": ("Person", "People"),
    "hri_msgs": ("IdsList", "Group"),
    "vision_msgs": ("ObjectHypothesis", "ObjectHypothesisWithPose", "BoundingBox3D",
                    "Detection3D", "Detection3DArray"),
}
_IDL_SEPARATOR = "=" * 80 + "\n"
_NUMPY = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
          "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
          "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
          "float32": np.float32, "float64": np.float64}


class TypeError_(ValueError):  # noqa: N801 - not the builtin: a definition that cannot be read
    """A message definition in the bag (or shipped) that cannot be parsed; says which."""


def shipped_definitions() -> dict[str, Any]:
    """The definitions of `SHIPPED` (rosbags' fielddefs form).

    Raises:
        TypeError_: a shipped .msg file is missing or unreadable.
    """
    out: dict[str, Any] = {}
    for package, names in SHIPPED.items():
        for name in names:
            try:
                text = find_message_definition(package, name).read_text()
                out |= get_types_from_msg(text, f"{package}/msg/{name}")
            except (ResourceError, TypesysError) as exc:
                raise TypeError_(f"the shipped definition of {package}/msg/{name}: {exc}") \
                    from exc
    return out


def bag_definitions(connections: Iterable[Connection]) -> dict[str, Any]:
    """The types defined by the bag's connections (none for connections without one).

    Raises:
        TypeError_: a definition that cannot be parsed (names the topic and type).
    """
    out: dict[str, Any] = {}
    for conn in connections:
        fmt, data = conn.msgdef.format, conn.msgdef.data
        try:
            if fmt == MessageDefinitionFormat.MSG and data.strip():
                out |= get_types_from_msg(data, conn.msgtype)
            elif fmt == MessageDefinitionFormat.IDL and data.strip():
                parts = data.split(_IDL_SEPARATOR)[1:] if data.startswith(_IDL_SEPARATOR) \
                    else [f"IDL: {conn.msgtype}\n{data}"]
                for part in parts:
                    out |= get_types_from_idl(part.split("\n", 1)[1])
        except (TypesysError, IndexError, ValueError) as exc:
            raise TypeError_(f"the bag's definition of {conn.msgtype} (topic {conn.topic}) "
                             f"cannot be read: {exc}") from exc
    return out


def bag_typestore(connections: Iterable[Connection] = ()) -> Typestore:
    """Jazzy's types, then the shipped ones, then the bag's (see the module doc).

    Raises:
        TypeError_: a definition that cannot be read, or that rosbags refuses.
    """
    types = dict(_store_of(Stores.ROS2_JAZZY).fielddefs) | shipped_definitions() \
        | bag_definitions(connections)
    store = _store_of(Stores.EMPTY)
    try:
        store.register(types)
    except TypesysError as exc:
        raise TypeError_(f"message definitions cannot be registered: {exc}") from exc
    return store


class RosbagsClasses:
    """``classes(name)``: a builder of the typestore's ``name`` messages (module doc)."""

    def __init__(self, store: Typestore) -> None:
        self.store = store
        self._builders: dict[str, _Builder] = {}

    def __call__(self, name: str) -> _Builder:
        builder = self._builders.get(name)
        if builder is None:
            if name not in self.store.types:
                raise KeyError(f"message type {name} is not in the typestore")
            builder = self._builders[name] = _Builder(self, name)
        return builder


class _Builder:
    """Builds one message type from keyword fields; its constants are attributes.

    A field left out gets its default: nested messages and empty numeric arrays are
    made once and shared by every message built (read-only: they are only serialised),
    lists of messages or strings are new each time.
    """

    def __init__(self, classes: RosbagsClasses, name: str) -> None:
        self._classes = classes
        self._cls = classes.store.types[name]
        self._fields = classes.store.fielddefs[name][1]
        self._defaults: dict[str, Any] | None = None  # made on first use (may recurse)

    def __getattr__(self, attr: str) -> Any:  # the constants: Marker.ADD, DiagnosticStatus.OK
        if attr.startswith("_"):
            raise AttributeError(attr)
        return getattr(self._cls, attr)

    def __call__(self, **given: Any) -> Any:
        if self._defaults is None:
            self._defaults = {fname: self._default(ftype) for fname, ftype in self._fields}
        values = {}
        for fname, ftype in self._fields:
            if fname in given:
                values[fname] = _convert(ftype, given.pop(fname))
            else:
                value = self._defaults[fname]
                values[fname] = [] if isinstance(value, list) and not value else value
        if given:
            raise TypeError(f"{self._cls.__msgtype__} has no fields {sorted(given)}")
        return self._cls(**values)

    def _default(self, ftype: Any) -> Any:
        node, arg = ftype
        if node == Nodetype.BASE:
            return _base_default(arg[0])
        if node == Nodetype.NAME:
            return self._classes(arg)()
        (sub_node, sub_arg), length = arg
        dtype = _numpy_of(sub_node, sub_arg)
        if node == Nodetype.SEQUENCE:
            return [] if dtype is None else _frozen(np.zeros(0, dtype=dtype))
        if dtype is None:
            return [self._default((sub_node, sub_arg)) for _ in range(length)]
        return _frozen(np.zeros(length, dtype=dtype))


def _convert(ftype: Any, value: Any) -> Any:
    """A field's value in rosbags' representation (module doc)."""
    node, arg = ftype
    if node == Nodetype.BASE:
        if arg[0] in ("byte", "octet", "char") and isinstance(value, (bytes, bytearray)):
            return value[0] if len(value) == 1 else int.from_bytes(value, "little")
        return value
    if node in (Nodetype.SEQUENCE, Nodetype.ARRAY):
        dtype = _numpy_of(*arg[0])
        if dtype is None:
            return value if isinstance(value, list) else list(value)
        if not isinstance(value, np.ndarray):
            return np.asarray(value, dtype=dtype)
    return value


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _base_default(kind: str) -> Any:
    if kind == "string" or kind == "wstring":
        return ""
    if kind == "bool":
        return False
    if kind.startswith("float"):
        return 0.0
    return 0


@cache
def _numpy_of(node: Any, arg: Any) -> Any:
    """The numpy dtype of a numeric element type, None for strings and messages."""
    return _NUMPY.get(arg[0]) if node == Nodetype.BASE else None

