"""Tracker messages and robot pose sources -> plain data (sngnn_ros.msg_adapters).

people_msgs, hri_msgs and vision_msgs are not on PyPI: their messages are the
stand-ins of test/standins.py (exactly the real fields). PoseWithCovarianceStamped,
Odometry and PoseArray are installed: real messages.
"""

from __future__ import annotations

import math

import pytest
import standins
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseArray,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
)
from nav_msgs.msg import Odometry
from sngnn_ros.msg_adapters import AdapterError, yaw_to_quaternion
from sngnn_ros.msg_adapters.detection3d import detections_to_observations
from sngnn_ros.msg_adapters.hri import (
    group_to_members,
    ids_list_to_ids,
    person_frame,
    person_observations,
)
from sngnn_ros.msg_adapters.people import people_to_observations
from sngnn_ros.msg_adapters.registry import (
    GROUPS_TYPE,
    OBJECT_TYPES,
    PEOPLE_TYPES,
    ROBOT_POSE_SOURCES,
    AdapterOptions,
    MessagePackageMissing,
    objects_input,
    observations_in_frame,
    people_input,
    robot_pose_from_tf,
    robot_pose_source,
)
from sngnn_ros.msg_adapters.robot_pose import odometry_to_xyyaw, pose_with_covariance_to_xyyaw
from std_msgs.msg import Header

from sngnn_ros.estimator.frames import (
    FrameError,
    FrameTransformer,
    InMemoryTransformSource,
    Transform2D,
)
from sngnn_ros.estimator.tracks import Groups, Observation, Tracker, TrackerConfig

S = 1_000_000_000


def _header(frame: str = "map", sec: int = 3) -> Header:
    return Header(frame_id=frame, stamp=Time(sec=sec, nanosec=0))


def _pose(x: float, y: float, yaw: float = 0.0) -> Pose:
    return Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw_to_quaternion(yaw))


# ------------------------------------------------------------------ robot pose (real messages)


def test_pose_with_covariance_stamped() -> None:
    msg = PoseWithCovarianceStamped(header=_header("/map"),
                                    pose=PoseWithCovariance(pose=_pose(1.0, 2.0, 0.5)))
    out = pose_with_covariance_to_xyyaw(msg)
    assert out.frame_id == "map" and out.stamp_ns == 3 * S
    assert out.value == pytest.approx((1.0, 2.0, 0.5))


def test_odometry_pose_is_in_the_header_frame() -> None:
    msg = Odometry(header=_header("odom"), child_frame_id="base_link")
    msg.pose.pose = _pose(-1.0, 0.5, -2.0)
    msg.twist.twist.linear.x = 9.0  # ignored
    out = odometry_to_xyyaw(msg)
    assert out.frame_id == "odom" and out.value == pytest.approx((-1.0, 0.5, -2.0))


@pytest.mark.parametrize("make", [
    lambda: PoseWithCovarianceStamped(header=_header(""),
                                      pose=PoseWithCovariance(pose=_pose(0, 0))),
    lambda: PoseWithCovarianceStamped(header=_header(), pose=PoseWithCovariance(
        pose=Pose(orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)))),
])
def test_bad_robot_poses_are_rejected(make) -> None:
    with pytest.raises(AdapterError):
        pose_with_covariance_to_xyyaw(make())


def test_odometry_nan_is_rejected() -> None:
    msg = Odometry(header=_header("odom"))
    msg.pose.pose.position.x = math.nan
    with pytest.raises(AdapterError, match="NaN"):
        odometry_to_xyyaw(msg)


def test_robot_pose_sources_registry() -> None:
    assert set(ROBOT_POSE_SOURCES) == {"pose_stamped", "pose_with_covariance", "odometry", "tf"}
    assert robot_pose_source("pose_stamped").message_type() is PoseStamped
    assert robot_pose_source("pose_with_covariance").message_type() is PoseWithCovarianceStamped
    assert robot_pose_source("pose_with_covariance").default_topic == "amcl_pose"
    assert robot_pose_source("odometry").message_type() is Odometry
    tf = robot_pose_source("tf")
    assert tf.needs_tf and tf.message_type() is None and tf.adapt is None
    with pytest.raises(ValueError, match="robot_pose_source must be one of"):
        robot_pose_source("gps")


