"""Which message type each input parameter value means, and how it becomes plain data.

The node's parameters ``people_type`` / ``objects_type`` and
``robot_pose_source`` name an entry here. Each entry knows the ROS package and
Python module of its message (imported only when the entry is used: the node
calls `InputType.message_type()` at start-up, and a missing package is a
`MessagePackageMissing` error naming it) and its adapter.

People / objects entries turn a message into `sngnn_ros.estimator.tracks.Observation`s
in ``global_frame`` with `observations_in_frame` (adapt, then the one safe
lookup of `sngnn_ros.estimator.frames`, then move positions, yaws and velocities), ready
for `sngnn_ros.estimator.tracks.Tracker.update`:

==============  =====================================  =====================================
value           message (package)                      notes
==============  =====================================  =====================================
pose_array      geometry_msgs/PoseArray                one pose per entity, yaw given; not
                                                       tracked (each message replaces the last)
people_msgs     people_msgs/People (people_msgs)       tracked by ``name``; velocity given;
                                                       no yaw (``yaw_from_z`` opt-in)
hri             hri_msgs/IdsList (hri_msgs)            ROS4HRI: ids of tracked persons; each
                                                       pose from tf frame ``person_<id>``;
                                                       a message lists all tracks; needs tf2
detection3d     vision_msgs/Detection3DArray           class filter and score threshold;
                (vision_msgs)                          tracked by ``id``; velocity from
                                                       successive positions
==============  =====================================  =====================================

Objects accept ``pose_array`` and ``detection3d``. Robot pose sources
(`ROBOT_POSE_SOURCES`): ``pose_stamped`` (geometry_msgs/PoseStamped),
``pose_with_covariance`` (geometry_msgs/PoseWithCovarianceStamped, e.g.
``amcl_pose``), ``odometry`` (nav_msgs/Odometry, e.g. ``odom`` or
``odometry/filtered``), ``tf`` (no topic: ``global_frame -> robot_base_frame``
through tf2, as Nav2 does; `robot_pose_from_tf`). ``map_subscribe_updates``:
map_msgs/OccupancyGridUpdate (map_msgs), `map_update_type`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sngnn_ros.estimator.frames import FrameError, FrameTransformer, LookupResult, normalize_frame
from sngnn_ros.estimator.tracks import Observation, transform_observations

from .common import Stamped
from .detection3d import detections_to_observations
from .geometry import pose_array_to_entities, pose_stamped_to_xyyaw
from .hri import group_to_members, ids_list_to_ids, person_observations
from .people import people_to_observations
from .robot_pose import odometry_to_xyyaw, pose_with_covariance_to_xyyaw

__all__ = [
    "GROUPS_TYPE",
    "OBJECT_TYPES",
    "PEOPLE_TYPES",
    "ROBOT_POSE_SOURCES",
    "AdapterOptions",
    "InputType",
    "MessagePackageMissing",
    "RobotPoseSource",
    "objects_input",
    "observations_in_frame",
    "people_input",
    "robot_pose_from_tf",
    "map_update_type",
    "robot_pose_source",
]

#: How to get each optional package on a ROS 2 Jazzy machine.
INSTALL_HINTS = {
    "people_msgs": "it is not released for Jazzy: build it from source "
                   "(https://github.com/wg-perception/people, branch ros2) in your workspace",
    "hri_msgs": "apt install ros-jazzy-hri-msgs",
    "vision_msgs": "apt install ros-jazzy-vision-msgs",
    "map_msgs": "apt install ros-jazzy-map-msgs",
}


class MessagePackageMissing(RuntimeError):
    """A configured input type whose ROS message package cannot be imported."""


@dataclass(frozen=True)
class AdapterOptions:
    """Per-input adapter settings (from the node's parameters).

    Attributes:
        classes: detection3d: the class ids kept (empty = all).
        min_score: detection3d: the lowest hypothesis score kept.
        yaw_from_z: people_msgs: the facing yaw [rad] is in ``position.z``.
        yaw_from_box: detection3d: use the box orientation as the yaw (objects).
        min_reliability: people_msgs: people with a lower ``reliability`` are left out.
    """

    classes: tuple[str, ...] = ()
    min_score: float = 0.0
    yaw_from_z: bool = False
    yaw_from_box: bool = False
    min_reliability: float = 0.0


def _import(package: str, module: str, type_name: str, what: str) -> type:
    try:
        return getattr(importlib.import_module(module), type_name)
    except (ImportError, AttributeError) as exc:
        hint = INSTALL_HINTS.get(package, f"install the ROS package {package}")
        raise MessagePackageMissing(
            f"{what} needs the ROS message package '{package}' ({module}.{type_name}), which "
            f"cannot be imported ({exc}); {hint}") from exc


@dataclass(frozen=True)
class InputType:
    """One value of ``people_type`` / ``objects_type``.

    Attributes:
        name: the parameter value.
        package, module, type_name: where the message class lives.
        adapt: message + options -> observations in the message's frame (for
            'hri': the ids, see `observations_in_frame`).
        needs_tf: unusable without tf2 (poses come from tf frames).
        complete: each message lists every current track (missing ids are gone).
        velocity_from_positions: the tracker should estimate velocities.
        default_topic: the usual topic of such trackers.
    """

    name: str
    package: str
    module: str
    type_name: str
    adapt: Callable[[Any, AdapterOptions], Stamped[Any]]
    needs_tf: bool = False
    complete: bool = False
    velocity_from_positions: bool = False
    default_topic: str = ""

    @property
    def ros_type(self) -> str:
        """The ROS type name, as bags and DDS write it: ``'pkg/msg/Type'``."""
        return f"{self.package}/msg/{self.type_name}"

    def message_type(self, what: str = "") -> type:
        """The message class (imported now); `MessagePackageMissing` names the package."""
        return _import(self.package, self.module, self.type_name,
                       what or f"type '{self.name}'")


def _pose_array(msg: Any, opt: AdapterOptions) -> Stamped[tuple[Observation, ...]]:
    ents = pose_array_to_entities(msg, "PoseArray")
    return Stamped(tuple(Observation("", e.x, e.y, e.yaw) for e in ents.value),
                   normalize_frame(ents.frame_id), ents.stamp_ns)


PEOPLE_TYPES: dict[str, InputType] = {
    "pose_array": InputType("pose_array", "geometry_msgs", "geometry_msgs.msg", "PoseArray",
                            _pose_array, default_topic="people"),
    "people_msgs": InputType(
        "people_msgs", "people_msgs", "people_msgs.msg", "People",
        lambda m, o: people_to_observations(m, yaw_from_z=o.yaw_from_z,
                                            min_reliability=o.min_reliability,
                                            zero_velocity_unknown=True),
        velocity_from_positions=True, default_topic="/people"),
    "hri": InputType("hri", "hri_msgs", "hri_msgs.msg", "IdsList",
                     lambda m, o: ids_list_to_ids(m), needs_tf=True, complete=True,
                     velocity_from_positions=True, default_topic="/humans/persons/tracked"),
    "detection3d": InputType(
        "detection3d", "vision_msgs", "vision_msgs.msg", "Detection3DArray",
        lambda m, o: detections_to_observations(m, o.classes, o.min_score, o.yaw_from_box),
        velocity_from_positions=True, default_topic="detections"),
}
OBJECT_TYPES: dict[str, InputType] = {k: PEOPLE_TYPES[k] for k in ("pose_array", "detection3d")}
#: ROS4HRI groups (with people_type 'hri'): hri_msgs/Group -> (group_id, members).
GROUPS_TYPE = InputType("hri_groups", "hri_msgs", "hri_msgs.msg", "Group",
                        lambda m, o: group_to_members(m),
                        default_topic="/humans/interactions/groups")


def map_update_type() -> type:
    """map_msgs/OccupancyGridUpdate (``map_subscribe_updates``), imported now;
    `MessagePackageMissing` names the package."""
    return _import("map_msgs", "map_msgs.msg", "OccupancyGridUpdate",
                   "map_subscribe_updates (partial map updates)")


def _choose(table: dict[str, Any], name: str, param: str) -> Any:
    if name not in table:
        raise ValueError(f"{param} must be one of {sorted(table)}, got {name!r}")
    return table[name]


def people_input(name: str) -> InputType:
    """The `InputType` of a ``people_type`` value; `ValueError` lists the choices."""
    return _choose(PEOPLE_TYPES, name, "people_type")


def objects_input(name: str) -> InputType:
    """The `InputType` of an ``objects_type`` value; `ValueError` lists the choices."""
    return _choose(OBJECT_TYPES, name, "objects_type")


def observations_in_frame(
    kind: InputType, msg: Any, options: AdapterOptions, transformer: FrameTransformer,
) -> tuple[Stamped[tuple[Observation, ...]], LookupResult | None, list[FrameError]]:
    """Adapt a people/objects message and move it into ``transformer.target``.

    Returns:
        (observations in the target frame with the message's stamp; the lookup
        used (None for 'hri', whose poses are looked up per person); per-person
        lookup errors ('hri' only: those people are left out)).

    Raises:
        AdapterError: a bad message.
        FrameError: the message's frame cannot be transformed (the message is
            not used; both frames are named).
    """
    adapted = kind.adapt(msg, options)
    if kind.needs_tf:  # hri: ids only, each pose from its person_<id> frame
        obs, errors = person_observations(adapted.value, transformer, adapted.stamp_ns)
        return obs, None, errors
    res = transformer.lookup(adapted.frame_id, adapted.stamp_ns)
    moved = transform_observations(adapted.value, res.transform)
    return Stamped(moved, transformer.target, adapted.stamp_ns), res, []


@dataclass(frozen=True)
class RobotPoseSource:
    """One value of ``robot_pose_source``.

    Attributes:
        name: the parameter value.
        package, module, type_name: the message ('' for 'tf': no topic).
        adapt: message -> (x, y, yaw) in the message's frame.
        needs_tf: the pose comes from tf (``global_frame -> robot_base_frame``).
        default_topic: the usual Nav2 topic.
    """

    name: str
    package: str
    module: str
    type_name: str
    adapt: Callable[[Any], Stamped[tuple[float, float, float]]] | None
    needs_tf: bool = False
    default_topic: str = ""

    @property
    def ros_type(self) -> str:
        """The ROS type name ``'pkg/msg/Type'``; '' for 'tf' (no topic)."""
        return f"{self.package}/msg/{self.type_name}" if self.module else ""

    def message_type(self, what: str = "") -> type | None:
        """The message class, None for 'tf'; `MessagePackageMissing` names the package."""
        if not self.module:
            return None
        return _import(self.package, self.module, self.type_name,
                       what or f"robot_pose_source '{self.name}'")


ROBOT_POSE_SOURCES: dict[str, RobotPoseSource] = {
    "pose_stamped": RobotPoseSource("pose_stamped", "geometry_msgs", "geometry_msgs.msg",
                                    "PoseStamped", pose_stamped_to_xyyaw,
                                    default_topic="robot_pose"),
    "pose_with_covariance": RobotPoseSource(
        "pose_with_covariance", "geometry_msgs", "geometry_msgs.msg",
        "PoseWithCovarianceStamped", pose_with_covariance_to_xyyaw, default_topic="amcl_pose"),
    "odometry": RobotPoseSource("odometry", "nav_msgs", "nav_msgs.msg", "Odometry",
                                odometry_to_xyyaw, default_topic="odom"),
    "tf": RobotPoseSource("tf", "tf2_ros", "", "", None, needs_tf=True),
}


def robot_pose_source(name: str) -> RobotPoseSource:
    """The `RobotPoseSource` of a ``robot_pose_source`` value; `ValueError` lists the choices."""
    return _choose(ROBOT_POSE_SOURCES, name, "robot_pose_source")


def robot_pose_from_tf(transformer: FrameTransformer, robot_base_frame: str,
                       stamp_ns: int = 0) -> tuple[Stamped[tuple[float, float, float]],
                                                   LookupResult]:
    """The robot pose as ``T_global_base`` (Nav2's way), at `stamp_ns` (0 = the latest).

    Returns:
        ((x, y, yaw) in ``transformer.target`` stamped with the transform's own
        stamp (0 for a static one); the lookup).

    Raises:
        FrameError: no such transform (both frames named).
    """
    res = transformer.lookup(robot_base_frame, stamp_ns)
    t = res.transform
    return Stamped((t.x, t.y, t.yaw), transformer.target, t.stamp_ns), res
