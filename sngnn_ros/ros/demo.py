"""The demo: estimator + scene player as real processes, the costmap drawn in the terminal.

    python -m sngnn_ros.ros.demo [--once] [--timeout S] [--latency N] [FILE] [--index N]

Starts the installed ``estimator`` and ``scene_player`` executables (found
next to this Python interpreter, e.g. ``.venv/bin``) on an isolated ROS
domain, subscribes to ``social_costmap`` and ``compliance`` and prints, for
every new map: the compliance score at the robot's pose, the grid geometry,
an ASCII rendering of the costmap (downsampled; darker = costlier, ``?``
unknown / outside the room, ``P`` people, the robot as an arrow ``> ^ < v``
along its heading) and the input-to-costmap latency (the map's stamp is the
stamp of the newest input used, so the latency runs from the player stamping
its messages to this process receiving the map).

``--once`` exits 0 after the first map; ``--latency N`` collects N maps and
prints the median and 95th percentile of that latency. Exits 1 with a message
when no map arrives within ``--timeout`` seconds.

The scene is SocNav1 data (Manso, Bachiller, Núñez, Calderita, Faria; CC BY 4.0).
"""

from __future__ import annotations

import argparse
import collections
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry

SHADES = " .:-=+*#%@"  # cost 0 .. 100
UNKNOWN_CHAR = "?"
PERSON_CHAR = "P"
ROBOT_CHARS = ">^<v"  # robot heading: +x, +y, -x, -y


