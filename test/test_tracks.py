"""estimator.tracks (heading rule, velocities, timeouts) and offline.orientation (no ROS)."""

from __future__ import annotations

import math

import pytest

from sngnn_ros.core.scene import Entity
from sngnn_ros.estimator.tracks import (
    DEFAULT_HEADING,
    HEADING_DEFAULTS,
    Observation,
    Tracker,
    TrackerConfig,
    default_heading,
)
from sngnn_ros.offline.evaluate import evaluate_scenes
from sngnn_ros.offline.orientation import orientation_study, with_headings

S = 1_000_000_000
ROBOT = (0.0, 0.0, 0.5)  # x, y, yaw


# ------------------------------------------------------------------ defaults


@pytest.mark.parametrize("policy, expected", [
    ("face_robot", math.pi),  # person at (2, 0) looks back at the origin
    ("face_away", 0.0),
    ("robot_heading", 0.5),
    ("against_robot", 0.5 - math.pi),
    ("zero", 0.0),
])
def test_default_headings(policy: str, expected: float) -> None:
    assert default_heading(policy, 2.0, 0.0, ROBOT) == pytest.approx(expected)


def test_face_nearest_looks_at_the_nearest_other_person_else_at_the_robot() -> None:
    others = [(2.0, 0.0), (2.0, 1.0), (9.0, 9.0)]
    assert default_heading("face_nearest", 2.0, 0.0, ROBOT, others) == pytest.approx(math.pi / 2)
    assert default_heading("face_nearest", 2.0, 0.0, ROBOT, [(2.0, 0.0)]) == pytest.approx(
        math.pi)


def test_without_a_robot_pose_robot_based_defaults_give_zero() -> None:
    for policy in ("face_robot", "face_away", "robot_heading", "against_robot"):
        assert default_heading(policy, 2.0, 1.0, None) == 0.0


def test_unknown_policy_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown heading default"):
        default_heading("north", 0.0, 0.0, ROBOT)
    with pytest.raises(ValueError):
        TrackerConfig(default_heading="north")


def test_the_default_is_one_of_the_candidates() -> None:
    assert DEFAULT_HEADING in HEADING_DEFAULTS
    assert TrackerConfig().default_heading == DEFAULT_HEADING


@pytest.mark.parametrize("kwargs", [{"timeout_s": 0.0}, {"speed_threshold": -1.0},
                                    {"velocity_smoothing": 1.0}, {"min_dt_s": math.nan}])
