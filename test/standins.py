"""In-memory stand-ins for ROS packages that are not on PyPI (so not in the test venv).

Each stand-in carries exactly the public fields / API of the real package that
the code under test uses, nested real ``std_msgs`` / ``geometry_msgs`` types
(which are installed), and is installed into ``sys.modules`` by a fixture-like
helper taking pytest's ``monkeypatch``:

- ``people_msgs`` (People, Person): wg-perception/people, ``people_msgs/msg``.
- ``hri_msgs`` (IdsList, Group): ROS4HRI, REP 155.
- ``vision_msgs`` (Detection3DArray, Detection3D, ObjectHypothesisWithPose,
  ObjectHypothesis, BoundingBox3D): ros-perception/vision_msgs 4.x (Jazzy).
- ``map_msgs`` (OccupancyGridUpdate): ros-planning/navigation_msgs, ``map_msgs/msg``
  (what a Nav2 StaticLayer with ``subscribe_to_updates`` reads).
- ``tf2_ros`` (Buffer, TransformListener, the exceptions): tf2_ros's Python API.

Field lists (from the .msg files):
  Person: string name, geometry_msgs/Point position, geometry_msgs/Point velocity,
          float64 reliability, string[] tagnames, string[] tags
  People: std_msgs/Header header, Person[] people
  IdsList: std_msgs/Header header, string[] ids
  Group: std_msgs/Header header, string group_id, string[] members
  ObjectHypothesis: string class_id, float64 score
  ObjectHypothesisWithPose: ObjectHypothesis hypothesis, geometry_msgs/PoseWithCovariance pose
  BoundingBox3D: geometry_msgs/Pose center, geometry_msgs/Vector3 size
  Detection3D: std_msgs/Header header, ObjectHypothesisWithPose[] results,
               BoundingBox3D bbox, string id
  Detection3DArray: std_msgs/Header header, Detection3D[] detections
  OccupancyGridUpdate: std_msgs/Header header, int32 x, int32 y, uint32 width,
                       uint32 height, int8[] data
  (rclpy gives an ``int8[]`` field as ``array.array('b')`` and turns a list assigned to
  it into one, refusing values outside -128..127; the stand-in does the same.)
"""

from __future__ import annotations

import array
import math
import types
from dataclasses import dataclass, field
from typing import Any

import pytest
from geometry_msgs.msg import Point, Pose, PoseWithCovariance, TransformStamped, Vector3
from std_msgs.msg import Header

# ------------------------------------------------------------------ people_msgs


@dataclass
class Person:
    name: str = ""
    position: Point = field(default_factory=Point)
    velocity: Point = field(default_factory=Point)
    reliability: float = 0.0
    tagnames: list[str] = field(default_factory=list)
    tags: list[str] = field(default_factory=list)


@dataclass
class People:
    header: Header = field(default_factory=Header)
    people: list[Person] = field(default_factory=list)


# ------------------------------------------------------------------ hri_msgs


@dataclass
class IdsList:
    header: Header = field(default_factory=Header)
    ids: list[str] = field(default_factory=list)


@dataclass
class Group:
    header: Header = field(default_factory=Header)
    group_id: str = ""
    members: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ vision_msgs


@dataclass
class ObjectHypothesis:
    class_id: str = ""
    score: float = 0.0


@dataclass
class ObjectHypothesisWithPose:
    hypothesis: ObjectHypothesis = field(default_factory=ObjectHypothesis)
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)


@dataclass
class BoundingBox3D:
    center: Pose = field(default_factory=Pose)
    size: Vector3 = field(default_factory=Vector3)


@dataclass
class Detection3D:
    header: Header = field(default_factory=Header)
    results: list[ObjectHypothesisWithPose] = field(default_factory=list)
    bbox: BoundingBox3D = field(default_factory=BoundingBox3D)
    id: str = ""


@dataclass
class Detection3DArray:
    header: Header = field(default_factory=Header)
    detections: list[Detection3D] = field(default_factory=list)


# ------------------------------------------------------------------ map_msgs


@dataclass
class OccupancyGridUpdate:
    header: Header = field(default_factory=Header)
    x: int = 0
    y: int = 0
    width: int = 0
    height: int = 0
    data: array.array = field(default_factory=lambda: array.array("b"))

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "data" and not (isinstance(value, array.array) and value.typecode == "b"):
            value = array.array("b", value)  # as rclpy does (OverflowError out of int8)
        super().__setattr__(name, value)


def _package(monkeypatch: pytest.MonkeyPatch, name: str, **classes: type) -> types.ModuleType:
    pkg = types.ModuleType(name)
    msg = types.ModuleType(f"{name}.msg")
    for cls_name, cls in classes.items():
        setattr(msg, cls_name, cls)
    pkg.msg = msg  # type: ignore[attr-defined]
    monkeypatch.setitem(__import__("sys").modules, name, pkg)
    monkeypatch.setitem(__import__("sys").modules, f"{name}.msg", msg)
    return msg


