"""Recordings made up from scenes, written as ROS 2 bags with rosbags (tests, the benchmark).

A `Recording` is people walking straight at constant velocities from where a
scene puts them, a room, and a robot moving slowly along x, sampled as a robot
would record them: people at ``people_hz`` as the node's ``people_type`` takes
them (`PEOPLE_TOPICS`; ROS4HRI's ``person_<id>`` frames on ``/tf`` just before
their ``IdsList``), the robot either on
``/tf`` (``odom -> base_link`` at ``robot_hz``, ``map -> odom`` once on
``/tf_static``) or as ``geometry_msgs/PoseStamped`` on ``/robot_pose``, and the
room once, first, on ``/room``. Every message is built with the adapters'
builders (`sngnn_ros.msg_adapters`) and the typestore's classes, stamped with
its receive time (header stamp = log time, as a live recording has them).
`write_bag` writes one in either storage format.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import StoragePlugin, Writer

from ...core.scene import Scene
from ...estimator.frames import Transform2D
from ...msg_adapters.common import make_header
from ...msg_adapters.geometry import (
    planar_pose,
    room_to_polygon,
    xyyaw_to_pose_stamped,
)
from ...msg_adapters.transforms import transform2d_to_transform_stamped
from .types import RosbagsClasses, bag_typestore

__all__ = ["T0_NS", "Recording", "walkers_recording", "write_bag"]

T0_NS = 1_700_000_000 * 10**9  # a recording's first stamp (2023) [ns]
SEC = 10**9


@dataclass(frozen=True)
class Recording:
    """What is recorded (module doc); positions [m], velocities [m/s], rates [Hz]."""

    walkers: tuple[tuple[float, float, float, float], ...]  # (x0, y0, vx, vy)
    room: NDArray[np.float64]
    duration_s: float = 4.0
    people_hz: float = 10.0
    robot_hz: float = 20.0
    robot_start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (x, y, yaw) in map
    robot_speed: float = 0.2  # along x [m/s]
    odom_in_map: tuple[float, float, float] = (0.5, -0.25, 0.1)  # map -> odom (x, y, yaw)
    robot_on: str = "tf"  # or "pose_stamped"
    people_type: str = "pose_array"  # or "people_msgs"
    frame: str = "map"
    t0_ns: int = T0_NS
    gaps: tuple[tuple[float, float], ...] = field(default=())  # (from, to) [s]: no people
    bounce_m: float = 0.0  # > 0: people turn back at |x|, |y| = bounce_m (they stay around)

    @classmethod
    def of_scene(cls, scene: Scene, speed: float = 0.6, **kw: Any) -> Recording:
        """The scene's people, each walking the way it faces at `speed`; its room."""
        walkers = tuple((h.x, h.y, speed * math.cos(h.yaw), speed * math.sin(h.yaw))
                        for h in scene.humans)
        return cls(walkers, np.asarray(scene.room, dtype=np.float64), **kw)

    def people_at(self, t_s: float) -> list[tuple[float, float, float, float, float]]:
        """(x, y, yaw, vx, vy) of every walker at `t_s` after the start."""
        out = []
        for x0, y0, vx0, vy0 in self.walkers:
            x, vx = _walk(x0, vx0, t_s, self.bounce_m)
            y, vy = _walk(y0, vy0, t_s, self.bounce_m)
            out.append((x, y, math.atan2(vy, vx) if vx or vy else 0.0, vx, vy))
        return out

    def robot_at(self, t_s: float) -> tuple[float, float, float]:
        """The robot (x, y, yaw) in ``frame`` at `t_s`."""
        x, y, yaw = self.robot_start
        return (x + self.robot_speed * t_s * math.cos(yaw),
                y + self.robot_speed * t_s * math.sin(yaw), yaw)


