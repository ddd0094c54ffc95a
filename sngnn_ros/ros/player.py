"""`scene_player`: publishes a SocNav1 scene as the estimator's input topics.

Usage::

    scene_player [FILE] [--index N] [--rate HZ] [--frame F] [--offset X Y YAW]
                 [--no-interactions] [--ros-args -p index:=N ...]

FILE is a SocNav1 JSON-lines file (default: the bundled
``scenes/default_scene.json``); the command-line options give the defaults of
the ROS parameters of the same names (``scene_file``, ``index``, ``rate_hz``,
``frame_id``, ``offset_x``/``offset_y``/``offset_yaw``,
``publish_interactions``), which ``--ros-args -p`` overrides.

SocNav1 numbers are converted by `sngnn_ros.core.scene.read_socnav1` (robot frame,
REP 103, metres). The robot sits at the origin of that frame facing +x; the
offset pose moves the whole scene, robot included, so that it can be played
as map-frame inputs away from the origin. Published at ``rate_hz`` with fresh
stamps, in frame ``frame_id``:

- ``people``, ``objects``: geometry_msgs/PoseArray (objects latched);
- ``room``: geometry_msgs/PolygonStamped (latched: RELIABLE + TRANSIENT_LOCAL);
- ``robot_pose``: geometry_msgs/PoseStamped;
- ``interactions``: std_msgs/Int32MultiArray, the scene's links as index pairs
  (see `sngnn_ros.msg_adapters.interactions`), unless disabled.

Data credit: SocNav1 by Luis J. Manso, Pilar Bachiller, Pedro Núñez,
Luis V. Calderita and Diego R. Faria, Creative Commons Attribution 4.0
(CC BY 4.0); upstream gnns4hri/SocNav1.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import rclpy
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Int32MultiArray

from sngnn_ros.msg_adapters import (
    entities_to_pose_array,
    interactions_to_msg,
    room_to_polygon,
    xyyaw_to_pose_stamped,
)

from ..core.resources import ResourceError, default_scene_path
from ..core.scene import LabelledScene, Scene, SceneError, read_socnav1
from ..estimator.pipeline import InteractionRef
from .entry import bad_ros_arguments, init_ros, run_node
from .qos import LATCHED_QOS, STREAM_QOS

NODE_NAME = "scene_player"



def interaction_refs(scene: Scene) -> tuple[InteractionRef, ...]:
    """The scene's interactions as array indices (human first), each pair once."""
    humans = {e.id: k for k, e in enumerate(scene.humans)}
    objects = {e.id: k for k, e in enumerate(scene.objects)}
    out = []
    for it in scene.unique_interactions():
        a, b = (it.a, it.b) if it.a in humans else (it.b, it.a)
        if a not in humans:
            continue  # object-object: not representable (and rejected by Scene.validate)
        if b in humans:
            out.append(InteractionRef(humans[a], humans[b], False))
        else:
            out.append(InteractionRef(humans[a], objects[b], True))
    return tuple(out)


