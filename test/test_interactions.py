"""The geometric interaction rule (sngnn_ros.interactions), no ROS."""

from __future__ import annotations

import math

import pytest

from sngnn_ros.interactions import faces, infer_interactions
from sngnn_ros.scene import Entity, Interaction, Scene


def pair(d: float, yaw_a: float = 0.0, yaw_b: float = math.pi) -> tuple[Entity, Entity]:
    """Human 1 at the origin, human 2 at (d, 0); by default face to face."""
    return Entity(1, 0.0, 0.0, yaw_a), Entity(2, d, 0.0, yaw_b)


def test_face_to_face_and_close_interact_both_ways() -> None:
    a, b = pair(1.0)
    assert infer_interactions([a, b]) == (Interaction(1, 2), Interaction(2, 1))


def test_too_far_apart_do_not_interact() -> None:
    assert infer_interactions(list(pair(1.7))) == ()
    assert infer_interactions(list(pair(1.7)), hh_distance=2.0) != ()


@pytest.mark.parametrize("yaw_a, yaw_b", [
    (math.pi, math.pi),  # a turns its back on b
    (0.0, 0.0),  # b turns its back on a
    (math.radians(60), math.pi),  # a looks 60 deg away: outside the 45 deg cone
])
def test_each_must_face_the_other(yaw_a: float, yaw_b: float) -> None:
    assert infer_interactions(list(pair(1.0, yaw_a, yaw_b))) == ()


def test_facing_cone_edges_and_wrap_around() -> None:
    a, b = pair(1.0, math.radians(44), math.pi - math.radians(44))
    assert len(infer_interactions([a, b])) == 2
    # yaw given as -pi + eps instead of pi - eps: same direction
    a, b = pair(1.0, 0.0, -math.pi + 0.1)
    assert len(infer_interactions([a, b])) == 2
    assert infer_interactions([a, b], facing_angle=0.05) == ()


def test_human_object_needs_distance_and_the_human_facing_it() -> None:
    h = Entity(1, 0.0, 0.0, math.pi / 2)  # faces +y
    tv = Entity(5, 0.0, 1.0, 0.0)  # object orientation is irrelevant
    assert infer_interactions([h], [tv]) == (Interaction(1, 5),)
    assert infer_interactions([h], [Entity(5, 0.0, 1.3, 0.0)]) == ()  # > 1.2 m
    assert infer_interactions([h], [Entity(5, 0.0, -1.0, 0.0)]) == ()  # behind
    assert infer_interactions([h], [tv], ho_distance=0.0) == ()  # disabled


def test_group_of_three_and_mixed_order() -> None:
    # three people on a circle, all facing its centre: every pair interacts
    ppl = [Entity(10 + k, 0.6 * math.cos(t), 0.6 * math.sin(t), t + math.pi)
           for k, t in enumerate((0.0, 2 * math.pi / 3, 4 * math.pi / 3))]
    table = Entity(20, 0.0, 0.0, 0.0)
    out = infer_interactions(ppl, [table], facing_angle=math.radians(70))
    hh = {frozenset((i.a, i.b)) for i in out if i.b < 20}
    assert hh == {frozenset((10, 11)), frozenset((10, 12)), frozenset((11, 12))}
    assert [i for i in out if i.b == 20] == [Interaction(p.id, 20) for p in ppl]
    # the result makes a valid scene, and unique_interactions keeps one per pair
    room = [(-3, -3), (3, -3), (3, 3), (-3, 3)]
    sc = Scene(tuple(ppl), (table,), out, room).validate()
    assert len(sc.unique_interactions()) == 6


def test_non_finite_entities_are_ignored() -> None:
    a, b = pair(1.0)
    bad = Entity(3, math.nan, 0.0, 0.0)
    assert infer_interactions([a, bad, b]) == (Interaction(1, 2), Interaction(2, 1))


@pytest.mark.parametrize("kwargs", [
    {"hh_distance": -1.0}, {"ho_distance": math.inf}, {"facing_angle": -0.1},
    {"facing_angle": 4.0}, {"hh_distance": math.nan},
])
def test_bad_thresholds_raise(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        infer_interactions(list(pair(1.0)), **kwargs)


def test_faces_same_spot() -> None:
    assert faces(Entity(1, 0, 0, 0), Entity(2, 0, 0, 1), 0.1)