def _walk(p0: float, v: float, t_s: float, bounce_m: float) -> tuple[float, float]:
    """Position [m] and velocity [m/s] along one axis at `t_s`: straight on, or turning
    back at ±`bounce_m` (a triangle wave)."""
    p = p0 + v * t_s
    if bounce_m <= 0:
        return p, v
    u = (p + bounce_m) % (4 * bounce_m)
    return (u - bounce_m, v) if u <= 2 * bounce_m else (3 * bounce_m - u, -v)


def walkers_recording(n: int, duration_s: float = 20.0, half_m: float = 5.0,
                      **kw: Any) -> Recording:
    """`n` people walking at 0.6..1.4 m/s in varied directions, placed deterministically
    1..3 m around a standing robot, turning back 3.5 m from it so that all of them stay
    in its 8 m map, in a square room of side 2 `half_m` [m] (the benchmark's 8 walking
    people)."""
    rng = np.random.default_rng(46)
    walkers = []
    for k in range(n):
        ang = 2 * math.pi * k / max(n, 1) + rng.uniform(-0.3, 0.3)
        r = rng.uniform(1.0, 3.0)
        heading = ang + math.pi / 2 + rng.uniform(-0.5, 0.5)
        speed = rng.uniform(0.6, 1.4)
        walkers.append((r * math.cos(ang), r * math.sin(ang), speed * math.cos(heading),
                        speed * math.sin(heading)))
    room = np.array([[-half_m, -half_m], [half_m, -half_m], [half_m, half_m],
                     [-half_m, half_m]])
    return Recording(tuple(walkers), room, duration_s=duration_s, robot_speed=0.0,
                     bounce_m=3.5, **kw)


def _ticks(rec: Recording, hz: float) -> Iterator[tuple[int, float]]:
    step = round(SEC / hz)
    for k in range(int(rec.duration_s * hz) + 1):
        yield rec.t0_ns + k * step, k * step / SEC


#: people_type -> (topic, type) of a recording's people
PEOPLE_TOPICS = {"pose_array": ("/people", "geometry_msgs/msg/PoseArray"),
                 "people_msgs": ("/people", "people_msgs/msg/People"),
                 "detection3d": ("/detections", "vision_msgs/msg/Detection3DArray"),
                 "hri": ("/humans/persons/tracked", "hri_msgs/msg/IdsList")}


def _people(rec: Recording, c: RosbagsClasses, stamp: int, t_s: float) -> list[tuple[str, Any]]:
    """The people messages at `t_s`: (topic, message); ROS4HRI's persons are tf frames."""
    rows = rec.people_at(t_s)
    header = make_header(rec.frame, stamp, c)
    topic = PEOPLE_TOPICS[rec.people_type][0]
    if rec.people_type == "hri":
        ids = c("hri_msgs/msg/IdsList")(header=header, ids=[f"p{k}" for k in range(len(rows))])
        frames = [transform2d_to_transform_stamped(Transform2D(x, y, yaw, stamp), rec.frame,
                                                   f"person_p{k}", c)
                  for k, (x, y, yaw, _vx, _vy) in enumerate(rows)]
        return [("/tf", c("tf2_msgs/msg/TFMessage")(transforms=frames)), (topic, ids)]
    if rec.people_type == "detection3d":
        hyp, det = c("vision_msgs/msg/ObjectHypothesisWithPose"), c("vision_msgs/msg/Detection3D")
        box, label = c("vision_msgs/msg/BoundingBox3D"), c("vision_msgs/msg/ObjectHypothesis")
        return [(topic, c("vision_msgs/msg/Detection3DArray")(header=header, detections=[
            det(header=header, id=f"p{k}", bbox=box(center=planar_pose(x, y, 0.0, c)),
                results=[hyp(hypothesis=label(class_id="person", score=0.9))])
            for k, (x, y, _yaw, _vx, _vy) in enumerate(rows)]))]
    return [(topic, _people_message(rec, c, header, rows))]