def render_ascii(grid: GridGeometry, cost: NDArray[np.int8],
                 people: Sequence[tuple[float, float]] = (),
                 robot: tuple[float, float, float] | None = None,
                 max_cols: int = 64) -> list[str]:
    """The costmap as text lines, top line = highest y (x to the right, y up).

    Each character covers a block of cells (twice as tall as wide, as a
    terminal character is): its shade is the highest known cost in the block,
    ``?`` when the whole block is unknown (-1).
    """
    h, w = cost.shape
    step = max(1, math.ceil(w / max(1, max_cols)))
    sy = 2 * step
    rows = math.ceil(h / sy)
    cols = math.ceil(w / step)
    chars = [[UNKNOWN_CHAR] * cols for _ in range(rows)]
    for r in range(rows):
        for c in range(cols):
            block = cost[r * sy:(r + 1) * sy, c * step:(c + 1) * step]
            known = block[block >= 0]
            if known.size:
                level = int(round(float(known.max()) / 100.0 * (len(SHADES) - 1)))
                chars[r][c] = SHADES[min(max(level, 0), len(SHADES) - 1)]

    def mark(x: float, y: float, ch: str) -> None:
        cell = grid.cell_of(x, y)
        if cell is not None:
            chars[cell[0] // sy][cell[1] // step] = ch

    for x, y in people:
        mark(x, y, PERSON_CHAR)
    if robot is not None:
        quadrant = int(round(robot[2] / (math.pi / 2))) % 4
        mark(robot[0], robot[1], ROBOT_CHARS[quadrant])
    return ["".join(line) for line in reversed(chars)]


def find_executable(name: str) -> Path | None:
    """The installed console script `name`: next to sys.executable, or in lib/sngnn_ros."""
    for d in (Path(sys.executable).parent, Path(sys.prefix) / "lib" / "sngnn_ros"):
        p = d / name
        if p.is_file() and os.access(p, os.X_OK):
            return p
    found = shutil.which(name)
    return Path(found) if found else None


class _Child:
    """A child process whose output is kept (last lines) for error messages."""

    def __init__(self, name: str, cmd: list[str], env: dict[str, str]) -> None:
        self.name = name
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self.lines: collections.deque[str] = collections.deque(maxlen=40)
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def tail(self) -> str:
        return "\n".join(f"  [{self.name}] {ln}" for ln in self.lines)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m sngnn_ros.ros.demo",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("scene_file", nargs="?", help="SocNav1 JSON-lines file (default: bundled)")
    ap.add_argument("--index", type=int, default=0, help="scene (line) of the file")
    ap.add_argument("--once", action="store_true", help="exit 0 after the first map")
    ap.add_argument("--latency", type=int, metavar="N",
                    help="measure input-to-costmap latency over N maps and exit")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds to wait for the first map (default 60)")
    ap.add_argument("--rate", type=float, default=2.0, help="scene player rate [Hz]")
    ap.add_argument("--cols", type=int, default=64, help="width of the drawing in characters")
    ap.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                    help="estimator parameter, e.g. -p resolution:=0.2 (repeatable)")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(argv)
    exes = {n: find_executable(n) for n in ("estimator", "scene_player")}
    missing = [n for n, p in exes.items() if p is None]
    if missing:
        print(f"demo: cannot find the installed executable(s) {', '.join(missing)} next to "
              f"{sys.executable}; install the package first (tools/bootstrap)", file=sys.stderr)
        return 2
    env = _isolated_env()
    player_cmd = [str(exes["scene_player"]), "--index", str(args.index), "--rate", str(args.rate)]
    if args.scene_file:
        player_cmd.insert(1, args.scene_file)
    # markers on, for config/sngnn.rviz; later -p arguments override it
    est_cmd = [str(exes["estimator"]), "--ros-args", "-p", "markers:=true"]
    est_cmd += [a for p in args.param for a in ("-p", p)]

    # rclpy and the messages only now: `--help` and the checks above need no ROS.
    import rclpy
    from rclpy.executors import ExternalShutdownException

    print(f"demo: ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; starting {' '.join(est_cmd)} and "
          f"{' '.join(player_cmd)}", flush=True)
    children = [_Child("estimator", est_cmd, env), _Child("scene_player", player_cmd, env)]
    rclpy.init(args=[])
    view = _View(rclpy.create_node("sngnn_demo"))
    latencies: list[float] = []
    status = 0
    try:
        status = _watch(view, children, args, latencies)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        view.node.destroy_node()
        rclpy.try_shutdown()
        for c in children:
            c.stop()
    if args.latency is not None and status == 0 and latencies:
        lat = np.asarray(latencies[1:] or latencies)  # the first map waits for discovery
        print(f"input-to-costmap latency over {len(lat)} maps: median {np.median(lat):.0f} ms, "
              f"p95 {np.percentile(lat, 95):.0f} ms, max {lat.max():.0f} ms")
    return status


