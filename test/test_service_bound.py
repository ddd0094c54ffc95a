"""Issue 25: a `get_compliance` request over the cap costs the node bounded time and memory.

The cap is in the interface (``geometry_msgs/PoseStamped[<=20000] poses``):

- a client with this interface cannot send a longer request: its type support
  refuses it before anything goes on the wire (`test_a_client_cannot_send_more_than_the_bound`);
- a client built from the interface *without* the bound (an older sngnn_interfaces,
  or a hand-made one) can send any length; the node's type support then refuses
  the request while deserialising it (a check sngnn_interfaces adds to the
  generated code: Jazzy's checks the bound only when serialising), before any
  Python object is made for it, and the node goes on making maps
  (`test_an_unbounded_client_cannot_stall_the_node`, slow: it builds that
  interface with cmake into build/, once).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
srv = pytest.importorskip("sngnn_interfaces.srv")
from harness import ros_domain, spinning_node  # noqa: E402

from sngnn_ros.estimator.node_config import SERVICE_POSES_BOUND  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
pytestmark = pytest.mark.ros


def test_the_interface_bound_is_the_parameter_ceiling() -> None:
    from sngnn_ros.estimator.node_config import PARAMETERS

    (slot,) = srv.GetCompliance.Request.SLOT_TYPES
    assert slot.maximum_size == SERVICE_POSES_BOUND  # the .srv and the config agree
    spec = next(p for p in PARAMETERS if p.name == "max_service_poses")
    assert spec.default == spec.range[1] == SERVICE_POSES_BOUND


def test_a_client_cannot_send_more_than_the_bound(capfd: pytest.CaptureFixture[str]) -> None:
    """The Python class takes any length; its type support refuses to serialise it."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.serialization import serialize_message

    req = srv.GetCompliance.Request()
    req.poses = [PoseStamped()] * SERVICE_POSES_BOUND  # at the bound: fine
    assert len(serialize_message(req)) > 24 * SERVICE_POSES_BOUND
    req.poses = [PoseStamped()] * (SERVICE_POSES_BOUND + 1)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain())
    try:
        node = rclpy.create_node("bound_client", context=ctx)
        cli = node.create_client(srv.GetCompliance, "get_compliance")
        with pytest.raises(Exception, match="failed to send request"):  # the serialisation
            cli.call_async(req)
        assert "array size exceeds upper bound" in capfd.readouterr().err  # Fast CDR's reason
        assert not cli._pending_requests  # nothing is waiting for an answer
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


# ------------------------------------------------ a client without the bound (slow)