def test_bad_config_is_rejected(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        TrackerConfig(**kwargs)


# ------------------------------------------------------------------ heading rule


def _yaw(tracker: Tracker, now: int, robot=ROBOT) -> list[float]:
    return [e.yaw for e in tracker.entities(now, robot)]


def test_own_yaw_wins_then_velocity_then_last_known_then_default() -> None:
    t = Tracker(TrackerConfig(timeout_s=5.0, speed_threshold=0.2, default_heading="zero"))
    t.update([Observation("a", 1.0, 0.0, yaw=1.0, vx=0.0, vy=1.0)], 1 * S)
    assert _yaw(t, 1 * S) == pytest.approx([1.0])  # own yaw over velocity
    t.update([Observation("a", 1.0, 0.0, vx=0.0, vy=-1.0)], 2 * S)
    assert _yaw(t, 2 * S) == pytest.approx([-math.pi / 2])  # velocity heading
    t.update([Observation("a", 1.0, 0.0, vx=0.05, vy=0.0)], 3 * S)
    assert _yaw(t, 3 * S) == pytest.approx([-math.pi / 2])  # too slow: last known kept
    t.update([Observation("b", 3.0, 0.0)], 3 * S)
    assert _yaw(t, 3 * S) == pytest.approx([-math.pi / 2, 0.0])  # b: the default


def test_the_default_is_fixed_per_track_and_does_not_turn_with_the_robot() -> None:
    t = Tracker(TrackerConfig(timeout_s=5.0, default_heading="face_robot"))
    t.update([Observation("a", 2.0, 0.0)], 1 * S)
    assert _yaw(t, 1 * S, (0.0, 0.0, 0.0)) == pytest.approx([math.pi])
    assert _yaw(t, 1 * S, (2.0, 5.0, 0.0)) == pytest.approx([math.pi])  # robot moved: same
    t.update([Observation("a", 2.0, 0.0, yaw=0.3)], 2 * S)
    assert _yaw(t, 2 * S) == pytest.approx([0.3])


def test_velocity_from_successive_positions() -> None:
    t = Tracker(TrackerConfig(timeout_s=2.0, velocity_from_positions=True, velocity_smoothing=0.0,
                              default_heading="zero"))
    t.update([Observation("p", 0.0, 0.0)], 1 * S)
    assert _yaw(t, 1 * S) == [0.0]
    t.update([Observation("p", 0.0, 0.5)], 2 * S)  # 0.5 m/s along +y
    assert _yaw(t, 2 * S) == pytest.approx([math.pi / 2])
    t.update([Observation("p", 0.0, 0.5 + 1e-3)], 2 * S + S // 100)  # 10 ms later: ignored
    assert _yaw(t, 2 * S) == pytest.approx([math.pi / 2])
    t.update([Observation("p", -0.5, 0.5)], 3 * S)  # now along -x
    assert math.cos(_yaw(t, 3 * S)[0]) == pytest.approx(-1.0, abs=1e-4)


def test_velocity_is_not_estimated_unless_asked_nor_across_a_gap() -> None:
    t = Tracker(TrackerConfig(timeout_s=1.0, default_heading="zero"))
    t.update([Observation("p", 0.0, 0.0)], 1 * S)
    t.update([Observation("p", 0.0, 0.5)], 2 * S)
    assert _yaw(t, 2 * S) == [0.0]
    t2 = Tracker(TrackerConfig(timeout_s=1.0, velocity_from_positions=True,
                               default_heading="zero"))
    t2.update([Observation("p", 0.0, 0.0)], 1 * S)
    t2.update([Observation("p", 0.0, 3.0)], 3 * S)  # 2 s later: longer than the timeout
    assert _yaw(t2, 3 * S) == [0.0]


def test_smoothing_averages_estimates() -> None:
    t = Tracker(TrackerConfig(timeout_s=2.0, velocity_from_positions=True,
                              velocity_smoothing=0.5, speed_threshold=0.0,
                              default_heading="zero"))
    t.update([Observation("p", 0.0, 0.0)], 1 * S)
    t.update([Observation("p", 1.0, 0.0)], 2 * S)  # (1, 0)
    t.update([Observation("p", 1.0, 1.0)], 3 * S)  # raw (0, 1) -> averaged (0.5, 0.5)
    assert _yaw(t, 3 * S) == pytest.approx([math.pi / 4])


# ------------------------------------------------------------------ lifetime and ids


def test_tracks_time_out_and_keep_first_seen_order() -> None:
    t = Tracker(TrackerConfig(timeout_s=1.0))
    t.update([Observation("a", 1.0, 0.0, yaw=0.0), Observation("b", 2.0, 0.0, yaw=0.0)], 1 * S)
    t.update([Observation("b", 2.5, 0.0, yaw=0.0)], 2 * S)
    ents = t.entities(int(1.5 * S), first_id=3)
    assert [(e.id, e.x) for e in ents] == [(3, 1.0), (4, 2.5)]
    ents = t.entities(int(2.5 * S))  # a: last seen 1.5 s ago -> gone
    assert [(e.id, e.x) for e in ents] == [(0, 2.5)]
    assert t.entities(10 * S) == () and len(t) == 0


def test_a_complete_message_drops_missing_ids_at_once() -> None:
    t = Tracker(TrackerConfig(timeout_s=10.0))
    t.update([Observation("a", 1.0, 0.0, yaw=0.0), Observation("b", 2.0, 0.0, yaw=0.0)], 1 * S)
    t.update([Observation("b", 2.0, 0.0, yaw=0.0)], 2 * S, complete=True)
    assert [e.x for e in t.entities(2 * S)] == [2.0]


def test_a_listed_id_without_an_observation_keeps_its_last_pose_until_its_timeout() -> None:
    """ROS4HRI: an id in the IdsList whose person_<id> frame is not there yet (issue 25)."""
    t = Tracker(TrackerConfig(timeout_s=1.0))
    t.update([Observation("a", 1.0, 0.0, yaw=0.5), Observation("b", 2.0, 0.0, yaw=0.0)], 1 * S)
    t.update([Observation("b", 2.0, 0.0, yaw=0.0)], 1 * S + S // 2, complete=True,
             listed=["a"])
    assert t.snapshot(1 * S + S // 2) == (("a", "b"), (Entity(0, 1.0, 0.0, 0.5),
                                                       Entity(1, 2.0, 0.0, 0.0)))
    t.update([Observation("b", 2.0, 0.0, yaw=0.0)], 2 * S + S // 10, complete=True,
             listed=["a"])  # a's last pose is 1.1 s old: gone, as any track
    assert [e.x for e in t.entities(2 * S + S // 10)] == [2.0]


def test_untracked_observations_last_one_message() -> None:
    t = Tracker(TrackerConfig(timeout_s=1.0))
    t.update([Observation("", 1.0, 0.0, yaw=0.1), Observation("", 2.0, 0.0, yaw=0.2)], 1 * S)
    assert [e.yaw for e in t.entities(1 * S)] == pytest.approx([0.1, 0.2])
    t.update([Observation("", 5.0, 0.0, yaw=0.3)], 2 * S)
    assert [e.x for e in t.entities(2 * S)] == [5.0]
    assert t.entities(4 * S) == ()


def test_an_older_message_does_not_overwrite_a_newer_one() -> None:
    t = Tracker()
    t.update([Observation("a", 1.0, 0.0, yaw=0.0)], 2 * S)
    t.update([Observation("a", 9.0, 0.0, yaw=0.0)], 1 * S)
    assert [e.x for e in t.entities(2 * S)] == [1.0]


@pytest.mark.parametrize("obs, stamp, words", [
    ([Observation("a", 0.0, 0.0), Observation("a", 1.0, 0.0)], S, "twice"),
    ([Observation("a", math.nan, 0.0)], S, "NaN"),
    ([Observation("a", 0.0, 0.0, vx=math.inf, vy=0.0)], S, "NaN"),
    ([Observation("a", 0.0, 0.0)], 0, "stamp"),
])
def test_bad_updates_are_rejected(obs: list, stamp: int, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        Tracker().update(obs, stamp)


# ------------------------------------------------------------------ the orientation study


def test_with_headings_replaces_only_human_yaws(fixture_scenes) -> None:
    ls = next(s for s in fixture_scenes if s.scene.humans and s.scene.objects)
    out = with_headings(ls, "face_robot")
    for h0, h1 in zip(ls.scene.humans, out.scene.humans, strict=True):
        assert (h1.id, h1.x, h1.y) == (h0.id, h0.x, h0.y)
        assert h1.yaw == pytest.approx(math.atan2(-h0.y, -h0.x))
    assert out.scene.objects == ls.scene.objects and out.score == ls.score
    assert with_headings(ls, "true") is ls
    with pytest.raises(ValueError, match="rng"):
        with_headings(ls, "random")


def test_orientation_study_rows(fixture_scenes, shipped_model_path) -> None:
    from sngnn_ros.core.engine import ComplianceEstimator

    model = ComplianceEstimator.load(shipped_model_path)
    scenes = fixture_scenes[:20]
    rows = orientation_study(model, scenes, seeds=2, policies=("face_robot", "face_away"))
    assert [r["policy"] for r in rows] == ["true", "face_robot", "face_away", "random"]
    assert rows[0]["mse_given_links"] == pytest.approx(evaluate_scenes(model, scenes)["mse"])
    # a wrong orientation changes the score: the rows are not all the same number
    assert len({round(r["mse_given_links"], 9) for r in rows}) > 1
    assert rows[-1]["seeds"] == 2 and rows[-1]["mse_given_links_std"] >= 0.0


def test_cli_orientation_prints_the_table_and_json(tmp_path, fixture_path, capsys) -> None:
    import json

    from sngnn_ros.cli import main

    small = tmp_path / "small.json"
    small.write_text("".join(fixture_path.read_text().splitlines(keepends=True)[:12]))
    assert main(["orientation", "--data", str(small), "--seeds", "1", "--json"]) == 0
    out = capsys.readouterr().out
    result = json.loads(out.strip().splitlines()[-1])
    policies = [r["policy"] for r in result["rows"]]
    assert policies[0] == "true" and policies[-1] == "random" and DEFAULT_HEADING in policies
    assert "zero" not in policies  # same as robot_heading in SocNav1's robot frame
    assert "MSE inferred links" in out
    assert main(["orientation", "--data", str(tmp_path / "missing.json")]) == 2
