"""`sngnn`: the ROS-free command line — train, evaluate, benchmark, measure the adaptive
map's error, draw heat maps."""

from __future__ import annotations

import argparse
import os
import sys
import time
from importlib import import_module
from types import ModuleType

from . import __version__

# The subcommands, in the order `sngnn --help` lists them: each is the module
# sngnn_ros.commands.<name> (its HELP, add_arguments(parser) and run(args); see there).
COMMANDS = ("train", "search", "compare", "table", "evaluate", "bench", "accuracy", "heatmap",
            "interactions", "bounds", "soak", "orientation", "walkers", "navigate", "bag")


def command(name: str) -> ModuleType:
    """The module of subcommand `name` (imports only the standard library until it runs)."""
    return import_module(f"{__package__}.commands.{name}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sngnn", description=__doc__)
    p.add_argument("--version", action="version", version=f"sngnn_ros {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        cmd = command(name)
        own = getattr(cmd, "OWN_PARSER", False)  # it parses its own arguments: listed only
        sp = sub.add_parser(name, help=cmd.HELP, add_help=not own)
        if not own:
            cmd.add_arguments(sp)
        sp.set_defaults(func=cmd.run)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in COMMANDS and getattr(command(argv[0]), "OWN_PARSER", False):
        args = argparse.Namespace(func=command(argv[0]).run, rest=argv[1:])
    else:
        args = build_parser().parse_args(argv)
    args.argv = argv
    t0 = time.monotonic()
    rc = args.func(args)
    if os.environ.get("SNGNN_VERBOSE"):
        print(f"({time.monotonic() - t0:.1f}s)", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