CLIENT = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from sngnn_interfaces.srv import GetCompliance
    n, timeout = int(sys.argv[1]), float(sys.argv[2])
    assert GetCompliance.Request.SLOT_TYPES[0].__class__.__name__ == "UnboundedSequence"
    rclpy.init()
    node = rclpy.create_node("unbounded_client")
    cli = node.create_client(GetCompliance, "get_compliance")
    assert cli.wait_for_service(timeout_sec=30)
    pose = PoseStamped()
    pose.header.frame_id = "map"
    pose.pose.orientation.w = 1.0
    req = GetCompliance.Request()
    req.poses = [pose] * n
    t0 = time.monotonic()
    fut = cli.call_async(req)
    sent = time.monotonic() - t0
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    res = fut.result() if fut.done() else None
    print(json.dumps({"sent_s": sent, "answered": res is not None,
                      "success": bool(res.success) if res else None,
                      "message": res.message if res else "",
                      "waited_s": time.monotonic() - t0}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def _env(domain: int, extra_prefix: Path | None = None) -> dict[str, str]:
    e = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    e.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             AMENT_PREFIX_PATH=sys.prefix, PYTHONUNBUFFERED="1")
    if extra_prefix is not None:
        e["PYTHONPATH"] = str(extra_prefix / "lib" / "python3.11" / "site-packages")
        e["LD_LIBRARY_PATH"] = f"{extra_prefix / 'lib'}:{e.get('LD_LIBRARY_PATH', '')}"
    return e


@pytest.fixture(scope="module")
def unbounded_prefix() -> Path:
    """sngnn_interfaces built from GetCompliance.srv without the bound (cached in build/)."""
    src = REPO / "sngnn_interfaces"
    text = (src / "srv" / "GetCompliance.srv").read_text()
    old = f"PoseStamped[<={SERVICE_POSES_BOUND}] poses"
    assert old in text
    key = hashlib.sha256(text.encode() + (src / "CMakeLists.txt").read_bytes()).hexdigest()[:12]
    root = REPO / "build" / f"unbounded_interfaces_{key}"
    prefix = root / "install"
    if not (prefix / ".done").is_file():
        shutil.rmtree(root, ignore_errors=True)
        shutil.copytree(src, root / "src")
        (root / "src" / "srv" / "GetCompliance.srv").write_text(
            text.replace(old, "PoseStamped[] poses"))
        cml = (src / "CMakeLists.txt").read_text()  # without the bound check it adds
        head, rest = cml.split("# The request's bound", 1)
        (root / "src" / "CMakeLists.txt").write_text(
            head + rest[rest.index("ament_export_dependencies"):])
        env = dict(os.environ, CMAKE_PREFIX_PATH=sys.prefix, AMENT_PREFIX_PATH=sys.prefix)
        for cmd in (["cmake", "-S", str(root / "src"), "-B", str(root / "build"),
                     "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_INSTALL_PREFIX={prefix}",
                     f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF",
                     "-DCMAKE_INSTALL_RPATH=$ORIGIN;$ORIGIN/../../..",
                     "-DCMAKE_BUILD_WITH_INSTALL_RPATH=ON"],
                    ["cmake", "--build", str(root / "build"), "--parallel", "2"],
                    ["cmake", "--install", str(root / "build")]):
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        (prefix / ".done").write_text("ok\n")
    return prefix


def _rss_tree_mib(pid: int, field: str) -> float:
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/task/{p}/children") as f:
                todo.extend(int(c) for c in f.read().split())
            with open(f"/proc/{p}/status") as f:
                total += next(int(ln.split()[1]) for ln in f if ln.startswith(field + ":"))
        except (OSError, StopIteration):
            continue
    return total / 1024.0


@pytest.fixture
def estimator(tmp_path: Path) -> Iterator[tuple[subprocess.Popen, int]]:
    dom = ros_domain()
    env = _env(dom)
    player = subprocess.Popen([str(BIN / "scene_player"), "--rate", "20"], env=env,
                              cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    est = subprocess.Popen([str(BIN / "estimator"), "--ros-args", "-p", "rate_hz:=10.0",
                            "-p", "max_input_age_s:=0.0"], env=env, cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield est, dom
    for p in (est, player):
        p.send_signal(2)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def over_cap_run(unbounded_prefix: Path, est: subprocess.Popen, dom: int, n: int,
                 timeout_s: float, baseline_s: float = 5.0) -> dict:
    """Send one n-pose request from a client without the bound; count the maps meanwhile.

    Returns the client's report (sent_s: its own serialisation and sending;
    answered / success / message; waited_s) with the map rate over `baseline_s`
    before the request and from its sending to the client's end, and the
    estimator's RSS (node + inference process) before and at its peak [MiB].
    """
    from nav_msgs.msg import OccupancyGrid

    from sngnn_ros.ros.node import MAP_QOS

    with spinning_node("bound_test", dom) as node:
        arrivals: list[float] = []
        node.create_subscription(OccupancyGrid, "social_costmap",
                                 lambda _m: arrivals.append(time.monotonic()), MAP_QOS)
        deadline = time.monotonic() + 90
        while len(arrivals) < 10:
            assert est.poll() is None, est.stdout.read() if est.stdout else ""
            assert time.monotonic() < deadline, "no maps from the estimator"
            time.sleep(0.05)
        b0 = time.monotonic()
        time.sleep(baseline_s)  # the map rate without the request, on this machine now
        before = [a for a in arrivals if b0 <= a]
        rss0 = _rss_tree_mib(est.pid, "VmRSS")
        client = subprocess.Popen([sys.executable, "-c", CLIENT, str(n), str(timeout_s)],
                                  env=_env(dom, unbounded_prefix), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        peak = rss0
        while client.poll() is None:
            peak = max(peak, _rss_tree_mib(est.pid, "VmRSS"))
            time.sleep(0.05)
        t1 = time.monotonic()
        out, err = client.communicate()
        assert client.returncode == 0, out + err
        report = json.loads(out.strip().splitlines()[-1])
        during = [a for a in arrivals if t0 + report["sent_s"] <= a <= t1]
        window = t1 - (t0 + report["sent_s"])
        report.update(maps_per_s=len(during) / window if window > 0 else 0.0,
                      maps_per_s_before=len(before) / baseline_s,
                      client_stderr=err[-2000:],
                      window_s=window, rss_before_mib=rss0, rss_peak_mib=peak,
                      node_alive=est.poll() is None)
        return report


@pytest.mark.slow
def test_an_unbounded_client_cannot_stall_the_node(unbounded_prefix, estimator) -> None:
    est, dom = estimator
    n = int(os.environ.get("SNGNN_OVERCAP_POSES", "200000"))  # docs/node.md: 2,000,000 too
    r = over_cap_run(unbounded_prefix, est, dom, n, timeout_s=8.0)
    print(f"\nover-cap request of {n} poses: " + json.dumps(
        {k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}))
    assert r["node_alive"], r
    assert not (r["answered"] and r["success"]), r  # never scored
    # the maps kept coming (at the rate this machine gave just before: it may be loaded)
    assert r["maps_per_s"] >= 0.75 * r["maps_per_s_before"] > 0, r
    assert r["rss_peak_mib"] < 1024, r