def _isolated_env() -> dict[str, str]:
    """The children's environment (a random ROS domain on localhost unless one is set, this
    install's ament prefix, unbuffered output); the domain is this process's too."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(0, 101)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)  # find share/sngnn_ros of this install
    env["PYTHONUNBUFFERED"] = "1"
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                          "AMENT_PREFIX_PATH")})
    return env


class _View:
    """The demo's node: the costmaps as they arrive, and the score, the people and the robot
    as last received."""

    def __init__(self, node: object) -> None:
        from geometry_msgs.msg import PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from std_msgs.msg import Float32

        from .node import COMPLIANCE_QOS, INPUT_QOS, MAP_QOS

        self.node = node
        self.people: list[tuple[float, float]] = []
        self.robot: tuple[float, float, float] | None = None
        self.compliance: float | None = None
        self.maps: collections.deque[tuple[object, int]] = collections.deque()
        node.create_subscription(OccupancyGrid, "social_costmap",
                                 lambda m: self.maps.append((m, time.time_ns())), MAP_QOS)
        node.create_subscription(Float32, "compliance",
                                 lambda m: setattr(self, "compliance", m.data), COMPLIANCE_QOS)
        node.create_subscription(PoseArray, "people", self._on_people, INPUT_QOS)
        node.create_subscription(PoseStamped, "robot_pose", self._on_robot, INPUT_QOS)

    def _on_people(self, msg: object) -> None:
        from sngnn_ros.msg_adapters import AdapterError, pose_array_to_entities

        try:
            self.people = [(e.x, e.y) for e in pose_array_to_entities(msg, "people").value]
        except AdapterError:
            pass

    def _on_robot(self, msg: object) -> None:
        from sngnn_ros.msg_adapters import AdapterError, pose_stamped_to_xyyaw

        try:
            self.robot = pose_stamped_to_xyyaw(msg, "robot_pose").value
        except AdapterError:
            pass

    def settle(self, seconds: float) -> None:
        """Spin until the score and the robot have come (they have topics of their own)."""
        import rclpy

        settle = time.monotonic() + seconds
        while (self.compliance is None or self.robot is None) and time.monotonic() < settle:
            rclpy.spin_once(self.node, timeout_sec=0.05)


def _watch(view: _View, children: list[_Child], args: argparse.Namespace,
           latencies: list[float]) -> int:
    """Show every map (or, --latency, its latency) until --once, N maps, a child's death or
    no first map by --timeout; each map's latency appended to `latencies`; the exit status."""
    import rclpy

    from sngnn_ros.msg_adapters import occupancy_grid_to_cost, stamp_to_ns

    deadline = time.monotonic() + args.timeout
    clear = sys.stdout.isatty() and not args.once and args.latency is None
    while True:
        rclpy.spin_once(view.node, timeout_sec=0.1)
        dead = [c for c in children if c.proc.poll() is not None]
        if dead:
            c = dead[0]
            print(f"demo: {c.name} exited with status {c.proc.returncode}:\n{c.tail()}",
                  file=sys.stderr)
            return 1
        if not view.maps:
            if not latencies and time.monotonic() > deadline:
                print(f"demo: no costmap within {args.timeout:g} s. Output so far:\n"
                      + "\n".join(c.tail() for c in children), file=sys.stderr)
                return 1
            continue
        msg, received = view.maps.popleft()
        if args.latency is None:
            view.settle(3.0)  # DDS discovery of the inputs can lag the map
        grid, cost = occupancy_grid_to_cost(msg)
        latency_ms = (received - stamp_to_ns(msg.header.stamp)) * 1e-6
        latencies.append(latency_ms)
        if args.latency is not None:
            print(f"map {len(latencies)}/{args.latency}: latency {latency_ms:.0f} ms",
                  flush=True)
            if len(latencies) >= args.latency:
                return 0
            continue
        if clear:
            sys.stdout.write("\x1b[H\x1b[2J")
        print("\n".join(_frame(view, msg, grid, cost, latency_ms, args.cols)), flush=True)
        if args.once:
            return 0


def _frame(view: _View, msg: object, grid: GridGeometry, cost: NDArray[np.int8],
           latency_ms: float, cols: int) -> list[str]:
    """One map as the demo prints it: the score, the grid, the latency, the legend, the map."""
    comp = view.compliance
    here = grid.cell_of(view.robot[0], view.robot[1]) if view.robot is not None else None
    at = f" (its cell's cost {int(cost[here])})" if here is not None else ""
    return [
        f"social_costmap: {grid.width} x {grid.height} cells at {grid.resolution:g} m, "
        f"origin ({grid.origin_x:.2f}, {grid.origin_y:.2f}) in '{msg.header.frame_id}' "
        "(x right, y up)",
        "compliance at the robot pose: " + (f"{comp:.3f}{at}" if comp is not None else "n/a"),
        f"input-to-costmap latency: {latency_ms:.0f} ms",
        f"legend: cost 0 '{SHADES[0]}' .. 100 '{SHADES[-1]}', '{UNKNOWN_CHAR}' unknown, "
        f"'{PERSON_CHAR}' person, {'/'.join(ROBOT_CHARS)} robot",
        *render_ascii(grid, cost, view.people, view.robot, cols),
    ]


if __name__ == "__main__":
    raise SystemExit(main())
