"""`sngnn navigate --ros`'s side of this process: start the replay through ROS
(`sngnn_ros.ros.navigate_replay`) in a process of its own, with people_msgs on its paths, and
report it against the in-process run (`sngnn_ros.offline.navigate.agreement`).

A process of its own because people_msgs is not on PyPI: an install prefix of it
(``--people-msgs``, e.g. tools/build_people_msgs's) must be on PYTHONPATH and
LD_LIBRARY_PATH when the process starts (rosidl finds a message's type support through
LD_LIBRARY_PATH), and the estimator the replay starts inherits them; this process, which
imports no ROS, is left as it is.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["overlay_env", "replay", "report"]


def overlay_env(prefix: str | None, env: dict[str, str] | None = None) -> dict[str, str]:
    """`env` (default: this process's) with the install `prefix` first on PYTHONPATH,
    LD_LIBRARY_PATH and AMENT_PREFIX_PATH (unchanged without a prefix)."""
    env = dict(os.environ if env is None else env)
    if not prefix:
        return env
    root = Path(prefix).resolve()
    site = root / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    if not (site / "people_msgs").is_dir():
        raise ValueError(f"--people-msgs {prefix}: no people_msgs in {site} (bash "
                         "tools/build_people_msgs builds one and prints its prefix)")
    for key, value in (("PYTHONPATH", site), ("LD_LIBRARY_PATH", root / "lib"),
                       ("AMENT_PREFIX_PATH", root)):
        old = env.get(key, sys.prefix if key == "AMENT_PREFIX_PATH" else "")
        env[key] = f"{value}{os.pathsep}{old}" if old else str(value)
    return env


def replay(args: argparse.Namespace) -> dict[str, Any] | None:
    """The replay's result (`run_replay`); None when it failed (its message printed)."""
    from .navigate import parse_shard

    spec = {"data": args.data, "scenes": args.scenes, "layer": args.layer[0],
            "factors": args.factors, "episodes": args.episodes,
            "shard": parse_shard(args.shard), "rest": args.rest, "rate_hz": args.rate_hz,
            "kinds": list(args.kinds or ()), "search": args.search}
    env = overlay_env(args.people_msgs)
    with tempfile.TemporaryDirectory(prefix="sngnn_navigate_ros_") as tmp:
        out = Path(tmp) / "replay.json"
        # -P: the working directory first on sys.path would let a source tree shadow the
        # installed package
        rc = subprocess.call([sys.executable, "-P", "-m", "sngnn_ros.ros.navigate_replay",
                              json.dumps(spec), str(out)], env=env)
        if rc != 0 or not out.is_file():
            print(f"sngnn navigate --ros: the replay through ROS failed (exit status {rc})",
                  file=sys.stderr)
            return None
        return json.loads(out.read_text(encoding="utf-8"))


def report(result: dict[str, Any]) -> str:
    """The agreement tables (one per factor) and the map's latency of a --ros result."""
    from ..offline.navigate.agreement import (
        COMPARED,
        ROOM_COMPARED,
        agreement,
        format_agreement,
        format_means,
    )
    from ..ros.navigate_replay import LATENCY_METRICS

    compared = ROOM_COMPARED if "scenes" in result else COMPARED

    ros_layer = next(name for name in result["layers"] if name.endswith(" (ros)"))
    offline = ros_layer[:-len(" (ros)")]
    parts = [f"\nthrough ROS ({result['ros']['seconds']:.0f} s; the estimator with "
             + " ".join(result["ros"]["node_params"]) + "):"]
    for w in result["factors"]:
        rows = agreement(result["records"], offline, ros_layer, w, compared)
        agree = sum(r["agree"] for r in rows)
        parts += [f"\nfactor {w:g}: in process vs through ROS, mean [bootstrap 95 %] over the "
                  f"same episodes; difference = ROS - in process, per episode; {agree} of "
                  f"{len(rows)} metrics agree (each mean within the other's interval)",
                  format_agreement(rows, offline, ros_layer),
                  "the map through ROS, per run:",
                  format_means(result["records"], ros_layer, w, LATENCY_METRICS)]
    return "\n".join(parts)