def test_robot_pose_from_tf_and_from_a_message_in_another_frame() -> None:
    src = InMemoryTransformSource()
    src.set_transform("map", "odom", Transform2D(10.0, 0.0, math.pi / 2), static=True)
    src.set_transform("odom", "base_link", Transform2D(1.0, 0.0, 0.0), stamp_ns=3 * S)
    tr = FrameTransformer(src, "map", 0.3)
    pose, res = robot_pose_from_tf(tr, "base_link")
    assert pose.frame_id == "map" and pose.stamp_ns == 3 * S and not res.fell_back
    assert pose.value == pytest.approx((10.0, 1.0, math.pi / 2))
    # the same robot from Odometry in 'odom', transformed like any input
    odom = Odometry(header=_header("odom"), child_frame_id="base_link")
    odom.pose.pose = _pose(1.0, 0.0)
    st = ROBOT_POSE_SOURCES["odometry"].adapt(odom)
    moved, _ = tr.pose(st.frame_id, st.stamp_ns, *st.value)
    assert moved == pytest.approx(pose.value)
    with pytest.raises(FrameError, match="'base_footprint'"):
        robot_pose_from_tf(tr, "base_footprint")


# ------------------------------------------------------------------ people_msgs (stand-in)


def _people(frame: str = "map") -> standins.People:
    return standins.People(header=_header(frame), people=[
        standins.Person(name="alice", position=Point(x=1.0, y=2.0, z=0.7),
                        velocity=Point(x=0.5, y=0.0, z=0.0), reliability=0.9,
                        tagnames=["group"], tags=["1"]),
        standins.Person(name="", position=Point(x=-1.0, y=0.0, z=0.0), reliability=0.2),
    ])


def test_people_msgs_to_observations() -> None:
    out = people_to_observations(_people("/map"))
    assert out.frame_id == "map" and out.stamp_ns == 3 * S
    assert out.value == (Observation("alice", 1.0, 2.0, None, 0.5, 0.0),
                         Observation("", -1.0, 0.0, None, 0.0, 0.0))


def test_people_msgs_yaw_from_z_and_reliability() -> None:
    out = people_to_observations(_people(), yaw_from_z=True, min_reliability=0.5)
    assert [o.key for o in out.value] == ["alice"]
    assert out.value[0].yaw == pytest.approx(0.7)


def test_people_msgs_bad_messages() -> None:
    msg = _people()
    msg.people[1].velocity.y = math.inf
    with pytest.raises(AdapterError, match=r"people\[1\]"):
        people_to_observations(msg)
    msg = _people()
    msg.people[1].name = "alice"
    with pytest.raises(AdapterError, match="twice"):
        people_to_observations(msg)
    with pytest.raises(AdapterError, match="frame_id is empty"):
        people_to_observations(_people(""))


# ------------------------------------------------------------------ hri_msgs (stand-in)


def test_ids_list_and_group() -> None:
    ids = ids_list_to_ids(standins.IdsList(header=_header(""), ids=["a1", " b2", "a1"]))
    assert ids.value == ("a1", "b2") and ids.stamp_ns == 3 * S
    with pytest.raises(AdapterError, match="empty id"):
        ids_list_to_ids(standins.IdsList(ids=["a", ""]))
    g = group_to_members(standins.Group(header=_header(), group_id="g1", members=["a1", "b2"]))
    assert g.value == ("g1", ("a1", "b2"))
    with pytest.raises(AdapterError, match="group_id is empty"):
        group_to_members(standins.Group(group_id=" "))


def test_person_poses_come_from_their_tf_frames() -> None:
    src = InMemoryTransformSource()
    src.set_transform("map", "camera", Transform2D(1.0, 0.0, math.pi / 2), static=True)
    src.set_transform("camera", person_frame("a1"), Transform2D(2.0, 0.0, 0.0), stamp_ns=3 * S)
    tr = FrameTransformer(src, "map", 0.3)
    obs, errors = person_observations(("a1", "ghost"), tr, 3 * S)
    assert obs.frame_id == "map" and len(obs.value) == 1
    o = obs.value[0]
    assert (o.key, o.x, o.y, o.yaw) == pytest.approx(("a1", 1.0, 2.0, math.pi / 2))
    assert len(errors) == 1 and errors[0].source == "person_ghost"
    assert tr.counts()["errors"] == 1


