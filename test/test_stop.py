"""Issue 25: SIGINT or SIGTERM at any moment of its life stops the installed `estimator`
(and the `scene_player`).

Every stop must end every process of the estimator (the node and its inference
process) within `STOP_LIMIT_S` of the signal, with exit status 0, no traceback,
no C++ abort ("terminate called ...") and no error line. The signal goes either
to the estimator alone (what ``ros2 launch`` and ``kill PID`` do) or to its whole
process group (Ctrl-C in a terminal, ``kill -- -PGID``, a service manager).

Moments: during start-up (before, and while, ``configure`` loads the model and
starts the inference process), while active with maps being made from a
scene_player's inputs, and while a `get_compliance` request of the largest
allowed size is being answered. `test_many_stops` (marked slow) draws many
random moments in one go, since the failures this guards against were
intermittent (1 stop in 3 to 6).
"""

from __future__ import annotations

import os
import random
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from harness import Collected, installed_env, spinning_node

BIN = Path(sys.executable).parent
ESTIMATOR, PLAYER = BIN / "estimator", BIN / "scene_player"
STOP_LIMIT_S = 2.0  # issue 25: every process gone within 2 s of the signal
SMALL = ["-p", "grid_mode:=robot",
         "-p", "grid_width_m:=4.0", "-p", "grid_height_m:=4.0", "-p", "resolution:=0.1",
         "-p", "rate_hz:=10.0"]
BAD_WORDS = ("Traceback", "terminate called", "RCLError", "exit code", "Aborted",
             "[ERROR]", "[FATAL]")

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(not (ESTIMATOR.is_file() and PLAYER.is_file()),
                       reason="estimator/scene_player not installed next to sys.executable "
                              "(run tools/test, which installs the package)"),
]


def session_pids(sid: int) -> list[int]:
    """Processes of session `sid` still there (zombies not counted: they are gone)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z" and int(fields[3]) == sid:  # state, ppid, pgrp, session
            out.append(int(entry))
    return out


def children_of(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


class Installed(Collected):
    """An installed executable in a session of its own, its output collected."""

    def __init__(self, cmd: list[str], env: dict[str, str], cwd: Path) -> None:
        super().__init__(cmd, env, cwd)
        self.name = Path(cmd[0]).name

    def wait_for(self, cond, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert self.p.poll() is None, f"{self.name} exited before {what}:\n{self.output}"
            assert time.monotonic() < deadline, f"no {what} in {timeout:g} s:\n{self.output}"
            time.sleep(0.01)

    def stop(self, sig: int, group: bool) -> tuple[int | None, float, list[int]]:
        """Send `sig`; (exit status or None, seconds until every process was gone, left)."""
        t0 = time.monotonic()
        if group:
            os.killpg(self.p.pid, sig)
        else:
            self.p.send_signal(sig)
        status = None
        left = session_pids(self.p.pid)
        while time.monotonic() - t0 < STOP_LIMIT_S + 3.0:
            if status is None:
                status = self.p.poll()
            left = session_pids(self.p.pid)
            if status is not None and not left:
                break
            time.sleep(0.01)
        elapsed = time.monotonic() - t0
        for pid in left:  # never leave anything behind, even when the test fails
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if status is None:
            self.p.kill()
        self.p.wait()
        self.join_output()
        return status, elapsed, left


class Estimator(Installed):
    def __init__(self, env: dict[str, str], cwd: Path, params: list[str]) -> None:
        super().__init__([str(ESTIMATOR), "--ros-args", *SMALL, *params], env, cwd)


@pytest.fixture(scope="module")
def env() -> dict[str, str]:
    return installed_env()


@pytest.fixture(scope="module")
def player(env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Inputs for every estimator of the module: a SocNav1 scene at 20 Hz, publishing before
    the first estimator starts (on a loaded machine its start-up can outlast a case's wait
    for maps); its output kept for the message of a case that gets no maps."""
    p = Installed([str(PLAYER), "--rate", "20"], env, tmp_path_factory.mktemp("player"))
    p.wait_for(lambda: "publishing SocNav1 scene" in p.output, 60, "publishing")
    yield
    p.stop(signal.SIGINT, group=False)


