"""`sngnn soak`: the installed estimator node under sustained input load (needs rclpy).

The soak parses its own arguments (`sngnn_ros.ros.soak.add_arguments`, loaded only when
it runs, so that ``sngnn --help`` needs no ROS): everything after ``soak`` is handed to it.
"""

from __future__ import annotations

import argparse
import sys

HELP = ("the installed estimator node under sustained input load: map rate, latency, service "
        "time, CPU, memory (needs rclpy)")
OWN_PARSER = True  # no add_arguments here: `run` hands ``args.rest`` to the soak's parser


def run(args: argparse.Namespace) -> int:
    try:
        from ..ros.soak import main as soak_main
    except ImportError as exc:
        print(f"sngnn soak needs rclpy and the sngnn_interfaces package: {exc}", file=sys.stderr)
        return 2
    return soak_main(args.rest)
