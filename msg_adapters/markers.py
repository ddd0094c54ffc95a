"""What the node believes, as visualization_msgs/MarkerArray for RViz.

`scene_markers` draws one `sngnn_ros.core.scene.Scene` (already in ``frame_id``,
normally ``global_frame``): people as cylinders with an arrow for the
direction each faces, objects as cubes, interactions as lines (given ones in
green, inferred ones in orange: `GIVEN_COLOUR` / `INFERRED_COLOUR`), the
room polygon as a closed line, and optionally the robot (an arrow) and a text
label over each person (e.g. the tracker id).

The array starts with one ``DELETEALL`` marker, so RViz drops everything the
previous array drew (no ghosts when people leave), then every marker with a
stable id per namespace: the k-th person is id k in ``people``,
``people_heading``, ``people_labels`` and ``people_velocity`` (an arrow along
the person's velocity, as long as the distance covered in one second, for
people with a non-zero velocity); the k-th object id k in ``objects``;
``interactions``, ``room`` and ``robot`` are one marker each, id 0.
Positions [m], headings [rad]; markers lie on the ground plane (z up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from sngnn_ros.core.scene import Scene

from .classes import MessageClasses, ros_class
from .common import make_header
from .geometry import planar_pose

__all__ = [
    "GIVEN_COLOUR",
    "INFERRED_COLOUR",
    "NAMESPACES",
    "scene_markers",
]

NAMESPACES = ("people", "people_heading", "people_labels", "objects", "interactions", "room",
              "robot", "people_velocity")
PERSON_COLOUR = (0.2, 0.4, 1.0, 0.9)
HEADING_COLOUR = (1.0, 1.0, 1.0, 1.0)
VELOCITY_COLOUR = (1.0, 0.2, 0.8, 1.0)  # a person's velocity (magenta)
OBJECT_COLOUR = (0.6, 0.4, 0.2, 0.9)
GIVEN_COLOUR = (0.1, 0.8, 0.1, 1.0)  # interactions from a message (interactions topic, groups)
INFERRED_COLOUR = (1.0, 0.55, 0.0, 1.0)  # interactions inferred from the geometry
ROOM_COLOUR = (0.5, 0.5, 0.5, 1.0)
ROBOT_COLOUR = (0.9, 0.1, 0.1, 1.0)

PERSON_RADIUS = 0.25  # [m]
PERSON_HEIGHT = 1.6  # [m]
HEADING_LENGTH = 0.7  # [m]
OBJECT_SIZE = 0.5  # [m]
LINE_WIDTH = 0.05  # [m]
LINE_Z = 1.0  # [m] height of interaction lines and heading arrows
VELOCITY_Z = 0.3  # [m] height of velocity arrows (below the heading arrows)
VELOCITY_SECONDS = 1.0  # [s] a velocity arrow is as long as one second of walking


class _Builder:
    """Markers of one array: their header and the message classes to build them with."""

    def __init__(self, header: Any, classes: MessageClasses) -> None:
        self.header = header
        self.classes = classes
        self.marker = classes("visualization_msgs/msg/Marker")  # its constants: ADD, ARROW...

    def point(self, x: float, y: float, z: float) -> Any:
        return self.classes("geometry_msgs/msg/Point")(x=float(x), y=float(y), z=float(z))

    def __call__(self, ns: str, mid: int, mtype: int, colour: tuple[float, float, float, float],
                 scale: tuple[float, float, float], x: float = 0.0, y: float = 0.0,
                 z: float = 0.0, yaw: float = 0.0) -> Any:
        c = self.classes
        return self.marker(
            header=self.header, ns=ns, id=mid, type=mtype, action=self.marker.ADD,
            pose=planar_pose(x, y, yaw, c, z),
            scale=c("geometry_msgs/msg/Vector3")(x=scale[0], y=scale[1], z=scale[2]),
            color=c("std_msgs/msg/ColorRGBA")(r=colour[0], g=colour[1], b=colour[2],
                                              a=colour[3]))


def scene_markers(scene: Scene, frame_id: str, stamp_ns: int, interactions_given: bool,
                  robot: Sequence[float] | None = None, labels: Sequence[str] = (),
                  classes: MessageClasses = ros_class) -> Any:
    """The markers of `scene` in `frame_id` at `stamp_ns` [ns] (see module doc).

    Args:
        interactions_given: the scene's interactions came from a message (green)
            rather than the geometric rule (orange).
        robot: (x [m], y [m], yaw [rad]) of the robot, or None to leave it out.
        labels: a text per person (same order as ``scene.humans``); '' or a
            short list draws no text for the rest.
        classes: the message classes to build with (`sngnn_ros.msg_adapters.classes`).
    """
    mk = _Builder(make_header(frame_id, stamp_ns, classes), classes)
    m = mk.marker
    out = [_delete_all(mk)]
    for k, h in enumerate(scene.humans):
        out.append(mk("people", k, m.CYLINDER, PERSON_COLOUR,
                      (2 * PERSON_RADIUS, 2 * PERSON_RADIUS, PERSON_HEIGHT),
                      h.x, h.y, PERSON_HEIGHT / 2))
        out.append(mk("people_heading", k, m.ARROW, HEADING_COLOUR,
                      (HEADING_LENGTH, 0.08, 0.08), h.x, h.y, LINE_Z, h.yaw))
        if k < len(labels) and labels[k]:
            text = mk("people_labels", k, m.TEXT_VIEW_FACING, HEADING_COLOUR,
                      (0.0, 0.0, 0.3), h.x, h.y, PERSON_HEIGHT + 0.3)
            text.text = str(labels[k])
            out.append(text)
        speed = math.hypot(h.vx, h.vy)
        if speed > 0.0:
            out.append(mk("people_velocity", k, m.ARROW, VELOCITY_COLOUR,
                          (speed * VELOCITY_SECONDS, 0.1, 0.1), h.x, h.y, VELOCITY_Z,
                          math.atan2(h.vy, h.vx)))
    for k, o in enumerate(scene.objects):
        out.append(mk("objects", k, m.CUBE, OBJECT_COLOUR,
                      (OBJECT_SIZE, OBJECT_SIZE, OBJECT_SIZE), o.x, o.y, OBJECT_SIZE / 2, o.yaw))
    where = {e.id: (e.x, e.y) for e in (*scene.humans, *scene.objects)}
    pairs = [it for it in scene.unique_interactions() if it.a in where and it.b in where]
    if pairs:
        lines = mk("interactions", 0, m.LINE_LIST,
                   GIVEN_COLOUR if interactions_given else INFERRED_COLOUR, (LINE_WIDTH, 0.0, 0.0))
        lines.points = [mk.point(where[e][0], where[e][1], LINE_Z)
                        for it in pairs for e in (it.a, it.b)]
        out.append(lines)
    if len(scene.room):
        room = mk("room", 0, m.LINE_STRIP, ROOM_COLOUR, (LINE_WIDTH, 0.0, 0.0))
        room.points = [mk.point(x, y, 0.0) for x, y in scene.room]  # closed
        out.append(room)
    if robot is not None:
        rx, ry, ryaw = (float(v) for v in robot)
        if all(math.isfinite(v) for v in (rx, ry, ryaw)):
            out.append(mk("robot", 0, m.ARROW, ROBOT_COLOUR, (0.8, 0.15, 0.15), rx, ry, 0.1,
                          ryaw))
    return classes("visualization_msgs/msg/MarkerArray")(markers=out)


def _delete_all(mk: _Builder) -> Any:
    """The array's first marker: RViz (and Foxglove) drop what the previous array drew."""
    return mk.marker(header=mk.header, action=mk.marker.DELETEALL)
