"""The output MCAP of `sngnn bag`: ROS 2 encoding (CDR, ros2msg schemas), one file.

Written with rosbags' rosbag2 writer (storage MCAP), which puts the rosbag2
metadata in the file itself, so ``ros2 bag info OUT.mcap``, ``ros2 bag play`` and
Foxglove read it alone. It is written into a temporary folder beside OUT and only
renamed to OUT once complete: an error or Ctrl-C leaves no OUT (and no folder).

Topics: the node's outputs (`OUTPUTS`, with the node's QoS, so a player offers
them as the node does) and the bag's own messages, copied with their definitions
and QoS (a bag topic of the same name as an output is not copied: this run's
replaces it).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys.store import Typestore

__all__ = ["OUTPUTS", "BagOutput"]

_NEVER = QosTime(0x7FFFFFFF, 0xFFFFFFFF)  # rmw's "infinite" durations, as rosbag2 writes them


def _qos(depth: int, latched: bool) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               _NEVER, _NEVER, QosLiveliness.AUTOMATIC, _NEVER, False)


#: the node's output topic (its own name) -> (type, QoS), as in sngnn_ros.ros.qos
OUTPUTS: dict[str, tuple[str, Qos]] = {
    "social_costmap": ("nav_msgs/msg/OccupancyGrid", _qos(1, True)),
    "compliance": ("std_msgs/msg/Float32", _qos(1, False)),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", _qos(10, False)),
    "social_markers": ("visualization_msgs/msg/MarkerArray", _qos(1, True)),
}


class BagOutput:
    """OUT.mcap, written as the module doc says; a context manager.

    Args:
        names: the node's output name -> the topic written (after ``-r``, resolved).

    Raises:
        OSError: OUT's folder cannot be written.
    """

    def __init__(self, out: Path, store: Typestore, names: dict[str, str]) -> None:
        self.out = Path(out)
        self.store = store
        self.names = names
        self._tmp = self.out.parent / f".{self.out.name}.partial-{os.getpid()}"
        self._writer: Writer | None = None
        self._copies: dict[int, Connection | None] = {}
        self._own: dict[str, Connection] = {}
        self.written = 0
        self.not_copied: dict[str, str] = {}  # bag topic -> why it is not in OUT

    def __enter__(self) -> BagOutput:
        shutil.rmtree(self._tmp, ignore_errors=True)
        self._writer = Writer(self._tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        for name, (msgtype, qos) in OUTPUTS.items():
            self._own[name] = self._writer.add_connection(
                self.names[name], msgtype, typestore=self.store, offered_qos_profiles=[qos])
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        writer, self._writer = self._writer, None
        try:
            if writer is None:
                return
            if exc_type is not None:
                writer.abort()
                return
            writer.close()
            os.replace(self._tmp / f"{self._tmp.name}.mcap", self.out)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    @property
    def own_topics(self) -> set[str]:
        return set(self.names.values())

    def copy(self, conn: Connection, log_ns: int, raw: bytes) -> None:
        """A message of the bag, as it was (its connection added on first use)."""
        if conn.id not in self._copies:
            self._copies[conn.id] = self._copy_connection(conn)
        out = self._copies[conn.id]
        if out is not None:
            self._write(out, log_ns, raw)

    def _copy_connection(self, conn: Connection) -> Connection | None:
        if conn.topic in self.own_topics:
            self.not_copied[conn.topic] = "this run's output of that name replaces it"
            return None
        assert self._writer is not None
        qos = list(getattr(conn.ext, "offered_qos_profiles", []) or [])
        own = conn.msgdef.format == MessageDefinitionFormat.MSG and bool(conn.msgdef.data) \
            and bool(conn.digest)
        try:  # the bag's definition, else (a .db3 without) the typestore's
            if own:
                return self._writer.add_connection(
                    conn.topic, conn.msgtype, msgdef=conn.msgdef.data, rihs01=conn.digest,
                    offered_qos_profiles=qos)
            return self._writer.add_connection(conn.topic, conn.msgtype, typestore=self.store,
                                               offered_qos_profiles=qos)
        except (WriterError, KeyError, ValueError) as exc:  # a type nobody defines, ...
            self.not_copied[conn.topic] = f"{conn.msgtype}: {exc}"
            return None

    def publish(self, name: str, log_ns: int, msg: Any) -> None:
        """A message the node publishes on its output `name` (an `OUTPUTS` key)."""
        conn = self._own[name]
        self._write(conn, log_ns, self.store.serialize_cdr(msg, conn.msgtype))

    def _write(self, conn: Connection, log_ns: int, raw: bytes | memoryview) -> None:
        assert self._writer is not None
        self._writer.write(conn, log_ns, raw)
        self.written += 1
