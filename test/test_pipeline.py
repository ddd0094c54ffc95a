"""The node's ROS-free logic: parameters, the input store, scene/grid/heading choice."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sngnn_ros.core.scene import Entity, Interaction, SceneError
from sngnn_ros.estimator.node_config import PARAMETERS, EstimatorConfig, validate
from sngnn_ros.estimator.pipeline import (
    INTERACTIONS,
    OBJECTS,
    PEOPLE,
    ROBOT,
    ROOM,
    InputError,
    InteractionRef,
    SceneInputs,
    Stamped,
    build_scene,
    describe_age,
    grid_for,
    headings_for,
    room_grid,
)

REPO = Path(__file__).resolve().parents[1]
SEC = 1_000_000_000
ROOM_SQ = np.array([(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])


class FakeMonotonic:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def filled(frame: str = "map", stamp: int = 0) -> SceneInputs:
    inp = SceneInputs()
    inp.put(PEOPLE, Stamped((Entity(0, 1.0, 0.0, math.pi), Entity(1, 2.0, 0.0, 0.0)), frame,
                            stamp), now_ns=10 * SEC)
    inp.put(ROOM, Stamped(ROOM_SQ, frame, stamp), now_ns=10 * SEC)
    inp.put(ROBOT, Stamped((0.0, 0.0, 0.0), frame, stamp), now_ns=10 * SEC)
    return inp


# ------------------------------------------------------------------ config


def test_defaults_are_valid_and_match_the_dataclass() -> None:
    defaults = {s.name: s.default for s in PARAMETERS}
    assert validate(defaults) is None
    assert EstimatorConfig.from_values(defaults) == EstimatorConfig()
    assert EstimatorConfig().grid_cells == (160, 160)


@pytest.mark.parametrize("values, words", [
    ({"resolution": 0.0}, "outside"),
    ({"rate_hz": math.nan}, "finite"),
    ({"grid_mode": "moving"}, "not one of"),
    ({"heading_mode": "max"}, "not one of"),
    ({"n_headings": 2.0}, "must be a int"),
    ({"infer_interactions": 1}, "must be a bool"),
    ({"outside_room_cost": 101}, "outside"),
    ({"grid_width_m": 1000.0, "grid_height_m": 1000.0, "resolution": 0.1}, "cells"),
    ({"nonsense": 1}, "unknown"),
    ({"room_polygon": "[[0, 0], [1, 0], [0, 1]]"}, "needs global_frame"),
    ({"room_polygon": "[[0, 0], [1, 0]]", "global_frame": "map"}, "3 distinct corners"),
    ({"room_polygon": "[[0, 0], [1, 1], [2, 2]]", "global_frame": "map"}, "zero area"),
    ({"room_polygon": "[[0, 0], [1, 0], [0, NaN]]", "global_frame": "map"}, "not finite"),
    ({"room_polygon": "0 0, 1 0, 0 1", "global_frame": "map"}, "not a list of"),
    ({"room_polygon": "[[0, 0, 0], [1, 0, 0], [0, 1, 0]]", "global_frame": "map"},
     "not a list of"),
])
def test_bad_values_are_rejected_with_a_reason(values: dict, words: str) -> None:
    reason = validate(values)
    assert reason and words in reason
    with pytest.raises(ValueError, match=words):
        EstimatorConfig.from_values({s.name: s.default for s in PARAMETERS} | values)


def test_config_yaml_lists_every_parameter_with_its_default() -> None:
    yaml = pytest.importorskip("yaml")
    doc = yaml.safe_load((REPO / "config" / "estimator.yaml").read_text())
    params = doc["sngnn_estimator"]["ros__parameters"]
    assert params == {s.name: s.default for s in PARAMETERS}
    for s in PARAMETERS:  # same types as declared (a 5 for a double would be rejected by ROS)
        assert type(params[s.name]) is type(s.default), s.name


def test_room_polygon_is_nav2s_footprint_syntax() -> None:
    cfg = EstimatorConfig.from_values({"room_polygon": " [[-5, -4.5], [5,-4.5] , [5, 4], "
                                                       "[-5, 4]] ", "global_frame": "map"})
    np.testing.assert_array_equal(cfg.room_points, [(-5, -4.5), (5, -4.5), (5, 4), (-5, 4)])
    assert EstimatorConfig().room_points is None  # '': the room topic's


def test_needs_robot() -> None:
    assert EstimatorConfig().needs_robot
    assert not EstimatorConfig(grid_mode="fixed", heading_mode="min").needs_robot
    assert EstimatorConfig(grid_mode="fixed", heading_mode="robot").needs_robot


# ------------------------------------------------------------------ SceneInputs


def test_first_frame_is_adopted_and_others_rejected_naming_both() -> None:
    inp = filled("map")
    assert inp.frame_id == "map"
    with pytest.raises(InputError, match="'odom'.*'map'") as err:
        inp.put(PEOPLE, Stamped((), "odom", 0), now_ns=0)
    assert err.value.kind == "frame"
    with pytest.raises(InputError, match="'odom'.*'map'"):
        inp.check_frame("odom", "poses[0]")
    assert inp.check_frame("map", "x") == "map"


def test_fixed_frame_parameter() -> None:
    inp = SceneInputs("world")
    with pytest.raises(InputError, match="parameter global_frame"):
        inp.put(ROOM, Stamped(ROOM_SQ, "map", 0), now_ns=0)
    inp.put(ROOM, Stamped(ROOM_SQ, "world", 0), now_ns=0)


def test_missing_inputs_are_named() -> None:
    inp = SceneInputs()
    with pytest.raises(InputError, match="people, room, robot_pose") as err:
        inp.snapshot(0)
    assert err.value.kind == "missing"
    inp.put(PEOPLE, Stamped((), "map", 0), now_ns=0)
    inp.put(ROOM, Stamped(ROOM_SQ, "map", 0), now_ns=0)
    with pytest.raises(InputError, match="robot_pose"):
        inp.snapshot(0, need_robot=True)
    snap = inp.snapshot(0, need_robot=False)
    assert snap.people == () and snap.objects == () and snap.robot is None
    assert snap.interactions is None


def test_age_limit() -> None:
    inp = filled(stamp=9 * SEC)
    assert inp.snapshot(10 * SEC, max_age_s=2.0).robot == (0.0, 0.0, 0.0)
    with pytest.raises(InputError, match="latest people is 3.00 s old") as err:
        inp.snapshot(12 * SEC, max_age_s=2.0)
    assert err.value.kind == "stale"
    inp.snapshot(12 * SEC, max_age_s=0.0)  # 0 = no limit
    # a stale message is refused on arrival
    with pytest.raises(InputError, match="stale|old"):
        inp.put(PEOPLE, Stamped((), "map", 1 * SEC), now_ns=12 * SEC, max_age_s=2.0)
    # a zero stamp never ages; the room never ages
    inp2 = filled(stamp=0)
    inp2.put(ROOM, Stamped(ROOM_SQ, "map", 1), now_ns=0, max_age_s=1.0)
    assert inp2.snapshot(100 * SEC, max_age_s=1.0) is not None


def test_stale_robot_is_dropped_when_not_needed() -> None:
    inp = filled(stamp=0)
    inp.put(ROBOT, Stamped((1.0, 1.0, 0.0), "map", 5 * SEC), now_ns=5 * SEC)
    snap = inp.snapshot(10 * SEC, max_age_s=2.0, need_robot=False)
    assert snap.robot is None
    with pytest.raises(InputError, match="robot_pose"):
        inp.snapshot(10 * SEC, max_age_s=2.0, need_robot=True)


def test_versions_and_latest_arrival() -> None:
    clock = FakeMonotonic()
    inp = SceneInputs(monotonic_ns=clock)
    v0 = inp.version
    clock.t = 100
    inp.put(PEOPLE, Stamped((), "map", 0), now_ns=7)
    clock.t = 250
    inp.put(ROOM, Stamped(ROOM_SQ, "map", 0), now_ns=8)
    snap = inp.snapshot(0, need_robot=False)
    assert snap.version == v0 + 2 and snap.latest_arrival_ns == 250
    assert snap.data_stamp_ns == 8  # zero stamps: the node-clock arrival time
    inp.touch()
    assert inp.version == v0 + 3


def test_a_map_is_stamped_with_its_people_not_with_a_later_unstamped_interactions_list():
    """Int32MultiArray links carry no stamp: arriving after the people they do not make the
    map newer than the people it shows (a replay matches maps to what it sent by stamp)."""
    inp = SceneInputs()
    inp.put(PEOPLE, Stamped((Entity(1, 1.0, 0.0, 0.0), Entity(2, 2.0, 0.0, 0.0)), "map",
                            5 * SEC), now_ns=5 * SEC + 1)
    inp.put(ROOM, Stamped(ROOM_SQ, "map", 4 * SEC), now_ns=4 * SEC)
    inp.put(INTERACTIONS, Stamped((InteractionRef(0, 1, True),), "", 0), now_ns=5 * SEC + 9)
    snap = inp.snapshot(5 * SEC + 10, max_age_s=2.0, need_robot=False)
    assert snap.interactions is not None and snap.data_stamp_ns == 5 * SEC
    inp.put(INTERACTIONS, Stamped((InteractionRef(0, 1, True),), "map", 6 * SEC),
            now_ns=6 * SEC)  # a group message with a stamp dates the map as the others do
    assert inp.snapshot(6 * SEC, max_age_s=2.0, need_robot=False).data_stamp_ns == 6 * SEC


def test_explicit_interactions_age_from_arrival_on_the_node_clock() -> None:
    clock = FakeMonotonic()
    inp = SceneInputs(monotonic_ns=clock)
    inp.put(PEOPLE, Stamped((), "map", 0), now_ns=0)
    inp.put(ROOM, Stamped(ROOM_SQ, "map", 0), now_ns=0)
    inp.put(INTERACTIONS, Stamped((InteractionRef(0, 1, False),), "", 0), now_ns=SEC)
    assert inp.snapshot(SEC, max_age_s=1.0, need_robot=False).interactions is not None
    clock.t = 5 * SEC  # a paused simulated clock: wall time passes, the node's clock does not
    assert inp.snapshot(SEC, max_age_s=1.0, need_robot=False).interactions is not None
    assert inp.snapshot(3 * SEC, max_age_s=1.0, need_robot=False).interactions is None


def test_stamps_ahead_of_the_clock_are_refused_and_far_ones_name_the_clock() -> None:
    inp = filled(stamp=0)
    # within max_input_age_s either way: used
    inp.put(PEOPLE, Stamped((), "map", 11 * SEC), now_ns=10 * SEC, max_age_s=2.0)
    with pytest.raises(InputError, match="3.00 s ahead .* before the clock jumped back") as err:
        inp.put(PEOPLE, Stamped((), "map", 13 * SEC), now_ns=10 * SEC, max_age_s=2.0)
    assert err.value.kind == "future"
    # a bag's stamps (2025) on a node on the wall clock, and the other way round
    bag, wall = 1_750_000_000 * SEC, 3_550_000_000 * SEC
    with pytest.raises(InputError, match="stale by 57 years .*is use_sim_time set") as err:
        inp.put(ROBOT, Stamped((0.0, 0.0, 0.0), "map", bag), now_ns=wall, max_age_s=2.0)
    assert err.value.kind == "stale"
    with pytest.raises(InputError, match="57 years ahead .*use_sim_time set on this node"):
        inp.put(PEOPLE, Stamped((), "map", wall), now_ns=bag, max_age_s=2.0)
    # a minute late is a late message, not another clock
    with pytest.raises(InputError) as err:
        inp.put(PEOPLE, Stamped((), "map", SEC), now_ns=50 * SEC, max_age_s=2.0)
    assert "use_sim_time" not in str(err.value) and "49.00 s" in str(err.value)
    inp.put(PEOPLE, Stamped((), "map", wall), now_ns=bag, max_age_s=0.0)  # 0: no rule at all


def test_describe_age() -> None:
    assert [describe_age(s) for s in (0.617, -3.0, 210.0, 4 * 3600.0, 12 * 86400.0,
                                      57.2 * 365.25 * 86400)] == [
        "0.62 s", "3.00 s", "3.5 min", "4.0 h", "12 days", "57 years"]


def test_rewind_forgets_the_inputs_of_before_the_jump_but_keeps_the_room() -> None:
    clock = FakeMonotonic()
    inp = SceneInputs(monotonic_ns=clock)
    inp.put(PEOPLE, Stamped((Entity(1, 1.0, 0.0, 0.0),), "map", 90 * SEC), now_ns=90 * SEC)
    inp.put(ROOM, Stamped(ROOM_SQ, "map", 80 * SEC), now_ns=80 * SEC)
    inp.put(ROBOT, Stamped((0.0, 0.0, 0.0), "map", 90 * SEC), now_ns=90 * SEC)
    inp.put(INTERACTIONS, Stamped((InteractionRef(0, 0, True),), "", 0), now_ns=90 * SEC)
    v = inp.version
    clock.t = 7
    inp.rewind(10 * SEC)
    assert inp.version == v + 1
    assert inp.latest(PEOPLE) is None and inp.latest(ROBOT) is None
    assert inp.latest(INTERACTIONS) is None
    with pytest.raises(InputError, match="waiting for people, robot_pose") as err:
        inp.snapshot(10 * SEC, max_age_s=2.0)
    assert err.value.kind == "missing"
    # the room stays, and neither its age nor a map's stamp comes from before the jump
    inp.put(PEOPLE, Stamped((), "map", 10 * SEC + 5), now_ns=10 * SEC + 5, max_age_s=2.0)
    snap = inp.snapshot(10 * SEC + 5, max_age_s=2.0, need_robot=False)
    assert np.array_equal(snap.room, ROOM_SQ) and snap.data_stamp_ns == 10 * SEC + 5
    assert snap.frame_id == "map"


# ------------------------------------------------------------------ scene, grid, headings


def test_build_scene_ids_and_inferred_interactions() -> None:
    inp = filled()
    inp.put(OBJECTS, Stamped((Entity(0, 2.5, 1.0, 0.0),), "map", 0), now_ns=0)
    scene, warnings = build_scene(inp.snapshot(0), EstimatorConfig())
    assert [h.id for h in scene.humans] == [1, 2] and [o.id for o in scene.objects] == [3]
    # person 1 at x=1 faces -x (away from person 2): no interaction
    assert scene.interactions == () and warnings == []
    inp.put(PEOPLE, Stamped((Entity(0, 1.0, 0.0, 0.0), Entity(1, 2.0, 0.0, math.pi)), "map", 0),
            now_ns=0)
    scene, _ = build_scene(inp.snapshot(0), EstimatorConfig())
    assert scene.interactions == (Interaction(1, 2), Interaction(2, 1))
    scene, _ = build_scene(inp.snapshot(0), EstimatorConfig(infer_interactions=False))
    assert scene.interactions == ()


def test_build_scene_explicit_interactions_win_and_bad_indices_are_dropped() -> None:
    inp = filled()
    inp.put(OBJECTS, Stamped((Entity(0, 2.5, 1.0, 0.0),), "map", 0), now_ns=0)
    refs = (InteractionRef(0, 1, False), InteractionRef(1, 0, True), InteractionRef(0, 5, False),
            InteractionRef(0, 3, True))
    inp.put(INTERACTIONS, Stamped(refs, "", 0), now_ns=0)
    scene, warnings = build_scene(inp.snapshot(0), EstimatorConfig())
    assert scene.interactions == (Interaction(1, 2), Interaction(2, 3))
    assert len(warnings) == 2 and "out of range" in warnings[0]


def test_build_scene_rejects_an_unusable_scene() -> None:
    inp = filled()
    inp.put(ROOM, Stamped(np.array([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]), "map", 0), now_ns=0)
    with pytest.raises(SceneError):
        build_scene(inp.snapshot(0), EstimatorConfig())


def test_grid_for_fixed_and_robot_centred_snapped() -> None:
    cfg = EstimatorConfig(grid_mode="fixed", fixed_origin_x=-2.0, fixed_origin_y=1.0,
                          grid_width_m=4.0, grid_height_m=2.0, resolution=0.5)
    g = grid_for(cfg, None)
    assert (g.origin_x, g.origin_y, g.width, g.height, g.resolution) == (-2.0, 1.0, 8, 4, 0.5)
    cfg = EstimatorConfig(grid_width_m=4.0, grid_height_m=4.0, resolution=0.2)
    g = grid_for(cfg, (1.03, -0.97, 0.0))
    assert (g.width, g.height) == (20, 20)
    assert g.origin_x == pytest.approx(-1.0) and g.origin_y == pytest.approx(-3.0)
    cx, cy = g.origin_x + 2.0, g.origin_y + 2.0
    assert abs(cx - 1.03) <= 0.1 + 1e-9 and abs(cy + 0.97) <= 0.1 + 1e-9
    with pytest.raises(ValueError, match="robot pose"):
        grid_for(EstimatorConfig(), None)


def test_grid_mode_room_covers_the_room_on_cells_of_the_resolution() -> None:
    """The planner of a whole room gets every cell of it, wherever the robot is."""
    cfg = EstimatorConfig(grid_mode="room", resolution=0.25)
    room = np.array([(-1.1, 0.3), (2.6, -0.6), (3.0, 2.2), (-0.9, 2.9)])
    g = grid_for(cfg, (0.0, 0.0, 0.0), None, room)
    assert (g.origin_x, g.origin_y, g.resolution) == (-1.25, -0.75, 0.25)
    assert (g.width, g.height) == (17, 15)  # up to x 3.0 and y 3.0, no cell more
    xs, ys = room[:, 0], room[:, 1]
    assert g.origin_x <= xs.min() and g.origin_x + g.width * 0.25 >= xs.max()
    assert g.origin_y <= ys.min() and g.origin_y + g.height * 0.25 >= ys.max()
    assert grid_for(cfg, (2.0, 2.0, 1.0), None, room) == g  # not the robot's
    assert grid_for(cfg, None, None, room) == g
    for none in (None, np.zeros((0, 2))):
        with pytest.raises(InputError, match="waiting for a room") as err:
            grid_for(cfg, (0.0, 0.0, 0.0), None, none)
        assert err.value.kind == "missing"
    with pytest.raises(InputError, match="more than 1000000") as err:
        room_grid(np.array([(0.0, 0.0), (60.0, 0.0), (60.0, 60.0)]), 0.05)
    assert err.value.kind == "invalid"


def test_grid_mode_auto_is_the_room_up_to_its_cap_and_the_window_beyond() -> None:
    """The default: a planner across a known room gets all of it (its far side never
    reads free); a room too large for the cap, or none yet, gets the robot's window."""
    assert EstimatorConfig().grid_mode == "auto" and EstimatorConfig().needs_robot
    cfg = EstimatorConfig(resolution=0.25, room_grid_max_cells=17 * 15)
    room = np.array([(-1.1, 0.3), (2.6, -0.6), (3.0, 2.2), (-0.9, 2.9)])  # 17 x 15 cells
    whole = grid_for(EstimatorConfig(grid_mode="room", resolution=0.25), None, None, room)
    robot = (0.4, 0.7, 0.3)
    window = grid_for(replace(cfg, grid_mode="robot"), robot)
    assert grid_for(cfg, robot, None, room) == whole
    assert grid_for(cfg, (9.0, 9.0, 0.0), None, room) == whole  # wherever the robot is
    assert grid_for(replace(cfg, room_grid_max_cells=17 * 15 - 1), robot, None, room) == window
    assert grid_for(replace(cfg, room_grid_max_cells=0), robot, None, room) == window
    for none in (None, np.zeros((0, 2))):
        assert grid_for(cfg, robot, None, none) == window
    huge = np.array([(0.0, 0.0), (600.0, 0.0), (600.0, 600.0)])  # over MAX_CELLS: no error
    assert grid_for(EstimatorConfig(), robot, None, huge) == grid_for(
        EstimatorConfig(grid_mode="robot"), robot)
    # a corridor the network gets clipped around the map's centre keeps the window
    corridor = np.array([(0.0, 0.0), (17.0, 0.0), (17.0, 2.0), (0.0, 2.0)])  # 13,600 cells
    assert grid_for(EstimatorConfig(), robot, None, corridor).n_cells == 160 * 160
    assert grid_for(EstimatorConfig(room_clip_m=0.0), robot, None, corridor).n_cells == 13_600
    # the crowd benchmark's 16 m square keeps the window; every dev room fits (docs)
    square = np.array([(0.0, 0.0), (16.0, 0.0), (16.0, 16.0), (0.0, 16.0)])
    assert grid_for(EstimatorConfig(), robot, None, square).n_cells == 160 * 160
    assert grid_for(EstimatorConfig(), robot, None, square * 0.8).n_cells == 256 * 256