class ScenePlayer(Node):
    """Publishes one SocNav1 scene on people/objects/room/robot_pose(/interactions)."""

    def __init__(self, defaults: dict[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        d = {"scene_file": "", "index": 0, "rate_hz": 2.0, "frame_id": "map",
             "offset_x": 0.0, "offset_y": 0.0, "offset_yaw": 0.0,
             "publish_interactions": True} | (defaults or {})
        docs = {
            "scene_file": "SocNav1 JSON-lines file; '' = the bundled default scene",
            "index": "which scene (line) of the file, from 0",
            "rate_hz": "publishing rate [Hz]",
            "frame_id": "frame of every published message",
            "offset_x": "x of the robot (and the scene's origin) in frame_id [m]",
            "offset_y": "y of the robot (and the scene's origin) in frame_id [m]",
            "offset_yaw": "yaw of the robot (and the scene) in frame_id [rad]",
            "publish_interactions": "publish the scene's links on `interactions`",
        }
        for name, value in d.items():
            self.declare_parameter(name, value, ParameterDescriptor(description=docs[name],
                                                                    read_only=True))
        p = {name: self.get_parameter(name).value for name in d}
        path = Path(p["scene_file"]) if p["scene_file"] else default_scene_path()
        scenes = read_socnav1(path)
        if not 0 <= p["index"] < len(scenes):
            raise SceneError(f"{path}: index {p['index']} out of range (0..{len(scenes) - 1})")
        if not p["frame_id"]:
            raise SceneError("frame_id must not be empty")
        if p["rate_hz"] <= 0:
            raise SceneError(f"rate_hz must be > 0, got {p['rate_hz']}")
        self.labelled: LabelledScene = scenes[p["index"]]
        self.pose = (float(p["offset_x"]), float(p["offset_y"]), float(p["offset_yaw"]))
        self.scene = self.labelled.scene.transformed(*self.pose)
        self.frame_id: str = p["frame_id"]
        self.refs = interaction_refs(self.scene) if p["publish_interactions"] else None

        self._people = self.create_publisher(PoseArray, "people", STREAM_QOS)
        self._objects = self.create_publisher(PoseArray, "objects", LATCHED_QOS)
        self._room = self.create_publisher(PolygonStamped, "room", LATCHED_QOS)
        self._robot = self.create_publisher(PoseStamped, "robot_pose", STREAM_QOS)
        self._inter = (self.create_publisher(Int32MultiArray, "interactions", STREAM_QOS)
                       if self.refs is not None else None)
        self.create_timer(1.0 / p["rate_hz"], self.publish_scene)
        self.get_logger().info(
            f"publishing SocNav1 scene '{self.labelled.identifier}' ({path}, index "
            f"{p['index']}): {len(self.scene.humans)} people, {len(self.scene.objects)} objects, "
            f"{len(self.scene.unique_interactions())} interactions, robot at "
            f"({self.pose[0]:g}, {self.pose[1]:g}, {self.pose[2]:g}) in '{self.frame_id}', "
            f"{p['rate_hz']:g} Hz"
        )
        self.publish_scene()

    def publish_scene(self) -> None:
        stamp = self.get_clock().now().nanoseconds
        sc, frame = self.scene, self.frame_id
        self._room.publish(room_to_polygon(sc.room, frame, stamp))
        self._objects.publish(entities_to_pose_array(sc.objects, frame, stamp))
        if self._inter is not None and self.refs is not None:
            self._inter.publish(interactions_to_msg(self.refs))
        self._people.publish(entities_to_pose_array(sc.humans, frame, stamp))
        self._robot.publish(xyyaw_to_pose_stamped(*self.pose, frame, stamp))


def _parse(argv: list[str]) -> dict[str, Any]:
    ap = argparse.ArgumentParser(prog="scene_player", description=__doc__.split("\n\n")[0])
    ap.add_argument("scene_file", nargs="?", help="SocNav1 JSON-lines file (default: bundled)")
    ap.add_argument("--index", type=int, help="scene (line) of the file, from 0")
    ap.add_argument("--rate", dest="rate_hz", type=float, help="publishing rate [Hz]")
    ap.add_argument("--frame", dest="frame_id", help="frame_id of the messages (default map)")
    ap.add_argument("--offset", nargs=3, type=float, metavar=("X", "Y", "YAW"),
                    help="pose of the robot (and the scene) in the frame [m, m, rad]")
    ap.add_argument("--no-interactions", dest="publish_interactions", action="store_false",
                    default=None, help="do not publish the scene's links")
    ns = ap.parse_args(argv)
    out = {k: v for k, v in vars(ns).items() if v is not None and k != "offset"}
    if ns.offset:
        out.update(offset_x=ns.offset[0], offset_y=ns.offset[1], offset_yaw=ns.offset[2])
    return out


def main(args: list[str] | None = None) -> int:
    """Entry point of the `scene_player` executable; returns the exit status."""
    import sys

    argv = sys.argv if args is None else args
    try:
        plain = remove_ros_args(argv)
    except RuntimeError as exc:  # a malformed --ros-args part
        bad_ros_arguments("scene_player", exc)
        return 2
    defaults = _parse(plain[1:])
    if not init_ros("scene_player", argv):
        return 2
    return run_node(NODE_NAME, lambda: ScenePlayer(defaults), rclpy.spin,
                    (SceneError, ResourceError, OSError, ParameterException))


if __name__ == "__main__":
    raise SystemExit(main())
