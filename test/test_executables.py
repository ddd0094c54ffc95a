"""End to end: the installed `estimator` and `scene_player` executables and the demo.

These run the console scripts installed next to this interpreter (tools/test
installs the package into .venv first), as separate processes, in a clean
environment (no PYTHONPATH: the installed package, not the source tree).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import Collected, installed_env

BIN = Path(sys.executable).parent
EXES = {name: BIN / name for name in ("estimator", "scene_player")}
SMALL = ["-p", "grid_mode:=robot",
         "-p", "grid_width_m:=4.0", "-p", "grid_height_m:=4.0", "-p", "resolution:=0.2"]

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(not all(p.is_file() for p in EXES.values()),
                       reason="estimator/scene_player not installed next to sys.executable "
                              "(run tools/test, which installs the package)"),
]


@pytest.fixture(scope="module")
def env() -> dict[str, str]:
    return installed_env()


class Proc(Collected):
    def stop(self) -> int:
        if self.p.poll() is None:
            self.p.send_signal(2)  # SIGINT, like Ctrl-C
            try:
                self.p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        return self.p.returncode


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    running: list[Proc] = []
    yield running
    for p in running:
        p.stop()


def test_installed_estimator_and_scene_player_make_a_map(env, procs, tmp_path) -> None:
    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float32

    from sngnn_ros.ros.node import COMPLIANCE_QOS, MAP_QOS

    est = Proc([str(EXES["estimator"]), "--ros-args", *SMALL], env, tmp_path)
    player = Proc([str(EXES["scene_player"]), "--rate", "4", "--offset", "10.0", "-5.0", "0.5"],
                  env, tmp_path)
    procs += [est, player]
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("exe_test", context=ctx)
        maps: list[OccupancyGrid] = []
        scores: list[float] = []
        node.create_subscription(OccupancyGrid, "social_costmap", maps.append, MAP_QOS)
        node.create_subscription(Float32, "compliance", lambda m: scores.append(m.data),
                                 COMPLIANCE_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60
        while (not maps or not scores) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            assert est.p.poll() is None, f"estimator died:\n{est.output}"
            assert player.p.poll() is None, f"scene_player died:\n{player.output}"
        assert maps, f"no map in 60 s\n{est.output}\n{player.output}"
        m = maps[0]
        assert m.header.frame_id == "map"
        assert (m.info.width, m.info.height) == (20, 20)
        assert m.info.resolution == pytest.approx(0.2)
        # robot-centred grid around the offset robot pose (10, -5)
        assert m.info.origin.position.x == pytest.approx(8.0)
        assert m.info.origin.position.y == pytest.approx(-7.0)
        assert scores and 0.0 <= scores[0] <= 1.0
        # the network runs in the worker process: the node itself never loads torch
        # (about 1.3 CPU-s of each start and ~185 MiB of resident memory, docs/node.md)
        with open(f"/proc/{est.p.pid}/maps", encoding="utf-8") as fh:
            assert "libtorch" not in fh.read(), "the node process loaded torch"
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert "sngnn_estimator configured" in est.output and "active" in est.output
    assert est.stop() == 0 and player.stop() == 0
    assert "Traceback" not in est.output + player.output


def test_demo_once_prints_a_map(env, tmp_path) -> None:
    e = dict(env, ROS_DOMAIN_ID=str((int(env["ROS_DOMAIN_ID"]) + 50) % 102))
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "sngnn_ros.ros.demo", "--once", "--timeout", "60",
         "--rate", "4",
         *[a for kv in ("grid_mode:=robot", "grid_width_m:=4.0", "grid_height_m:=4.0",
                        "resolution:=0.2")
           for a in ("-p", kv)]],
        env=e, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "social_costmap: 20 x 20 cells at 0.2 m" in out
    assert "compliance at the robot pose: 0." in out or "compliance at the robot pose: 1." in out
    assert "latency" in out
    drawing = [ln for ln in out.splitlines() if len(ln) == 20]
    assert len(drawing) == 10 and any(ch in ln for ln in drawing for ch in "^>v<")


@pytest.mark.parametrize("content", [None, b"definitely not a checkpoint"])
def test_bad_model_file_is_fatal_at_start_up(env, tmp_path, content) -> None:
    model = tmp_path / ("corrupt.pt" if content else "missing.pt")
    if content:
        model.write_bytes(content)
    proc = subprocess.run(
        [str(EXES["estimator"]), "--ros-args", "-p", f"model_path:={model}"],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out
    assert str(model) in out and "cannot start" in out, out
    assert "Traceback" not in out


def test_bad_parameter_is_fatal_at_start_up(env, tmp_path) -> None:
    proc = subprocess.run([str(EXES["estimator"]), "--ros-args", "-p", "grid_mode:=diagonal"],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0 and "grid_mode" in out, out


@pytest.mark.parametrize("exe", ["estimator", "scene_player"])
@pytest.mark.parametrize(("ros_args", "why"), [
    (["--ros-args", "--bogus"], "unknown --bogus"),
    (["--ros-args", "-p"], "trailing -p flag"),
])
def test_bad_ros_arguments_are_a_usage_error(env, tmp_path, exe, ros_args, why) -> None:
    """A typo in --ros-args: exit status 2 and one line saying so, not a traceback."""
    proc = subprocess.run([str(EXES[exe]), *ros_args], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert f"{exe}: bad ROS arguments: " in proc.stderr and why in proc.stderr, out
    assert "Traceback" not in out


def test_tools_estimator_start_reports_the_node_process_without_torch(env) -> None:
    """`tools/estimator_start` (docs/node.md's start-up figures) runs and says what it measured."""
    import re

    tool = Path(__file__).resolve().parents[1] / "tools" / "estimator_start"
    proc = subprocess.run(["bash", str(tool), "1"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = re.fullmatch(r"start 1: active after ([\d.]+) s, node process (\d+) MiB resident, "
                     r"torch in it: (yes|no), CPU ([\d.]+) s", proc.stdout.strip())
    assert m, proc.stdout
    assert float(m[1]) > 0 and int(m[2]) > 10 and float(m[4]) > 0
    assert m[3] == "no"


def test_demo_fails_clearly_when_the_estimator_cannot_start(env, tmp_path) -> None:
    e = dict(env, ROS_DOMAIN_ID=str((int(env["ROS_DOMAIN_ID"]) + 25) % 102))
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "sngnn_ros.ros.demo", "--once", "--timeout", "60",
         "-p", f"model_path:={tmp_path / 'nope.pt'}"],
        env=e, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert "estimator exited with status 1" in proc.stderr and "nope.pt" in proc.stderr


@pytest.mark.slow
def test_sngnn_soak_measures_the_installed_estimator(env) -> None:
    """The soak benchmark runs end to end and reports what it measured (no timing asserted)."""
    import json

    proc = subprocess.run(
        [str(BIN / "sngnn"), "soak", "--rate", "30", "--duration", "3", "--warmup", "2",
         "--service-hz", "5", "--burst", "2000", "--json", *SMALL],
        env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert r["maps"] > 0 and r["maps_per_s"] > 0
    assert r["latency_ms"]["p50"] > 0 and r["latency_ms"]["p99"] >= r["latency_ms"]["p50"]
    assert r["service_calls"] > 0 and r["service_failed"] == 0, r["service_errors"]
    assert r["cpu_percent_inference"] > 0 and r["rss_end_mib"] > 100
    assert r["published"]["people"] > 30 and r["burst_recovery_ms"] is not None
    assert r["burst_recovery_ms"] != float("inf")


@pytest.mark.slow
def test_sngnn_soak_still_scene_gives_the_same_map_every_time(env) -> None:
    """Issue 25: unchanged inputs (freshly stamped at 30 Hz) give unchanged maps."""
    import json

    proc = subprocess.run(
        [str(BIN / "sngnn"), "soak", "--still", "--rate", "30", "--duration", "4", "--warmup",
         "1", "--json", *SMALL], env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert r["maps"] >= 5 and r["steady_percent"] == 100.0, r


@pytest.mark.slow
def test_sngnn_soak_does_not_see_other_nodes_on_its_domain(env, tmp_path) -> None:
    """The soak draws its ROS domain at random, so it can share one with other nodes (the
    suite's workers, another soak: a still soak once measured 28.6 % steady under the full
    suite). A node publishing other people on `/people` in the soak's domain changes none
    of the still soak's maps: the soak's processes have a namespace of their own."""
    import json
    import math
    import threading

    import rclpy
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.context import Context
    from sngnn_ros.msg_adapters import make_header

    domain_file = tmp_path / "domain"
    wrapper = tmp_path / "estimator"
    wrapper.write_text(f'#!/bin/sh\necho "$ROS_DOMAIN_ID" > {domain_file}\n'
                       f'exec {EXES["estimator"]} "$@"\n')
    wrapper.chmod(0o755)
    soak = subprocess.Popen(
        [str(BIN / "sngnn"), "soak", "--still", "--rate", "30", "--duration", "4", "--warmup",
         "1", "--json", "--estimator", str(wrapper), *SMALL],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not domain_file.exists() or not domain_file.read_text().strip():
        assert time.monotonic() < deadline and soak.poll() is None, "the soak did not start"
        time.sleep(0.05)
    ctx = Context()
    stop = threading.Event()
    rclpy.init(context=ctx, domain_id=int(domain_file.read_text()))
    try:
        node = rclpy.create_node("intruder", context=ctx)
        pub = node.create_publisher(PoseArray, "/people", 10)

        def intrude() -> None:
            k = 0
            while not stop.is_set():
                msg = PoseArray(header=make_header("map", node.get_clock().now().nanoseconds))
                for i in range(3):  # people who move: each message another scene
                    p = Pose()
                    p.position.x, p.position.y = math.cos(0.3 * k + i), math.sin(0.3 * k + i)
                    p.orientation.w = 1.0
                    msg.poses.append(p)
                pub.publish(msg)
                k += 1
                time.sleep(1 / 30)

        t = threading.Thread(target=intrude, daemon=True)
        t.start()
        out, err = soak.communicate(timeout=180)
    finally:
        stop.set()
        if soak.poll() is None:
            soak.kill()
        rclpy.shutdown(context=ctx)
    assert soak.returncode == 0, out + err
    r = json.loads(out.strip().splitlines()[-1])
    assert r["maps"] >= 5 and r["steady_percent"] == 100.0, r
