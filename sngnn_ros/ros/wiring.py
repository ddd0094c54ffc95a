"""The robot-side inputs of the estimator: configured message types, frames, trackers.

`RobotInputs` turns the parameters ``people_type``, ``objects_type``,
``robot_pose_source``, ``global_frame`` (and the adapter options) into the
per-message functions the node subscribes with (`InputSubscriptions.add`):
each adapts one message (`sngnn_ros.msg_adapters.registry`), moves it into
``global_frame`` at its stamp (`sngnn_ros.estimator.frames.FrameTransformer`, the
fall-back rule of `safe_lookup`), and, for trackers (people_msgs, hri,
detection3d), merges it into a `sngnn_ros.estimator.tracks.Tracker` and returns the
current tracks. Work per message is proportional to the message (and the
tracks it updates), never to the map.

Without a target frame (``global_frame`` and ``frame_id`` both ''), there is
no transformer: inputs keep their own frame and `SceneInputs` enforces that
they agree (the single-frame behaviour). With a target frame but no tf2,
inputs in another frame are rejected with reason ``frame_unavailable``.
Positions [m], angles [rad], stamps [ns] on the node's ROS clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sngnn_ros.msg_adapters import Stamped, polygon_to_room, pose_array_to_entities
from sngnn_ros.msg_adapters.hri import person_id_of_frame
from sngnn_ros.msg_adapters.registry import (
    GROUPS_TYPE,
    AdapterOptions,
    InputType,
    RobotPoseSource,
    objects_input,
    observations_in_frame,
    people_input,
    robot_pose_from_tf,
    robot_pose_source,
)

from ..core.scene import Entity
from ..estimator.frames import FrameError, FrameTransformer, normalize_frame
from ..estimator.node_config import EstimatorConfig
from ..estimator.pipeline import (
    INTERACTIONS,
    OBJECTS,
    ROBOT,
    ROOM,
    InteractionRef,
    SceneInputs,
    check_stamp,
)
from ..estimator.tracks import Groups, Tracker, TrackerConfig

__all__ = ["RobotInputs", "split_classes"]

#: topic per objects type (people use `InputType.default_topic`)
OBJECT_TOPICS = {"pose_array": "objects", "detection3d": "object_detections"}


def split_classes(text: str) -> tuple[str, ...]:
    """'person, chair' -> ('person', 'chair'); '' -> () (every class)."""
    return tuple(c.strip() for c in text.split(",") if c.strip())


class RobotInputs:
    """The message types, topics and per-message functions of one configuration.

    Args:
        config: the node's configuration when it was configured (types, frames
            and timeouts are read-only parameters).
        transformer: into the target frame, or None (no target frame).
        inputs: where the people/objects/interactions go.
        now_ns: the node's ROS clock [ns].
        current: returns the current configuration (adapter options may change).
        import_types: import the message classes now (the node subscribes with them);
            False leaves ``*_msg`` None: `sngnn bag` reads its messages without ROS and
            takes the type names from ``*_kind`` (``ros_type``).

    Raises:
        MessagePackageMissing: a configured type's package cannot be imported.
    """

    def __init__(self, config: EstimatorConfig, transformer: FrameTransformer | None,
                 inputs: SceneInputs, now_ns: Callable[[], int],
                 current: Callable[[], EstimatorConfig], import_types: bool = True) -> None:
        self.transformer = transformer
        self._inputs = inputs
        self._now_ns = now_ns
        self._config = current
        self.people_kind: InputType = people_input(config.people_type)
        self.objects_kind: InputType = objects_input(config.objects_type)
        self.robot_kind: RobotPoseSource = robot_pose_source(config.robot_pose_source)
        self.hri = config.people_type == "hri"  # ROS4HRI groups are read too
        self.people_msg = self.objects_msg = self.robot_msg = self.groups_msg = None
        if import_types:
            self.people_msg = self.people_kind.message_type("people_type "
                                                            f"'{config.people_type}'")
            self.objects_msg = self.objects_kind.message_type("objects_type "
                                                              f"'{config.objects_type}'")
            self.robot_msg = self.robot_kind.message_type()
            self.groups_msg = GROUPS_TYPE.message_type("people_type 'hri' (groups)") \
                if self.hri else None
        self.people_topic = self.people_kind.default_topic
        self.objects_topic = OBJECT_TOPICS[config.objects_type]
        self.robot_topic = self.robot_kind.default_topic
        self.groups_topic = GROUPS_TYPE.default_topic
        self.robot_base_frame = config.robot_base_frame

        def tracker(kind: InputType) -> Tracker | None:
            if kind.name == "pose_array":
                return None  # not tracked: each message replaces the last
            return Tracker(TrackerConfig(timeout_s=config.track_timeout_s,
                                         velocity_from_positions=kind.velocity_from_positions))

        self.people_tracker = tracker(self.people_kind)
        self.objects_tracker = tracker(self.objects_kind)
        self.groups = Groups(config.track_timeout_s) if self.hri else None
        self._groups_seen = False
        self._people_keys: tuple[str, ...] = ()
        self._shown: dict[str, tuple[tuple[str, ...], int]] = {}  # kind -> (keys, stamp)
        self.person_errors: Callable[[list[FrameError]], None] = lambda errors: None

    # ------------------------------------------------------------- frames
    @property
    def target(self) -> str:
        return self.transformer.target if self.transformer is not None else ""

    def _entities(self, ents: Stamped[tuple[Entity, ...]]) -> Stamped[tuple[Entity, ...]]:
        if self.transformer is None:
            return ents
        t = self.transformer.lookup(ents.frame_id, ents.stamp_ns).transform
        moved = tuple(replace(e, **dict(zip(("x", "y", "yaw"), t.apply_pose(e.x, e.y, e.yaw),
                                            strict=True))) for e in ents.value)
        return Stamped(moved, self.target, ents.stamp_ns)

    def room(self, msg: Any) -> Stamped[NDArray[np.float64]]:
        """A PolygonStamped -> the room polygon in the target frame."""
        room = polygon_to_room(msg, "room")
        if self.transformer is None:
            return room
        pts, _ = self.transformer.points(room.frame_id, room.stamp_ns, room.value)
        return Stamped(pts, self.target, room.stamp_ns)

    def robot(self, msg: Any) -> Stamped[tuple[float, float, float]]:
        """A robot pose message of the configured source -> (x, y, yaw) in the target frame."""
        assert self.robot_kind.adapt is not None
        pose = self.robot_kind.adapt(msg)
        if self.transformer is None:
            return Stamped(pose.value, normalize_frame(pose.frame_id), pose.stamp_ns)
        moved, _ = self.transformer.pose(pose.frame_id, pose.stamp_ns, *pose.value)
        return Stamped(moved, self.target, pose.stamp_ns)

    def robot_from_tf(self, _unused: Any = None) -> Stamped[tuple[float, float, float]]:
        """The latest ``global_frame -> robot_base_frame`` (robot_pose_source 'tf')."""
        if self.transformer is None:
            raise FrameError("", self.robot_base_frame, "invalid",
                             "robot_pose_source 'tf' needs global_frame")
        return robot_pose_from_tf(self.transformer, self.robot_base_frame)[0]

    def poses(self, frames: list[str], stamps: list[int],
              poses: NDArray[np.float64]) -> tuple[list[str], NDArray[np.float64]]:
        """Service request poses -> the target frame (one lookup per (frame, stamp)).

        Raises:
            FrameError: a pose's frame cannot be transformed (both frames named).
        """
        if self.transformer is None:
            return [normalize_frame(f) for f in frames], poses
        out = np.array(poses, dtype=np.float64, copy=True)
        groups: dict[tuple[str, int], list[int]] = {}
        for k, key in enumerate(zip(frames, stamps, strict=True)):
            groups.setdefault(key, []).append(k)
        for (frame, stamp), idx in groups.items():
            t = self.transformer.lookup(frame, stamp).transform
            for k in idx:
                out[k] = t.apply_pose(*out[k])
        return [self.target] * len(frames), out

    # ------------------------------------------------------- people, objects
    def _options(self, people: bool) -> AdapterOptions:
        cfg = self._config()
        if people:
            return AdapterOptions(split_classes(cfg.people_classes), cfg.detection_min_score,
                                  cfg.people_yaw_from_z, False, cfg.people_min_reliability)
        return AdapterOptions(split_classes(cfg.objects_classes), cfg.detection_min_score,
                              False, cfg.objects_yaw_from_box)

    def _tracked(self, what: str, kind: InputType, tracker: Tracker, msg: Any,
                 people: bool) -> Stamped[tuple[Entity, ...]]:
        if self.transformer is None:  # single frame: observations stay in the message's
            adapted = kind.adapt(msg, self._options(people))
            obs, errors = adapted, []
        else:
            obs, _, errors = observations_in_frame(kind, msg, self._options(people),
                                                   self.transformer)
        if errors:
            self.person_errors(errors)
        now = self._now_ns()
        stamp = obs.stamp_ns or now
        # before the tracker: a track stamped ahead of the clock would refuse every message
        # up to that stamp (a looping bag's previous pass, after the clock jumped back)
        check_stamp(what, stamp, now, self._config().max_input_age_s, past=people)
        # hri: a listed person whose frame is not there (yet) keeps its last pose
        listed = [i for i in map(person_id_of_frame, (e.source for e in errors)) if i]
        tracker.update(obs.value, stamp, complete=kind.complete, listed=listed)
        return self._show(what, tracker, normalize_frame(obs.frame_id), stamp, now)

    def _show(self, what: str, tracker: Tracker, frame: str, stamp_ns: int,
              now_ns: int) -> Stamped[tuple[Entity, ...]]:
        keys, ents = tracker.snapshot(now_ns, self._inputs.latest(ROBOT))
        self._shown[what] = (keys, stamp_ns)
        if what == "people":
            self._people_keys = keys
        return Stamped(ents, frame, stamp_ns)

    def people(self, msg: Any) -> Stamped[tuple[Entity, ...]]:
        """A people message of ``people_type`` -> the current people in the target frame."""
        if self.people_tracker is None:
            return self._entities(pose_array_to_entities(msg, "people"))
        out = self._tracked("people", self.people_kind, self.people_tracker, msg, True)
        self._put_groups()
        return out

    def objects(self, msg: Any) -> Stamped[tuple[Entity, ...]]:
        """An objects message of ``objects_type`` -> the current objects in the target frame."""
        if self.objects_tracker is None:
            return self._entities(pose_array_to_entities(msg, "objects"))
        return self._tracked("objects", self.objects_kind, self.objects_tracker, msg, False)

    def expired(self) -> list[tuple[str, Stamped[tuple[Entity, ...]]]]:
        """Tracked inputs whose set of tracks changed by timeouts alone (a 1 Hz check).

        Returns:
            (kind, current entities) for each tracked input to store again.
        """
        out = []
        now = self._now_ns()
        frame = self.target or (self._inputs.frame_id or "")
        for what, tracker in (("people", self.people_tracker), ("objects", self.objects_tracker)):
            if tracker is None or what not in self._shown:
                continue
            keys, stamp = self._shown[what]
            if tracker.snapshot(now)[0] != keys:
                out.append((what, self._show(what, tracker, frame, stamp, now)))
                if what == "people":
                    self._put_groups()
        return out

    # --------------------------------------------------------------- time
    def rewind(self) -> tuple[str, ...]:
        """The node's clock jumped back (a looping bag): forget everything of before the jump.

        Tracks (positions, velocities, assumed headings), groups and the
        transform history go; so does every stored input but the room and
        untracked objects (`SceneInputs.rewind`), which are often latched map
        data that no one sends again.

        Returns:
            the input kinds kept.
        """
        for tracker in (self.people_tracker, self.objects_tracker):
            if tracker is not None:
                tracker.clear()
        if self.groups is not None:
            self.groups.clear()
        self._groups_seen = False
        self._people_keys = ()
        self._shown.clear()
        if self.transformer is not None:
            self.transformer.rewind()
        keep = (ROOM,) if self.objects_tracker is not None else (ROOM, OBJECTS)
        self._inputs.rewind(self._now_ns(), keep)
        return keep

    # ------------------------------------------------------------- groups
    def group(self, msg: Any) -> Stamped[tuple[InteractionRef, ...]]:
        """An hri_msgs/Group -> every pair of its members among the people, as interactions."""
        assert self.groups is not None
        g = GROUPS_TYPE.adapt(msg, AdapterOptions())
        gid, members = g.value
        self.groups.update(gid, members, g.stamp_ns or self._now_ns())
        self._groups_seen = True
        return self._interactions()

    def _interactions(self) -> Stamped[tuple[InteractionRef, ...]]:
        assert self.groups is not None
        pairs = self.groups.pairs(self._people_keys, self._now_ns())
        return Stamped(tuple(InteractionRef(i, j, False) for i, j in pairs), "", 0)

    def _put_groups(self) -> None:
        """People changed: their indices did too; store the groups' interactions again."""
        if self.groups is not None and self._groups_seen:
            self._inputs.put(INTERACTIONS, self._interactions(), self._now_ns())