def _people_message(rec: Recording, c: RosbagsClasses, header: Any, rows: list) -> Any:
    if rec.people_type == "people_msgs":
        person, point = c("people_msgs/msg/Person"), c("geometry_msgs/msg/Point")
        return c("people_msgs/msg/People")(header=header, people=[
            person(name=f"p{k}", position=point(x=x, y=y, z=0.0),
                   velocity=point(x=vx, y=vy, z=0.0), reliability=1.0)
            for k, (x, y, _yaw, vx, vy) in enumerate(rows)])
    return c("geometry_msgs/msg/PoseArray")(
        header=header, poses=[planar_pose(x, y, yaw, c) for x, y, yaw, _vx, _vy in rows])


def _robot(rec: Recording, c: RosbagsClasses, stamp: int, t_s: float) -> tuple[str, Any]:
    x, y, yaw = rec.robot_at(t_s)
    if rec.robot_on == "pose_stamped":
        return "/robot_pose", xyyaw_to_pose_stamped(x, y, yaw, rec.frame, stamp, c)
    odom = Transform2D(*rec.odom_in_map)
    base = odom.inverse() @ Transform2D(x, y, yaw)  # T_odom_base
    t = transform2d_to_transform_stamped(Transform2D(base.x, base.y, base.yaw, stamp), "odom",
                                         "base_link", c)
    return "/tf", c("tf2_msgs/msg/TFMessage")(transforms=[t])


def messages(rec: Recording, c: RosbagsClasses) -> list[tuple[int, str, Any]]:
    """(log time [ns], topic, message) of the whole recording, in time order."""
    out: list[tuple[int, str, Any]] = [
        (rec.t0_ns, "/room", room_to_polygon(rec.room, rec.frame, rec.t0_ns, c))]
    if rec.robot_on == "tf":
        static = transform2d_to_transform_stamped(Transform2D(*rec.odom_in_map, rec.t0_ns),
                                                  rec.frame, "odom", c)
        out.append((rec.t0_ns, "/tf_static", c("tf2_msgs/msg/TFMessage")(transforms=[static])))
    for stamp, t_s in _ticks(rec, rec.robot_hz):
        out.append((stamp, *_robot(rec, c, stamp, t_s)))
    for stamp, t_s in _ticks(rec, rec.people_hz):
        if not any(a <= t_s < b for a, b in rec.gaps):
            out += [(stamp, topic, msg) for topic, msg in _people(rec, c, stamp, t_s)]
    return sorted(out, key=lambda m: m[0])  # stable: a stamp's tf before its ids


TYPES = {"/room": "geometry_msgs/msg/PolygonStamped", "/tf": "tf2_msgs/msg/TFMessage",
         "/tf_static": "tf2_msgs/msg/TFMessage", "/robot_pose": "geometry_msgs/msg/PoseStamped"}


def write_bag(folder: Path, rec: Recording, storage: str = "mcap",
              extra: Sequence[tuple[int, str, str, Any]] = ()) -> Path:
    """Write `rec` as a rosbag2 bag in `folder` (it must not exist); the storage file
    (``folder/<name>.mcap`` or ``.db3``), which is a bag by itself.

    Args:
        extra: more (log time, topic, type, message) to write.
    """
    store = bag_typestore()
    c = RosbagsClasses(store)
    types = TYPES | dict([PEOPLE_TOPICS[rec.people_type]])
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    rows = [(t, topic, types[topic], msg) for t, topic, msg in messages(rec, c)]
    rows = sorted([*rows, *extra], key=lambda r: r[0])
    with Writer(folder, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        for t, topic, msgtype, msg in rows:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, store.serialize_cdr(msg, msgtype))
    return folder / f"{folder.name}.{'mcap' if storage == 'mcap' else 'db3'}"


def with_gap(rec: Recording, start_s: float, end_s: float) -> Recording:
    """`rec` with no people messages from `start_s` to `end_s` [s]."""
    return replace(rec, gaps=(*rec.gaps, (start_s, end_s)))