@pytest.fixture(scope="module")
def client(env: dict[str, str]) -> Iterator[object]:
    """A node of this process: sees the maps, sends requests (spun in a thread)."""
    from nav_msgs.msg import OccupancyGrid

    from sngnn_interfaces.srv import GetCompliance
    from sngnn_ros.ros.node import MAP_QOS

    with spinning_node("stop_test", int(env["ROS_DOMAIN_ID"])) as node:
        node.maps = 0  # type: ignore[attr-defined]

        def count(_msg: object) -> None:
            node.maps += 1  # type: ignore[attr-defined]

        node.create_subscription(OccupancyGrid, "social_costmap", count, MAP_QOS)
        node.srv = node.create_client(GetCompliance, "get_compliance")  # type: ignore[attr-defined]
        yield node


def big_request(n: int) -> object:
    from geometry_msgs.msg import PoseStamped

    from sngnn_interfaces.srv import GetCompliance

    req = GetCompliance.Request()
    poses = []
    for k in range(n):
        ps = PoseStamped()
        ps.header.frame_id = "map"
        ps.pose.position.x = -2.0 + 4.0 * (k % 200) / 200
        ps.pose.position.y = -2.0 + 4.0 * (k // 200) / (n // 200 + 1)
        ps.pose.orientation.w = 1.0
        poses.append(ps)
    req.poses = poses
    return req


@dataclass(frozen=True)
class Moment:
    """When to stop: `after_s` past the start, or past an event of the estimator's life."""

    event: str  # 'start' | 'inference' (its inference process exists) | 'maps' | 'service'
    after_s: float = 0.0

    def __str__(self) -> str:
        return f"{self.event}+{self.after_s:.2f}s"


def stop_at(env: dict[str, str], tmp_path: Path, client: object, moment: Moment, sig: int,
            group: bool, params: list[str]) -> None:
    """Start the estimator, signal it at `moment`, check the stop (see the module doc)."""
    est = Estimator(env, tmp_path, params)
    try:
        if moment.event == "inference":
            est.wait_for(lambda: children_of(est.p.pid), 60, "inference process")
        elif moment.event in ("maps", "service"):
            m0 = client.maps  # type: ignore[attr-defined]
            est.wait_for(lambda: "active: publishing" in est.output, 60, "activation")
            est.wait_for(lambda: client.maps >= m0 + 3, 30, "maps")  # type: ignore[attr-defined]
        if moment.event == "service":
            srv = client.srv  # type: ignore[attr-defined]
            est.wait_for(lambda: srv.service_is_ready(), 10, "the service")
            srv.call_async(big_request(20000))
        time.sleep(moment.after_s)
    except BaseException:
        est.stop(signal.SIGKILL, True)
        raise
    status, elapsed, left = est.stop(sig, group)
    assert_clean(f"{signal.Signals(sig).name} to the {'group' if group else 'process'} at "
                 f"{moment} ({' '.join(params) or 'defaults'})", est, status, elapsed, left)


def assert_clean(what: str, proc: Installed, status: int | None, elapsed: float,
                 left: list[int]) -> None:
    """What every stop must be (module doc): status 0, nothing left, in time, no bad word."""
    out = proc.output
    assert status == 0, f"{what}: exit status {status}\n{out}"
    assert not left, f"{what}: processes left after {elapsed:.1f} s: {left}\n{out}"
    assert elapsed < STOP_LIMIT_S, f"{what}: took {elapsed:.2f} s\n{out}"
    bad = [w for w in BAD_WORDS if w in out]
    assert not bad, f"{what}: {bad} in the output\n{out}"


INT, TERM = signal.SIGINT, signal.SIGTERM
CASES = [  # (moment, signal, to the group, parameters)
    (Moment("start", 0.3), INT, True, []),
    (Moment("start", 1.5), TERM, False, []),
    (Moment("inference", 0.0), INT, True, []),
    (Moment("inference", 0.6), TERM, False, []),
    (Moment("start", 2.5), TERM, True, ["-p", "inference_process:=false"]),
    (Moment("maps", 0.05), INT, False, []),
    (Moment("maps", 0.13), TERM, True, []),
    (Moment("service", 0.05), INT, True, []),
    (Moment("service", 0.02), TERM, False, []),
    (Moment("maps", 0.1), INT, False, ["-p", "inference_process:=false"]),
]


@pytest.mark.parametrize("moment, sig, group, params", CASES,
                         ids=[f"{m}-{signal.Signals(s).name}-{'group' if g else 'proc'}"
                              f"{'-inproc' if p else ''}" for m, s, g, p in CASES])
def test_a_stop_is_clean(env, player, client, tmp_path, moment, sig, group, params) -> None:
    stop_at(env, tmp_path, client, moment, sig, group, params)


@pytest.mark.parametrize("moment, sig", [(0.3, INT), (0.3, TERM), (0.5, INT), (0.5, TERM),
                                         ("publishing", INT), ("publishing", TERM)],
                         ids=lambda v: v.name if isinstance(v, signal.Signals) else str(v))
def test_the_scene_player_stops_cleanly(env, tmp_path, moment, sig) -> None:
    """The scene_player too: during its imports (rclpy and the messages, before any handler
    of rclpy's) and while it publishes, exit status 0 within the limit, nothing left, no
    traceback. (Not earlier than 0.3 s: in the interpreter's own start-up, before the
    entry point runs, no code of ours can take the signal; as for the estimator's cases.)"""
    player = Installed([str(PLAYER), "--rate", "20"], env, tmp_path)
    if moment == "publishing":
        player.wait_for(lambda: "publishing SocNav1 scene" in player.output, 60, "publishing")
    else:
        time.sleep(moment)
    status, elapsed, left = player.stop(sig, group=False)
    assert_clean(f"{signal.Signals(sig).name} to the scene_player at {moment}", player, status,
                 elapsed, left)


@pytest.mark.slow
def test_many_stops(env, player, client, tmp_path) -> None:
    """`STOPS` stops at random moments, signals and targets (env SNGNN_STOPS to change)."""
    rng = random.Random(int(os.environ.get("SNGNN_STOPS_SEED", "25")))
    for _ in range(int(os.environ.get("SNGNN_STOPS", "6"))):
        event = rng.choice(["start", "inference", "maps", "maps", "service"])
        after = rng.uniform(0.0, 3.0 if event == "start" else 0.5)
        params = ["-p", "inference_process:=false"] if rng.random() < 0.2 else []
        if params and event == "inference":  # no inference process: during start-up
            event, after = "start", rng.uniform(1.0, 4.0)
        stop_at(env, tmp_path, client, Moment(event, after), rng.choice([INT, TERM]),
                rng.random() < 0.5, params)


def test_what_a_stop_leaves_half_built_reports_nothing_and_nothing_else_is_hidden() -> None:
    """A signal can land inside rclpy's executor constructor (rclpy.spin); its __del__ then
    fails on an attribute it never got. After the stop that is dropped; before it, every
    unraisable exception still reaches the hook."""
    from sngnn_ros.ros import entry

    seen = []
    hook = entry.quiet_after_stop(seen.append)
    assert not entry._STOP.is_set()
    hook("before the stop")
    assert seen == ["before the stop"]
    try:
        with pytest.raises(KeyboardInterrupt):
            entry.request_stop(signal.SIGINT, None)
        hook("an executor's __del__ after the stop")
        assert seen == ["before the stop"]
    finally:
        entry._STOP.clear()
