"""A recorded bag, opened without ROS: its topics, and its messages in receive-time order.

`BagSource` opens a rosbag2 bag (a folder with metadata.yaml, or one ``.db3`` /
``.mcap`` file) with rosbags, builds its typestore (`types.bag_typestore`) and
yields ``(topic, log time [ns], raw CDR bytes, message)``. `TopicPlan` is what a
configuration reads from it (`topics_for`): each input's bag topic, checked
against the bag's topics and types before anything is read, so that a missing or
misnamed topic is an error naming the topics the bag has.

Every failure of the bag itself (missing, not a bag, truncated, corrupt, a
message that does not deserialise) is a `BagError` saying what and where.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.serde import SerdeError

from ...estimator.node_config import EstimatorConfig
from ...estimator.pipeline import INTERACTIONS, OBJECTS, PEOPLE, ROBOT, ROOM
from .options import resolve
from .types import TypeError_, bag_typestore

__all__ = ["MAP", "TF", "TF_STATIC", "BagError", "BagSource", "Read", "TopicPlan", "topics_for"]

TF, TF_STATIC = "/tf", "/tf_static"
MAP = "map"  # the input kind of the building map (room_source map, grid_mode map)
GROUPS = "groups"  # ROS4HRI groups (people_type hri): interactions
_TF_TYPE = "tf2_msgs/msg/TFMessage"


class BagError(RuntimeError):
    """The bag cannot be read as asked; the message says what and where."""


@dataclass(frozen=True)
class Read:
    """One input topic read from the bag: the node's input kind and the type it expects."""

    kind: str  # PEOPLE, OBJECTS, ..., MAP, GROUPS, TF
    topic: str  # in the bag (after -r)
    msgtype: str  # 'pkg/msg/Type'
    required: bool  # no map is possible without it


@dataclass
class TopicPlan:
    """The topics a configuration reads (`topics_for`), by bag topic."""

    reads: dict[str, Read] = field(default_factory=dict)

    def add(self, read: Read) -> None:
        self.reads[read.topic] = read


def topics_for(cfg: EstimatorConfig, wired: Any, remaps: dict[str, str]) -> TopicPlan:
    """What the node subscribes to with `cfg` (`RobotInputs` `wired` names the types).

    Args:
        remaps: resolved node topic -> resolved bag topic (`options.remap`).
    """
    def topic(name: str) -> str:
        return remaps.get(resolve(name), resolve(name))

    plan = TopicPlan()
    plan.add(Read(PEOPLE, topic(wired.people_topic), wired.people_kind.ros_type, True))
    plan.add(Read(OBJECTS, topic(wired.objects_topic), wired.objects_kind.ros_type, False))
    if cfg.room_source == "topic":
        plan.add(Read(ROOM, topic("room"), "geometry_msgs/msg/PolygonStamped",
                      cfg.room_points is None))
    if cfg.room_source == "map" or cfg.grid_mode == "map":
        plan.add(Read(MAP, topic(cfg.map_topic), "nav_msgs/msg/OccupancyGrid", True))
    if wired.robot_kind.ros_type:
        plan.add(Read(ROBOT, topic(wired.robot_topic), wired.robot_kind.ros_type,
                      cfg.needs_robot))
    if cfg.needs_tf or cfg.target_frame:
        plan.add(Read("tf", topic(TF), _TF_TYPE, cfg.robot_pose_source == "tf"))
        plan.add(Read("tf_static", topic(TF_STATIC), _TF_TYPE, False))
    plan.add(Read(INTERACTIONS, topic("interactions"), "std_msgs/msg/Int32MultiArray", False))
    if wired.hri:
        plan.add(Read(GROUPS, topic(wired.groups_topic), "hri_msgs/msg/Group", False))
    return plan


class BagSource:
    """An open bag (see the module doc); use as a context manager.

    Raises:
        BagError: not there, not a rosbag2 bag, truncated or corrupt, or definitions that
            cannot be read.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or folder")
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except (ReaderError, FileNotFoundError, ValueError, KeyError, OSError, EOFError,
                IndexError) as exc:
            raise BagError(f"{self.path}: not a readable rosbag2 bag (.db3, .mcap, or a "
                           f"folder with metadata.yaml), or truncated or corrupt: {exc}") \
                from exc
        except Exception as exc:  # noqa: BLE001 - sqlite3/apsw errors of a corrupt .db3
            raise BagError(f"{self.path}: cannot be read (corrupt?): "
                           f"{type(exc).__name__}: {exc}") from exc
        try:
            self.store = bag_typestore(self._reader.connections)
        except TypeError_ as exc:
            self._reader.close()
            raise BagError(f"{self.path}: {exc}") from exc

    def __enter__(self) -> BagSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._reader.is_open:
            self._reader.close()

    @property
    def connections(self) -> list[Connection]:
        return list(self._reader.connections)

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> its type ('pkg/msg/Type'; '?' when it has several)."""
        return {name: info.msgtype or "?" for name, info in sorted(self._reader.topics.items())}

    @property
    def start_ns(self) -> int:
        return int(self._reader.start_time) if self._reader.message_count else 0

    @property
    def end_ns(self) -> int:
        return int(self._reader.end_time) if self._reader.message_count else 0

    def describe_topics(self) -> str:
        """'/a (pkg/msg/A), /b (...)' of the bag, or 'none'."""
        return ", ".join(f"{t} ({m})" for t, m in self.topics.items()) or "none"

    def check(self, plan: TopicPlan) -> None:
        """Check `plan` against the bag before reading (optional topics may be missing).

        Raises:
            BagError: a required topic is missing, or a topic has another type or one the
                typestore does not know; the message lists the bag's topics.
        """
        topics = self.topics
        for read in plan.reads.values():
            have = topics.get(read.topic)
            if have is None:
                if read.required:
                    raise BagError(f"{self.path} has no topic {read.topic} ({read.kind}: "
                                   f"{read.msgtype}); remap with -r, e.g. -r "
                                   f"{read.topic}:=/your/topic. The bag's topics: "
                                   f"{self.describe_topics()}")
                continue
            if have != read.msgtype:
                raise BagError(f"{read.topic} in {self.path} is {have}, but {read.kind} is read "
                               f"as {read.msgtype} (check people_type / robot_pose_source / "
                               f"objects_type, or remap). The bag's topics: "
                               f"{self.describe_topics()}")
            if read.msgtype not in self.store.types:
                raise BagError(f"{read.topic}: unknown message type {read.msgtype}: the bag "
                               "carries no definition of it and none is shipped")

    def messages(self, topics: set[str] | None = None
                 ) -> Iterator[tuple[Connection, int, bytes, Any]]:
        """(connection, log time [ns], raw bytes, message or None) in the bag's order; the
        message is deserialised for `topics` (None: all), else None.

        Raises:
            BagError: a truncated or corrupt bag, or a message that does not deserialise.
        """
        last = (None, 0)
        try:
            for conn, log_ns, raw in self._reader.messages():
                last = (conn.topic, log_ns)
                msg = None
                if topics is None or conn.topic in topics:
                    msg = self.store.deserialize_cdr(raw, conn.msgtype)
                yield conn, int(log_ns), raw, msg
        except (SerdeError, ReaderError, ValueError, IndexError, EOFError, OSError,
                AssertionError) as exc:
            topic, at = last
            where = f" after {topic} at {at * 1e-9:.3f} s" if topic else ""
            raise BagError(f"{self.path}: truncated or corrupt{where}: "
                           f"{type(exc).__name__}: {exc}") from exc