def test_groups_become_interaction_pairs_and_expire() -> None:
    groups = Groups(timeout_s=1.0)
    groups.update("g1", ["a", "b", "c"], 1 * S)
    groups.update("g2", ["c", "a"], 1 * S)
    pairs = groups.pairs(("b", "", "a", "x"), int(1.5 * S))  # c is not in the scene
    assert pairs == ((2, 0), (0, 2))  # members' order: a, then b
    groups.update("g1", [], 2 * S)  # emptied: gone
    assert groups.pairs(("b", "a", "c"), 2 * S) == ((2, 1), (1, 2))
    assert groups.pairs(("b", "a", "c"), 5 * S) == ()  # expired


# ------------------------------------------------------------------ vision_msgs (stand-in)


def _det(det_id: str, x: float, y: float, hyps: list[tuple[str, float]],
         yaw: float = 0.0) -> standins.Detection3D:
    return standins.Detection3D(
        header=_header(), id=det_id,
        results=[standins.ObjectHypothesisWithPose(
            hypothesis=standins.ObjectHypothesis(class_id=c, score=s),
            pose=PoseWithCovariance(pose=_pose(99.0, 99.0))) for c, s in hyps],
        bbox=standins.BoundingBox3D(center=_pose(x, y, yaw)))


def _detections() -> standins.Detection3DArray:
    return standins.Detection3DArray(header=_header("camera"), detections=[
        _det("7", 1.0, 2.0, [("person", 0.9)], yaw=1.0),
        _det("8", 3.0, 0.0, [("chair", 0.8), ("person", 0.3)]),
        _det("", 5.0, 5.0, [("table", 0.95)], yaw=0.5),
    ])


def test_detections_class_filter_and_score_threshold() -> None:
    out = detections_to_observations(_detections(), ["person"], 0.5)
    assert out.frame_id == "camera" and out.value == (Observation("7", 1.0, 2.0),)
    low = detections_to_observations(_detections(), ["person"], 0.2)
    assert [o.key for o in low.value] == ["7", "8"]  # any hypothesis may qualify
    objs = detections_to_observations(_detections(), ["chair", "table"], 0.5, yaw_from_box=True)
    assert [(o.key, o.x) for o in objs.value] == [("8", 3.0), ("", 5.0)]
    assert objs.value[1].yaw == pytest.approx(0.5)
    assert len(detections_to_observations(_detections()).value) == 3  # no filter


def test_detections_bad_messages() -> None:
    msg = _detections()
    msg.detections[0].bbox.center.position.x = math.nan
    with pytest.raises(AdapterError, match=r"detections\[0\]"):
        detections_to_observations(msg, ["person"])
    msg = _detections()
    msg.detections[1].id = "7"
    with pytest.raises(AdapterError, match="twice"):
        detections_to_observations(msg, ["person"], 0.2)


# ------------------------------------------------------------------ the registry


def test_registry_choices() -> None:
    assert set(PEOPLE_TYPES) == {"pose_array", "people_msgs", "hri", "detection3d"}
    assert set(OBJECT_TYPES) == {"pose_array", "detection3d"}
    assert people_input("hri").needs_tf and people_input("hri").complete
    assert people_input("detection3d").velocity_from_positions
    assert people_input("pose_array").message_type() is PoseArray
    with pytest.raises(ValueError, match="objects_type must be one of"):
        objects_input("people_msgs")
    with pytest.raises(ValueError, match="people_type must be one of"):
        people_input("spencer")


@pytest.mark.parametrize("name, package, hint", [
    ("people_msgs", "people_msgs", "build it from source"),
    ("hri", "hri_msgs", "ros-jazzy-hri-msgs"),
    ("detection3d", "vision_msgs", "ros-jazzy-vision-msgs"),
])
def test_a_missing_package_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, name: str,
                                            package: str, hint: str) -> None:
    standins.hide_module(monkeypatch, package)
    with pytest.raises(MessagePackageMissing) as exc:
        people_input(name).message_type("people_type 'x'")
    assert f"'{package}'" in str(exc.value) and hint in str(exc.value)
    assert "people_type 'x'" in str(exc.value)


