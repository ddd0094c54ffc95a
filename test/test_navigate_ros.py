"""`sngnn navigate --ros` end to end (issue 34): a small synthetic crowd replayed through the
installed estimator over DDS, against the in-process run of the same episodes.

The command a user runs: `sngnn navigate --ros` starts the replay process with
people_msgs on its paths (tools/build_people_msgs builds it into
build/people_msgs_install, never into .venv), which starts the installed `estimator`,
publishes the people as people_msgs/People and the robot's pose in real time at 10 Hz,
and plans on the latest costmap received; then the same episodes run in process at
10 Hz. The test skips only when people_msgs cannot be built here (no cmake or compiler).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from harness import installed_env, people_msgs_prefix
from test_navigate import walk, write_sequence

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LAYER = "gat+motion"
FACTOR = 8.0
# Agreement per episode, ROS against in process. The people stand, so the two runs see
# the same social field; the ROS run plans on a map one to two periods old (its age is
# measured below), made around where the robot was then: 0.1-0.2 s at 1.25 m/s shifts the
# 8 m window and the start of the detour by up to 0.25 m, and the robot's own dynamics
# (1 m/s^2) let that grow a little along the path. Hence: the same success, the path and
# the clearance within 0.4 m, the time within 0.5 s (5 periods), the time near people
# within 10 points.
TOLERANCE = {"path_length": 0.4, "min_dist": 0.4, "time_to_goal": 0.5, "within_1.2": 0.1}


def standing_pair(folder: Path) -> Path:
    """Two walkers, one after the other (along +x, then back along -x), past two people
    standing beside their line: one 0.35 m from it (the walker brushes past), one 1.6 m."""
    return write_sequence(folder, {
        1: walk(0.0, 0.0, 1.25, 0.0, n=13),  # 6 m in 4.8 s
        2: walk(6.0, 0.1, -1.25, 0.0, n=13),  # from step 26 (10.4 s) on
        3: [(3.0, 0.35)] * 40, 4: [(3.0, 1.6)] * 40,
    }, first={2: 26})


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    prefix = people_msgs_prefix()  # skips only where people_msgs cannot be built
    data = tmp_path_factory.mktemp("crowd")
    standing_pair(data / "seq")
    sngnn = Path(sys.executable).parent / "sngnn"
    proc = subprocess.run([str(sngnn), "navigate", "--data", str(data), "--ros", "--layer",
                           LAYER, "--factors", str(FACTOR), "--people-msgs",
                           prefix, "--json"], env=installed_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["stdout"] = proc.stdout
    return result


def _records(result: dict, layer: str) -> dict[int, dict]:
    return {r["person"]: r for r in result["records"] if r["layer"] == layer}


def test_the_robot_reaches_the_goal_through_ros_keeping_further_from_people(run):
    ros, walker = _records(run, LAYER + " (ros)"), _records(run, "walker")
    assert sorted(ros) == [1, 2]
    for person, rec in ros.items():
        assert rec["success"] == 1.0, rec
        # the walker's own walk is the straight line: 0.35 m (0.25 m) from the first person
        assert rec["min_dist"] > walker[person]["min_dist"] + 0.4, (rec, walker[person])
        assert rec["within_1.2"] < walker[person]["within_1.2"]


def test_maps_were_received_and_used_with_a_measured_latency(run):
    for rec in _records(run, LAYER + " (ros)").values():
        periods = rec["time_to_goal"] * 10
        assert rec["maps"] >= 0.5 * periods, rec  # the node kept up with most periods
        assert 0.0 < rec["map_latency_ms"] < 1000.0 and rec["map_latency_p95_ms"] > 0.0
        # a map is never of the period's own inputs: at least one period old when used
        assert rec["map_age_periods"] >= 0.9 and rec["map_age_ms"] >= 90.0, rec
    assert "map_latency_ms" in run["stdout"] and "agree" in run["stdout"]


def test_metrics_agree_with_the_in_process_run_of_the_same_episodes(run):
    offline, ros = _records(run, LAYER), _records(run, LAYER + " (ros)")
    assert sorted(offline) == sorted(ros) == [1, 2]
    assert run["settings"]["sim"]["rate_hz"] == 10.0
    assert "rate_hz:=10.0" in run["ros"]["node_params"]
    for person in offline:
        a, b = offline[person], ros[person]
        assert a["success"] == b["success"]
        for metric, tol in TOLERANCE.items():
            assert math.isclose(a[metric], b[metric], abs_tol=tol), (metric, a, b)


# ------------------------------------------------------------ rooms (issue 44)
ROOM_FIXTURE = Path(__file__).resolve().parent / "data" / "socnav1_fixture.json"


@pytest.fixture(scope="module")
def room_run() -> dict:
    """Four room tasks of the SocNav1 fixture (two controls, two through a conversation)
    through the installed node: the room as a PolygonStamped, the objects as a PoseArray,
    SocNav1's links on `interactions`."""
    sngnn = Path(sys.executable).parent / "sngnn"
    proc = subprocess.run([str(sngnn), "navigate", "--scenes", str(ROOM_FIXTURE), "--ros",
                           "--layer", "gat", "--episodes", "4", "--factors", "3", "--jobs",
                           "1", "--json"], env=installed_env(), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_room_tasks_through_ros_agree_with_the_in_process_run(room_run):
    assert any("people_type:=pose_array" == p for p in room_run["ros"]["node_params"])
    offline = {r["task"]: r for r in room_run["records"] if r["layer"] == "gat"}
    ros = {r["task"]: r for r in room_run["records"] if r["layer"] == "gat (ros)"}
    assert sorted(offline) == sorted(ros) and len(ros) == 4
    assert {r["folder"] for r in room_run["records"]} >= {"control", "people"}
    for task, b in ros.items():
        a = offline[task]
        assert a["success"] == b["success"] == 1.0
        assert a["crosses"] == b["crosses"] and a["crosses_pair"] == b["crosses_pair"]
        for metric, tol in TOLERANCE.items():
            assert math.isclose(a[metric], b[metric], abs_tol=tol), (metric, a, b)
        assert b["maps"] > 0 and 0.0 < b["map_latency_ms"] < 1000.0
