"""Walking people (issue 24): velocities in the scene, predicted person nodes, the estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.motion import Motion, movers, with_predictions
from sngnn_ros.core.scene import Entity, LabelledScene, Scene, SceneError, mirror

ROOM = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]


@pytest.fixture(scope="module")
def estimator(shipped_model_path) -> ComplianceEstimator:
    return ComplianceEstimator.load(shipped_model_path, workers=1)


def walker_scene(vx: float, vy: float = 0.0) -> Scene:
    """A person at the origin facing +x with velocity (vx, vy), another standing at (0, 3)."""
    return Scene((Entity(1, 0.0, 0.0, 0.0, vx, vy), Entity(2, 0.0, 3.0, -math.pi / 2)), (),
                 (), np.array(ROOM))


def grid_poses() -> np.ndarray:
    xs = np.linspace(-3.0, 3.0, 13)
    xx, yy = np.meshgrid(xs, xs)
    return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.7)])


def test_standing_or_off_is_the_same_scene_and_bit_identical(estimator):
    still = walker_scene(0.0)
    slow = walker_scene(0.1, 0.05)  # below min_speed
    walking = walker_scene(1.3)
    today = estimator.score(Scene(tuple(Entity(h.id, h.x, h.y, h.yaw) for h in still.humans),
                                  (), (), still.room), grid_poses())
    for scene, motion in ((still, Motion()), (slow, Motion()), (walking, Motion.off())):
        out = with_predictions(scene, motion)
        assert out is scene
        assert movers(scene, motion) == ()
        np.testing.assert_array_equal(estimator.score(out, grid_poses()), today)


def test_predicted_nodes_on_the_path():
    scene = walker_scene(1.0, 0.5)
    out = with_predictions(scene, Motion(horizon_s=1.2, steps=3, min_speed=0.2))
    assert out.humans[:2] == scene.humans
    extra = out.humans[2:]
    assert [e.id for e in extra] == [3, 4, 5]
    np.testing.assert_allclose([(e.x, e.y) for e in extra],
                               [(0.4, 0.2), (0.8, 0.4), (1.2, 0.6)], atol=1e-12)
    assert all(e.yaw == 0.0 and e.vx == 0.0 and e.vy == 0.0 for e in extra)
    assert out.interactions == scene.interactions and out.objects == scene.objects
    assert movers(scene, Motion()) == (0,)


def test_ids_stay_unique_with_objects():
    scene = Scene((Entity(1, 0.0, 0.0, 0.0, 1.0, 0.0),), (Entity(7, 2.0, 2.0, 0.0),), (),
                  np.array(ROOM))
    out = with_predictions(scene, Motion(steps=2)).validate()
    assert [e.id for e in out.humans] == [1, 8, 9]


def test_cost_goes_ahead_not_behind(estimator):
    """Ahead of a walker costs much more than without motion; behind, about the same."""
    ahead, behind = (1.5, 0.0), (-1.5, 0.0)
    yaws = 2 * math.pi * np.arange(8) / 8
    poses = np.array([(*p, y) for p in (ahead, behind) for y in yaws])
    walking = walker_scene(1.25)
    off = estimator.score(with_predictions(walking, Motion.off()), poses).reshape(2, 8).mean(1)
    on = estimator.score(with_predictions(walking, Motion()), poses).reshape(2, 8).mean(1)
    assert on[0] < off[0] - 0.2  # ahead: much more cost
    assert abs(on[1] - off[1]) < 0.1  # behind: about what it was


def test_motion_settings_checked():
    for bad in ({"horizon_s": -1.0}, {"horizon_s": math.nan}, {"steps": 0}, {"steps": 1.5},
                {"min_speed": -0.1}):
        with pytest.raises(ValueError):
            Motion(**bad)


def test_velocity_moves_with_the_scene():
    scene = walker_scene(1.0, 0.0)
    moved = scene.transformed(2.0, -1.0, math.pi / 2)
    assert moved.humans[0].vx == pytest.approx(0.0, abs=1e-12)
    assert moved.humans[0].vy == pytest.approx(1.0)
    flipped = mirror(LabelledScene("w", walker_scene(1.0, 0.5), 0.5)).scene
    assert (flipped.humans[0].vx, flipped.humans[0].vy) == (1.0, -0.5)
    with pytest.raises(SceneError, match="velocity"):
        walker_scene(math.inf).validate()


# ------------------------------------------------------------------ the estimator (no ROS)
def made_map(model: str, horizon_s: float, vx: float = 1.25):
    from sngnn_ros.estimator.estimation import Estimation
    from sngnn_ros.estimator.health import MapStats
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.estimator.pipeline import PEOPLE, ROBOT, SceneInputs, Stamped
    from sngnn_ros.estimator.pipeline import ROOM as ROOM_INPUT

    cfg = EstimatorConfig(inference_process=False, threads=1, grid_mode="fixed",
                          fixed_origin_x=-3.0, fixed_origin_y=-3.0, grid_width_m=6.0,
                          grid_height_m=6.0, resolution=0.25, heading_mode="mean",
                          evaluation="exact", motion_horizon_s=horizon_s)
    inputs = SceneInputs()
    people = (Entity(0, 0.0, 0.0, 0.0, vx, 0.0), Entity(0, 0.0, 3.0, -math.pi / 2))
    inputs.put(PEOPLE, Stamped(people, "map", 0), now_ns=1)
    inputs.put(ROOM_INPUT, Stamped(np.array(ROOM), "map", 0), now_ns=1)
    inputs.put(ROBOT, Stamped((-2.0, -2.0, 0.0), "map", 0), now_ns=1)
    stats = MapStats()
    est = Estimation(model, inputs, stats, lambda: cfg, lambda: 1, lambda k, m: None,
                     lambda m: None)
    try:
        return est.make_map(), stats, est.score(np.array([[1.5, 0.0, 0.0]]), ["map"])
    finally:
        est.close()


def test_estimation_costs_the_path_and_counts_movers(shipped_model_path):
    on, stats_on, served_on = made_map(str(shipped_model_path), 1.2)
    off, stats_off, served_off = made_map(str(shipped_model_path), 0.0)
    grid = on.grid
    ahead, behind = grid.cell_of(1.5, 0.0), grid.cell_of(-1.5, 0.0)
    c_on, c_off = on.result.costmap.cost, off.result.costmap.cost
    assert int(c_on[ahead]) > int(c_off[ahead]) + 20
    assert abs(int(c_on[behind]) - int(c_off[behind])) < 10
    assert len(on.scene.humans) == 2  # the people as given, for markers and logs
    assert on.scene.humans[0].vx == 1.25
    assert (stats_on.people, stats_on.moving) == (2, 1)
    assert (stats_off.people, stats_off.moving) == (2, 0)
    assert served_on[0] < served_off[0] - 0.2  # the service scores the same scene


def test_estimation_standing_is_unchanged(shipped_model_path):
    still, _, s1 = made_map(str(shipped_model_path), 1.2, vx=0.0)
    off, _, s2 = made_map(str(shipped_model_path), 0.0, vx=0.0)
    np.testing.assert_array_equal(still.result.costmap.compliance, off.result.costmap.compliance)
    np.testing.assert_array_equal(s1, s2)


# ------------------------------------------------------------------ velocities from trackers
def test_tracker_hands_out_velocities_given_or_estimated():
    from sngnn_ros.estimator.tracks import Observation, Tracker, TrackerConfig

    sec = 1_000_000_000
    given = Tracker(TrackerConfig(timeout_s=5.0))
    given.update([Observation("a", 1.0, 2.0, None, 1.2, -0.4)], sec)
    (e,) = given.entities(sec)
    assert (e.vx, e.vy) == (1.2, -0.4)
    estimated = Tracker(TrackerConfig(timeout_s=5.0, velocity_from_positions=True,
                                      velocity_smoothing=0.5))
    for k in range(4):  # 1 m/s along +y, one message every 0.5 s
        estimated.update([Observation("b", 0.0, 0.5 * k)], sec + k * sec // 2)
    (e,) = estimated.entities(sec + 3 * sec // 2)
    assert e.vx == pytest.approx(0.0) and e.vy == pytest.approx(1.0)
    assert e.yaw == pytest.approx(math.pi / 2)
    still = Tracker(TrackerConfig(timeout_s=5.0))
    still.update([Observation("c", 0.0, 0.0)], sec)  # no velocity known
    assert (still.entities(sec)[0].vx, still.entities(sec)[0].vy) == (0.0, 0.0)


def test_people_msgs_zero_velocity_is_unknown_only_when_asked():
    standins = pytest.importorskip("standins")
    from geometry_msgs.msg import Point
    from sngnn_ros.msg_adapters.people import people_to_observations
    from sngnn_ros.msg_adapters.registry import people_input
    from std_msgs.msg import Header

    msg = standins.People(header=Header(frame_id="map"), people=[
        standins.Person(name="a", position=Point(x=1.0), velocity=Point(x=0.5)),
        standins.Person(name="b", position=Point(x=2.0))])
    kept = people_to_observations(msg).value
    assert [(o.vx, o.vy) for o in kept] == [(0.5, 0.0), (0.0, 0.0)]
    unknown = people_to_observations(msg, zero_velocity_unknown=True).value
    assert [(o.vx, o.vy) for o in unknown] == [(0.5, 0.0), (None, None)]
    kind = people_input("people_msgs")
    assert kind.velocity_from_positions  # so b's velocity is estimated from its positions
    assert people_input("hri").velocity_from_positions
    assert not people_input("pose_array").velocity_from_positions  # no ids: no velocity


def test_predicted_people_are_people_but_not_counted_by_the_room(estimator):
    from sngnn_ros.core.graph import HUMAN, build_topology, featurize_blocks
    from sngnn_ros.core.graph import ROOM as ROOM_NODE

    walking = with_predictions(walker_scene(1.25), Motion(horizon_s=1.2, steps=1))
    assert walking.predicted == 1 and len(walking.humans) == 3
    topo = build_topology(walking)
    assert (topo.n_humans, topo.n_present) == (3, 2)
    poses = np.array([[1.5, 0.0, 0.0], [-1.0, 2.5, 1.0]])
    blocks = featurize_blocks(topo, poses)
    present = featurize_blocks(build_topology(walker_scene(1.25)), poses)
    np.testing.assert_array_equal(blocks[ROOM_NODE], present[ROOM_NODE])  # 2 people, closest
    assert blocks[HUMAN].shape[0] == 3
    # the C kernel (when built) and the general edge-list GAT agree on such a scene
    np.testing.assert_allclose(estimator.score(walking, grid_poses()),
                               estimator.score_reference(walking, grid_poses()), atol=2e-5)
    with pytest.raises(SceneError, match="predicted"):
        Scene(walking.humans, (), (), walking.room, predicted=4).validate()
    moved = walking.transformed(1.0, 2.0, 0.5)
    assert moved.predicted == 1