def test_headings_for() -> None:
    assert headings_for(EstimatorConfig(), (0.0, 0.0, 1.25)).yaws == (1.25,)
    h = headings_for(EstimatorConfig(heading_mode="mean", n_headings=4), None)
    assert h.aggregate == "mean" and len(h.yaws) == 4
    with pytest.raises(ValueError):
        headings_for(EstimatorConfig(), None)


# ------------------------------------------------------------------ demo drawing


def test_render_ascii_orientation_markers_and_unknown() -> None:
    from sngnn_ros.core.costmap import GridGeometry
    from sngnn_ros.ros.demo import ROBOT_CHARS, SHADES, UNKNOWN_CHAR, render_ascii

    grid = GridGeometry(0.0, 0.0, 1.0, width=4, height=4)
    cost = np.zeros((4, 4), np.int8)
    cost[3, 3] = 100  # row 3 = highest y: the top line, right end
    cost[:2, 0] = -1  # two unknown cells = one character block (2 rows tall)
    lines = render_ascii(grid, cost, people=[(1.5, 0.5)], robot=(2.5, 0.5, math.pi / 2),
                         max_cols=4)
    assert len(lines) == 2 and all(len(ln) == 4 for ln in lines)
    assert lines[0][3] == SHADES[-1]
    assert lines[1][0] == UNKNOWN_CHAR
    assert lines[1][1] == "P" and lines[1][2] == ROBOT_CHARS[1]  # robot faces +y: '^'
    assert lines[0][0] == SHADES[0]
    # downsampling keeps the costliest cell of a block
    big = np.zeros((40, 100), np.int8)
    big[7, 55] = 60
    out = render_ascii(GridGeometry(0, 0, 0.1, 100, 40), big, max_cols=50)
    assert len(out[0]) == 50 and len(out) == 10
    assert sum(ch != SHADES[0] for ln in out for ch in ln) == 1


