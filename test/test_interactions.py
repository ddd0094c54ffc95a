"""The geometric interaction rule (sngnn_ros.core.interactions), no ROS."""

from __future__ import annotations

import contextlib
import io
import json
import math

import pytest

from sngnn_ros.core.interactions import (
    FACING_DEG,
    HH_DISTANCE,
    HO_DISTANCE,
    faces,
    infer_interactions,
    link_agreement,
    with_inferred_interactions,
)
from sngnn_ros.core.scene import Entity, Interaction, Scene


def pair(d: float, yaw_a: float = 0.0, yaw_b: float = math.pi) -> tuple[Entity, Entity]:
    """Human 1 at the origin, human 2 at (d, 0); by default face to face."""
    return Entity(1, 0.0, 0.0, yaw_a), Entity(2, d, 0.0, yaw_b)


def test_face_to_face_and_close_interact_both_ways() -> None:
    a, b = pair(1.0)
    assert infer_interactions([a, b]) == (Interaction(1, 2), Interaction(2, 1))


def test_too_far_apart_do_not_interact() -> None:
    assert infer_interactions(list(pair(HH_DISTANCE + 0.1))) == ()
    assert infer_interactions(list(pair(HH_DISTANCE + 0.1)), hh_distance=HH_DISTANCE + 0.5) != ()
    assert infer_interactions(list(pair(1.7)), hh_distance=1.6) == ()


@pytest.mark.parametrize("yaw_a, yaw_b", [
    (math.pi, math.pi),  # a turns its back on b
    (0.0, 0.0),  # b turns its back on a
    (math.radians(FACING_DEG + 15), math.pi),  # a looks past the cone's edge
])
def test_each_must_face_the_other(yaw_a: float, yaw_b: float) -> None:
    assert infer_interactions(list(pair(1.0, yaw_a, yaw_b))) == ()


def test_facing_cone_edges_and_wrap_around() -> None:
    inside = math.radians(FACING_DEG - 1)
    a, b = pair(1.0, inside, math.pi - inside)
    assert len(infer_interactions([a, b])) == 2
    # yaw given as -pi + eps instead of pi - eps: same direction
    a, b = pair(1.0, 0.0, -math.pi + 0.1)
    assert len(infer_interactions([a, b])) == 2
    assert infer_interactions([a, b], facing_angle=0.05) == ()


def test_human_object_needs_distance_and_the_human_facing_it() -> None:
    h = Entity(1, 0.0, 0.0, math.pi / 2)  # faces +y
    tv = Entity(5, 0.0, 1.0, 0.0)  # object orientation is irrelevant
    assert infer_interactions([h], [tv]) == (Interaction(1, 5),)
    assert infer_interactions([h], [Entity(5, 0.0, HO_DISTANCE + 0.1, 0.0)]) == ()  # too far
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


def test_link_agreement_counts_pairs_once() -> None:
    room = [(-5, -5), (5, -5), (5, 5), (-5, 5)]
    a, b = pair(1.0)
    c = Entity(3, 0.0, 3.0, 0.0)  # alone, facing away
    tv = Entity(7, -1.0, 0.0, 0.0)  # behind person 1: not inferred
    # given: the conversation in both directions and person 1 using the TV
    given = (Interaction(1, 2), Interaction(2, 1), Interaction(1, 7))
    sc = Scene((a, b, c), (tv,), given, room).validate()
    res = link_agreement([sc, sc])
    assert res == {"precision": 1.0, "recall": 0.5, "links": 4, "inferred": 2}
    assert with_inferred_interactions(sc).interactions == (Interaction(1, 2), Interaction(2, 1))
    assert math.isnan(link_agreement([Scene((c,), (), (), room)])["precision"])


def test_cli_interactions_on_the_fixture(fixture_path, capsys) -> None:
    from sngnn_ros.cli import main

    assert main(["interactions", "--data", str(fixture_path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert 0 <= res["precision"] <= 1 and 0 <= res["recall"] <= 1 and res["links"] > 0
    assert res["hh_distance"] == HH_DISTANCE and res["facing_deg"] == FACING_DEG
    # the links reach the model (which way 60 scenes tip is chance: the dev test below
    # checks that the given links help)
    assert res["mse_given_links"] != res["mse_no_links"]
    assert main(["interactions", "--data", str(fixture_path), "--model", "none", "--json",
                 "--hh-distance", "0", "--ho-distance", "0"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["inferred"] == 0 and "mse_inferred_links" not in res


@pytest.mark.dataset
def test_documented_rule_figures_are_measured(socnav_dir) -> None:
    """docs/node.md's row for the default rule is what `sngnn interactions` gives on dev."""
    from pathlib import Path

    from sngnn_ros.cli import main

    docs = Path(__file__).resolve().parent.parent / "docs" / "node.md"
    if not docs.is_file():
        pytest.skip("docs/node.md not beside the tests")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["interactions", "--data", str(socnav_dir / "socnav_dev.json"), "--json"]) == 0
    res = json.loads(out.getvalue().strip().splitlines()[-1])
    row = (f"| **{HH_DISTANCE:.1f} m / {HO_DISTANCE:.1f} m / {FACING_DEG:.0f}° (default)** | "
           f"{res['precision']:.3f} | {res['recall']:.3f} | **{res['mse_inferred_links']:.5f}** |")
    assert row in docs.read_text(), row
    # issue 23: the shipped model is trained for scenes without hand-made links: on the 556
    # dev scenes the hand-made links help most, the inferred ones a little, and no links at
    # all cost at most 0.001 more than the inferred ones (0.01686 / 0.01711 / 0.01717)
    assert res["mse_given_links"] < res["mse_inferred_links"] < res["mse_no_links"]
    assert res["mse_no_links"] < res["mse_inferred_links"] + 0.001


# the shipped model's scores of a scene whatever links a tracker gives (docs/model.md)
LINKS_RMS = 0.02  # rms over the fixture's scenes of (score with other links - hand-made)
LINKS_MAX = 0.08  # and its largest


def test_the_shipped_model_scores_a_scene_alike_with_any_links(shipped_model_path,
                                                                 fixture_scenes) -> None:
    """Issue 23: a tracker publishes no interactions, so the node infers them or has none;
    the shipped model scores such a scene close to its score with the hand-made links
    (the model before it: rms 0.024 / 0.036, worst 0.15; docs/model.md)."""
    import numpy as np

    from sngnn_ros.core.engine import ComplianceEstimator
    from sngnn_ros.offline.evaluate import predict_scenes, with_links

    est = ComplianceEstimator.load(shipped_model_path)
    given = predict_scenes(est, fixture_scenes)
    assert sum(bool(ls.scene.interactions) for ls in fixture_scenes) >= 30
    for links in ("inferred", "none"):
        d = predict_scenes(est, with_links(fixture_scenes, links)) - given
        assert float(np.sqrt(np.mean(d ** 2))) <= LINKS_RMS, links
        assert float(np.abs(d).max()) <= LINKS_MAX, links
