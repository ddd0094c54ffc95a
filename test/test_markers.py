"""msg_adapters.markers (real visualization_msgs messages) and config/sngnn.rviz."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from sngnn_ros.msg_adapters import quaternion_to_yaw, stamp_to_ns
from sngnn_ros.msg_adapters.markers import (
    GIVEN_COLOUR,
    INFERRED_COLOUR,
    NAMESPACES,
    scene_markers,
)
from visualization_msgs.msg import Marker, MarkerArray

from sngnn_ros.core.scene import Entity, Interaction, Scene

REPO = Path(__file__).resolve().parents[1]
ROOM = np.array([[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]])


def _scene(n_people: int = 2) -> Scene:
    """People along y = 1; the second one walks (0.6, 0.8) m/s."""
    people = tuple(Entity(1 + k, float(k), 1.0, 0.3 * k, *((0.6, 0.8) if k == 1 else (0, 0)))
                   for k in range(n_people))
    objects = (Entity(1 + n_people, 2.0, -1.0, 0.0),)
    inter = (Interaction(1, 2), Interaction(2, 1), Interaction(2, 1 + n_people))
    return Scene(people, objects, inter if n_people >= 2 else (), ROOM)


def _by_ns(arr: MarkerArray) -> dict[str, list[Marker]]:
    out: dict[str, list[Marker]] = {}
    for m in arr.markers[1:]:
        out.setdefault(m.ns, []).append(m)
    return out


def test_deleteall_first_then_every_namespace() -> None:
    arr = scene_markers(_scene(), "map", 5_000_000_123, interactions_given=False,
                        robot=(0.0, 0.0, 1.0), labels=["alice", "bob"])
    assert isinstance(arr, MarkerArray)
    assert arr.markers[0].action == Marker.DELETEALL
    assert all(m.action == Marker.ADD for m in arr.markers[1:])
    assert all(m.header.frame_id == "map" and stamp_to_ns(m.header.stamp) == 5_000_000_123
               for m in arr.markers)
    ns = _by_ns(arr)
    assert set(ns) == set(NAMESPACES)
    # ids are unique within each namespace
    for markers in ns.values():
        assert len({m.id for m in markers}) == len(markers)
    assert [m.id for m in ns["people"]] == [0, 1] and [m.text for m in ns["people_labels"]] == [
        "alice", "bob"]


def test_people_headings_objects_room_and_robot_geometry() -> None:
    ns = _by_ns(scene_markers(_scene(), "map", 0, interactions_given=True,
                              robot=(0.5, -0.5, -1.0)))
    arrows = ns["people_heading"]
    assert all(m.type == Marker.ARROW for m in arrows)
    assert [quaternion_to_yaw(m.pose.orientation) for m in arrows] == pytest.approx([0.0, 0.3])
    assert (arrows[1].pose.position.x, arrows[1].pose.position.y) == (1.0, 1.0)
    assert ns["people"][0].type == Marker.CYLINDER and ns["objects"][0].type == Marker.CUBE
    room = ns["room"][0]
    assert room.type == Marker.LINE_STRIP and len(room.points) == 5  # closed
    assert (room.points[0].x, room.points[0].y) == (room.points[-1].x, room.points[-1].y)
    robot = ns["robot"][0]
    assert quaternion_to_yaw(robot.pose.orientation) == pytest.approx(-1.0)


def _rgba(m: Marker) -> tuple[float, ...]:
    return tuple(pytest.approx(v, abs=1e-6) for v in (m.color.r, m.color.g, m.color.b,
                                                       m.color.a))


def test_interactions_given_and_inferred_differ_in_colour() -> None:
    given = _by_ns(scene_markers(_scene(), "map", 0, interactions_given=True))["interactions"]
    inferred = _by_ns(scene_markers(_scene(), "map", 0, interactions_given=False))["interactions"]
    assert _rgba(given[0]) == GIVEN_COLOUR and _rgba(inferred[0]) == INFERRED_COLOUR
    assert GIVEN_COLOUR != INFERRED_COLOUR
    line = given[0]
    assert line.type == Marker.LINE_LIST
    # the conversation (listed both ways) once, and the person-object link: 2 segments
    ends = [(p.x, p.y) for p in line.points]
    assert ends == [(0.0, 1.0), (1.0, 1.0), (1.0, 1.0), (2.0, -1.0)]


def test_velocity_arrows_only_for_people_who_move() -> None:
    ns = _by_ns(scene_markers(_scene(), "map", 0, interactions_given=False))
    (arrow,) = ns["people_velocity"]
    assert arrow.id == 1 and arrow.type == Marker.ARROW  # the second person's id
    assert (arrow.pose.position.x, arrow.pose.position.y) == (1.0, 1.0)
    assert quaternion_to_yaw(arrow.pose.orientation) == pytest.approx(np.arctan2(0.8, 0.6))
    assert arrow.scale.x == pytest.approx(1.0)  # 1 m/s: one second of walking


def test_fewer_people_fewer_markers_no_empty_line_list() -> None:
    ns = _by_ns(scene_markers(_scene(1), "odom", 0, interactions_given=False))
    assert "interactions" not in ns and "robot" not in ns and "people_labels" not in ns
    assert "people_velocity" not in ns
    assert len(ns["people"]) == 1


def test_rviz_config_shows_the_costmap_and_the_markers() -> None:
    cfg = yaml.safe_load((REPO / "config" / "sngnn.rviz").read_text())
    vm = cfg["Visualization Manager"]
    displays = {d["Class"]: d for d in vm["Displays"]}
    cmap = displays["rviz_default_plugins/Map"]
    assert cmap["Topic"]["Value"] == "/social_costmap"
    assert cmap["Topic"]["Durability Policy"] == "Transient Local"
    assert cmap["Color Scheme"] == "costmap"
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == "/social_markers"
    assert set(markers["Namespaces"]) == set(NAMESPACES)
    assert vm["Global Options"]["Fixed Frame"] == "map"  # the demo's frame (scene_player)