def test_latched_objects_with_an_old_stamp_never_age_people_do() -> None:
    """Objects are map data (often published once, latched): an old stamp must not stop maps."""
    inp = SceneInputs("map")
    now = 100_000_000_000
    old = now - 60_000_000_000  # a minute old
    room = np.array([(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])
    inp.put(ROOM, Stamped(room, "map", old), now, max_age_s=2.0)
    inp.put(OBJECTS, Stamped((Entity(0, 1.0, 1.0, 0.0),), "map", old), now, max_age_s=2.0)
    inp.put(PEOPLE, Stamped((Entity(0, 0.5, 0.0, 0.0),), "map", now), now, max_age_s=2.0)
    snap = inp.snapshot(now + 1_000_000_000, 2.0, need_robot=False)
    assert len(snap.objects) == 1 and len(snap.people) == 1
    with pytest.raises(InputError, match="people is stale by 60.00 s"):
        inp.put(PEOPLE, Stamped((), "map", old), now, max_age_s=2.0)


def test_a_scene_without_people_is_the_empty_room_not_a_lethal_one(fixture_scenes,
                                                                   shipped_model_path) -> None:
    """Issue 25's 0.0: every person gone at once (a late tf, or all beyond the radius).

    No SocNav1 scene has objects without people, and the model scores one as if the
    robot disturbed somebody; the node scores the empty room instead.
    """
    from sngnn_ros.core.engine import ComplianceEstimator
    from sngnn_ros.core.scene import Scene

    est = ComplianceEstimator.load(shipped_model_path)
    origin = np.zeros((1, 3))

    def objects_only(sc: Scene) -> float:
        return float(est.score(Scene((), sc.objects, (), sc.room), origin)[0])

    scene = min((s.scene for s in fixture_scenes if s.scene.objects), key=objects_only)
    inp = SceneInputs()
    inp.put(PEOPLE, Stamped((), "map", 0), now_ns=0)
    inp.put(OBJECTS, Stamped(scene.objects, "map", 0), now_ns=0)
    inp.put(ROOM, Stamped(scene.room, "map", 0), now_ns=0)
    inp.put(ROBOT, Stamped((0.0, 0.0, 0.0), "map", 0), now_ns=0)
    inp.put(INTERACTIONS, Stamped((InteractionRef(0, 0, True),), "", 0), now_ns=0)
    built, warnings = build_scene(inp.snapshot(0), EstimatorConfig())
    assert (built.humans, built.objects, built.interactions, warnings) == ((), (), (), [])
    empty_room = float(est.score(Scene((), (), (), scene.room), origin)[0])
    assert float(est.score(built, origin)[0]) == empty_room > 0.9
    # what the map said before: (nearly) lethal (0.00 with the model before the shipped
    # one, 0.12 with the shipped one, trained also on scenes without links)
    assert objects_only(scene) < 0.2