def test_present_packages_are_imported_lazily(monkeypatch: pytest.MonkeyPatch) -> None:
    standins.install_people_msgs(monkeypatch)
    standins.install_hri_msgs(monkeypatch)
    standins.install_vision_msgs(monkeypatch)
    assert people_input("people_msgs").message_type() is standins.People
    assert people_input("hri").message_type() is standins.IdsList
    assert GROUPS_TYPE.message_type() is standins.Group
    assert people_input("detection3d").message_type() is standins.Detection3DArray


def _odom_tree() -> FrameTransformer:
    src = InMemoryTransformSource()
    src.set_transform("map", "odom", Transform2D(10.0, 0.0, math.pi / 2), stamp_ns=3 * S)
    return FrameTransformer(src, "map", 0.3)


def test_people_msgs_into_the_global_frame_velocity_rotated_not_translated() -> None:
    obs, res, errors = observations_in_frame(people_input("people_msgs"), _people("odom"),
                                             AdapterOptions(), _odom_tree())
    assert obs.frame_id == "map" and obs.stamp_ns == 3 * S and not errors and not res.fell_back
    alice = obs.value[0]
    assert (alice.x, alice.y) == pytest.approx((8.0, 1.0))
    assert (alice.vx, alice.vy) == pytest.approx((0.0, 0.5), abs=1e-12)


def test_pose_array_people_keep_their_yaw_rotated() -> None:
    msg = PoseArray(header=_header("odom"), poses=[_pose(1.0, 0.0, 0.25)])
    obs, _, _ = observations_in_frame(people_input("pose_array"), msg, AdapterOptions(),
                                      _odom_tree())
    o = obs.value[0]
    assert (o.key, o.x, o.y, o.yaw) == pytest.approx(("", 10.0, 1.0, math.pi / 2 + 0.25))


def test_a_frame_without_transform_rejects_the_message() -> None:
    with pytest.raises(FrameError) as exc:
        observations_in_frame(people_input("people_msgs"), _people("laser"), AdapterOptions(),
                              _odom_tree())
    assert (exc.value.target, exc.value.source) == ("map", "laser")


def test_hri_people_through_the_registry() -> None:
    src = InMemoryTransformSource()
    src.set_transform("map", "person_a1", Transform2D(1.0, 1.0, 0.3), stamp_ns=3 * S)
    tr = FrameTransformer(src, "map", 0.3)
    msg = standins.IdsList(header=_header(""), ids=["a1", "b2"])
    obs, res, errors = observations_in_frame(people_input("hri"), msg, AdapterOptions(), tr)
    assert res is None and [e.source for e in errors] == ["person_b2"]
    assert [(o.key, o.yaw) for o in obs.value] == [("a1", pytest.approx(0.3))]


def test_detection3d_people_get_a_heading_from_their_motion() -> None:
    """End to end: detections in a rotated camera frame -> tracker -> heading of the motion."""
    src = InMemoryTransformSource()
    src.set_transform("map", "camera", Transform2D(0.0, 0.0, math.pi / 2), static=True)
    tr = FrameTransformer(src, "map", 0.3)
    kind = people_input("detection3d")
    tracker = Tracker(TrackerConfig(velocity_from_positions=kind.velocity_from_positions,
                                    velocity_smoothing=0.0, default_heading="zero"))
    for sec, x in ((1, 1.0), (2, 1.5)):  # moving along the camera's +x = the map's +y
        msg = standins.Detection3DArray(header=_header("camera", sec),
                                        detections=[_det("7", x, 0.0, [("person", 0.9)])])
        obs, _, _ = observations_in_frame(kind, msg, AdapterOptions(classes=("person",)), tr)
        tracker.update(obs.value, obs.stamp_ns, complete=kind.complete)
    (person,) = tracker.entities(2 * S)
    assert (person.x, person.y) == pytest.approx((0.0, 1.5))
    assert person.yaw == pytest.approx(math.pi / 2)