def install_people_msgs(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    return _package(monkeypatch, "people_msgs", People=People, Person=Person)


def install_hri_msgs(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    return _package(monkeypatch, "hri_msgs", IdsList=IdsList, Group=Group)


def install_vision_msgs(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    return _package(monkeypatch, "vision_msgs", Detection3DArray=Detection3DArray,
                    Detection3D=Detection3D, ObjectHypothesisWithPose=ObjectHypothesisWithPose,
                    ObjectHypothesis=ObjectHypothesis, BoundingBox3D=BoundingBox3D)


def install_map_msgs(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    return _package(monkeypatch, "map_msgs", OccupancyGridUpdate=OccupancyGridUpdate)


def hide_module(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    """Make ``import name`` fail as if the package were not installed."""
    monkeypatch.setitem(__import__("sys").modules, name, None)
    monkeypatch.setitem(__import__("sys").modules, f"{name}.msg", None)


# ------------------------------------------------------------------ tf2_ros


class TransformException(Exception):
    pass


class LookupException(TransformException):
    pass


class ConnectivityException(TransformException):
    pass


class ExtrapolationException(TransformException):
    pass


class InvalidArgumentException(TransformException):
    pass


class Buffer:
    """tf2_ros.Buffer's constructor, set_transform(_static), clear and lookup_transform.

    Holds TransformStamped messages per (parent, child) and serves direct edges
    only, with tf2's rules in time: time 0 is the latest sample; a time between
    two samples is interpolated (translation linearly, yaw along the shorter
    arc; z, roll and pitch are not kept); a time after the newest sample, or
    before the oldest, raises ExtrapolationException with tf2's wording ("into
    the future" / "into the past"). A transform that has not arrived yet is
    simply not there: a test delivers it after the data, as a busy CPU does.
    """

    def __init__(self, cache_time: Any = None, node: Any = None) -> None:
        self.cache_time = cache_time
        self.node = node
        self._edges: dict[tuple[str, str], list[TransformStamped]] = {}
        self._static: set[tuple[str, str]] = set()
        self.calls: list[tuple[str, str, int, int]] = []  # target, source, time ns, timeout ns

    @staticmethod
    def _ns(t: TransformStamped) -> int:
        return t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec

    def set_transform(self, transform: TransformStamped, authority: str) -> bool:
        key = (transform.header.frame_id, transform.child_frame_id)
        samples = self._edges.setdefault(key, [])
        samples.append(transform)
        samples.sort(key=self._ns)
        return True

    def set_transform_static(self, transform: TransformStamped, authority: str) -> bool:
        self._static.add((transform.header.frame_id, transform.child_frame_id))
        return self.set_transform(transform, authority)

    def clear(self) -> None:
        """tf2's Buffer.clear(): every stamped transform goes, static ones stay."""
        self._edges = {k: v for k, v in self._edges.items() if k in self._static}

    def lookup_transform(self, target_frame: str, source_frame: str, time: Any,
                         timeout: Any = None) -> TransformStamped:
        ns = time.nanoseconds
        self.calls.append((target_frame, source_frame, ns,
                           0 if timeout is None else timeout.nanoseconds))
        if target_frame.startswith("/") or source_frame.startswith("/"):
            raise InvalidArgumentException("frame id starts with '/'")
        frames = {f for key in self._edges for f in key}
        for f in (target_frame, source_frame):
            if f not in frames:
                raise LookupException(f'"{f}" passed to lookupTransform argument does not exist')
        samples = self._edges.get((target_frame, source_frame))
        if samples is None:
            raise ConnectivityException(f"Could not find a connection between '{target_frame}' "
                                        f"and '{source_frame}'")
        if ns == 0:
            return samples[-1]
        stamps = [self._ns(s) for s in samples]
        where = (f"when looking up transform from frame [{source_frame}] to frame "
                 f"[{target_frame}]")
        if ns > stamps[-1]:
            raise ExtrapolationException(
                f"Lookup would require extrapolation into the future.  Requested time "
                f"{ns * 1e-9:.6f} but the latest data is at time {stamps[-1] * 1e-9:.6f}, {where}")
        if ns < stamps[0]:
            raise ExtrapolationException(
                f"Lookup would require extrapolation into the past.  Requested time "
                f"{ns * 1e-9:.6f} but the earliest data is at time {stamps[0] * 1e-9:.6f}, "
                f"{where}")
        k = next(i for i, st in enumerate(stamps) if st >= ns)
        if stamps[k] == ns:
            return samples[k]
        a, b = samples[k - 1], samples[k]
        f = (ns - stamps[k - 1]) / (stamps[k] - stamps[k - 1])

        def yaw(t: TransformStamped) -> float:
            q = t.transform.rotation
            return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))

        ya, yb = yaw(a), yaw(b)
        y = ya + f * math.remainder(yb - ya, 2 * math.pi)
        out = TransformStamped()
        out.header.frame_id, out.child_frame_id = target_frame, source_frame
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        ta, tb = a.transform.translation, b.transform.translation
        out.transform.translation.x = ta.x + f * (tb.x - ta.x)
        out.transform.translation.y = ta.y + f * (tb.y - ta.y)
        out.transform.rotation.z, out.transform.rotation.w = math.sin(y / 2), math.cos(y / 2)
        return out


class TransformListener:
    def __init__(self, buffer: Buffer, node: Any, *, spin_thread: bool = False,
                 qos: Any = None, static_qos: Any = None) -> None:
        self.buffer = buffer
        self.node = node
        self.spin_thread = spin_thread


def install_tf2_ros(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    mod = types.ModuleType("tf2_ros")
    for obj in (TransformException, LookupException, ConnectivityException,
                ExtrapolationException, InvalidArgumentException, Buffer, TransformListener):
        setattr(mod, obj.__name__, obj)
    monkeypatch.setitem(__import__("sys").modules, "tf2_ros", mod)
    return mod
