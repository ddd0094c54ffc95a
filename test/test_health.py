"""`sngnn_ros.estimator.health`: the levels /diagnostics reports, from made-up histories."""

from __future__ import annotations

import math

import pytest

from sngnn_ros.estimator.health import ERROR, OK, WARN, InputTally, MapStats, assess
from sngnn_ros.estimator.node_config import EstimatorConfig

CFG = EstimatorConfig(rate_hz=10.0, max_input_age_s=2.0)
USED = ("people", "objects", "room", "robot_pose")
FRESH = {"people": 0.01, "objects": None, "room": 5.0, "robot_pose": 0.02, "interactions": None}
MODEL = {"model": "m.pt", "alive": True}
NOW_NS = 1_000 * 10**9  # the node's clock


def tally(ages=FRESH, **kw) -> InputTally:
    """What the subscriptions would count for these ages [s] on the node's clock."""
    stamps = {k: NOW_NS - int(a * 1e9) for k, a in ages.items() if a is not None}
    accepted = {k: 1 for k in stamps}
    return InputTally(kw.pop("accepted", accepted), {}, stamps, **kw)


def levels(stats: MapStats, now: float, state: str = "active", ages=FRESH, model=MODEL,
           inputs: InputTally | None = None):
    inputs = tally(ages) if inputs is None else inputs
    return {s.name: s for s in assess(now, state, CFG, stats, inputs, NOW_NS, model, USED)}


def feed(stats: MapStats, input_hz: float, map_hz: float, seconds: float = 5.0) -> float:
    t = 100.0
    n_in, n_map = int(input_hz * seconds), int(map_hz * seconds)
    for k in range(n_in):
        stats.input_changed(t + k / input_hz)
    for k in range(n_map):
        stats.map_done(t + k / map_hz, 0.04, 0.05)
    return t + seconds


def test_full_rate_is_ok_and_a_slow_rate_warns() -> None:
    s = MapStats()
    now = feed(s, input_hz=100, map_hz=10)
    assert levels(s, now)["costmap"].level == OK
    s = MapStats()
    now = feed(s, input_hz=100, map_hz=5)
    st = levels(s, now)["costmap"]
    assert st.level == WARN and "below" in st.message


def test_slow_inputs_make_a_slow_rate_ok() -> None:
    s = MapStats()
    now = feed(s, input_hz=2, map_hz=2)
    assert levels(s, now)["costmap"].level == OK
    s = MapStats()  # four topics published together: one map, not four
    for k in range(10):
        for j in range(4):
            s.input_changed(100.0 + k * 0.5 + j * 0.001)
        s.map_done(100.0 + k * 0.5 + 0.05, 0.04, 0.05)
    assert levels(s, 105.0)["costmap"].level == OK


def test_no_map_possible_is_an_error_and_a_map_clears_it() -> None:
    s = MapStats()
    s.map_failed(1.0, "missing", "waiting for people, room")
    st = levels(s, 2.0)["costmap"]
    assert st.level == ERROR and "waiting for people" in st.message
    s.map_done(3.0, 0.04, 0.05)
    assert levels(s, 3.1)["costmap"].level == OK


def test_inactive_is_ok_stale_inputs_warn_and_a_dead_worker_is_an_error() -> None:
    s = MapStats()
    assert levels(s, 1.0, state="inactive")["costmap"].level == OK
    stale = dict(FRESH, people=3.5)
    st = levels(s, 1.0, ages=stale)["inputs"]
    assert st.level == WARN and "people" in st.message
    room_old = dict(FRESH, room=1e4)  # map data never goes stale
    assert levels(s, 1.0, ages=room_old)["inputs"].level == OK
    dead = levels(s, 1.0, model={"model": "m.pt", "alive": False})
    assert dead["model"].level == ERROR and dead["costmap"].level == ERROR


def test_map_stats_summary_is_a_rolling_window_of_percentiles() -> None:
    s = MapStats(window=3)
    out = s.summary(0.0)
    assert math.isnan(out["latency_p50_ms"]) and out["maps"] == 0
    for k in range(5):
        s.map_done(1.0 + k, 0.01 * k, 0.1 * k)
    out = s.summary(5.5, period_s=0.1)
    assert out["maps"] == 5  # counted for ever, percentiles over the last 3
    assert out["latency_p50_ms"] == pytest.approx(300.0)
    assert out["compute_p50_ms"] == pytest.approx(30.0)
    assert out["map_rate_hz"] == pytest.approx(3 / 5.0)  # the window keeps 3 maps


def test_inputs_that_arrive_and_are_refused_say_why_not_never_received() -> None:
    s = MapStats()
    why = "people is stale by 57 years (max_input_age_s 2): is use_sim_time set?"
    refused = tally(dict(FRESH, people=None, robot_pose=None), accepted={},
                    refusals={"people": why})
    st = levels(s, 1.0, inputs=refused)
    assert st["inputs"].level == WARN
    assert st["inputs"].message == f"rejected: {why}"
    assert "never received" not in st["inputs"].message
    assert st["inputs"].values["people age [s]"] == "rejected"
    s.map_failed(1.0, "missing", "waiting for people, robot_pose")
    costmap = levels(s, 1.0, inputs=refused)["costmap"]
    assert costmap.level == ERROR and "every message refused: " + why in costmap.message
    # nothing at all: never received
    st = levels(MapStats(), 1.0, inputs=tally(dict(FRESH, robot_pose=None)))["inputs"]
    assert st.message == "never received: robot_pose"


def test_after_a_jump_back_missing_inputs_are_awaited_not_never_received() -> None:
    ages = dict(FRESH, people=None, robot_pose=None)
    inputs = tally(ages, accepted={"people": 40, "robot_pose": 40, "room": 1})
    st = levels(MapStats(), 1.0, inputs=inputs)["inputs"]
    assert st.level == WARN
    assert st.message == "none since the clock jumped back: people, robot_pose"
    assert st.values["people age [s]"] == "none since the clock jumped back"


def test_ages_are_on_the_node_clock_so_a_paused_clock_ages_nothing() -> None:
    s = MapStats()
    inputs = tally()
    # wall time passes (the monotonic `now` of the rates), the node's clock does not
    for wall in (1.0, 6.0, 60.0):
        assert levels(s, wall, inputs=inputs)["inputs"].level == OK
    late = assess(1.0, "active", CFG, s, inputs, NOW_NS + 3 * 10**9, MODEL, USED)[1]
    assert late.level == WARN and late.message == "stale: people, robot_pose"
    assert late.values["people age [s]"] == "3.01"
