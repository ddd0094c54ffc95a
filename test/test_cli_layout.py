"""The `sngnn` command line's layout: one module per command, found by cli.COMMANDS.

The help of `sngnn` and of every subcommand is what it was before the commands were
split into modules (golden text in test/data/cli_help/, captured from the single-file
cli.py at 80 columns), and building the parser or asking any command for its help
imports neither torch nor ROS.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sngnn_ros.cli import COMMANDS, build_parser, command, main

GOLDEN = Path(__file__).parent / "data" / "cli_help"


def _help(argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 0
    return out.getvalue()


def test_every_command_has_its_golden_help():
    """One golden file per command and one for `sngnn --help`: none missing, none stale."""
    assert sorted(p.stem for p in GOLDEN.glob("*.txt")) == sorted([*COMMANDS, "sngnn"])


@pytest.mark.parametrize("name", ["sngnn", *COMMANDS])
def test_help_is_unchanged(name, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal's width
    argv = ["--help"] if name == "sngnn" else [name, "--help"]
    assert _help(argv) == (GOLDEN / f"{name}.txt").read_text(encoding="utf-8")


def test_every_command_module_has_help_flags_and_handler():
    for name in COMMANDS:
        cmd = command(name)
        assert cmd.HELP and callable(cmd.run), name
        assert getattr(cmd, "OWN_PARSER", False) or callable(cmd.add_arguments), name


def test_a_command_reads_its_own_flags():
    """The registry hands each subparser to its module: flags land on the handler's args."""
    args = build_parser().parse_args(["bench", "--adaptive", "--tolerance", "0.5"])
    assert args.func is command("bench").run and args.adaptive and args.tolerance == 0.5
    args = build_parser().parse_args(["evaluate", "--data", "x.json", "--model", "a", "b"])
    assert args.func is command("evaluate").run and args.model == ["a", "b"]


def test_soak_gets_every_argument_after_its_name(monkeypatch):
    """`sngnn soak ...` goes to the soak's own parser untouched (its flags are not the
    top-level parser's)."""
    seen = []

    def run(args):
        seen.append(args.rest)
        return 7

    monkeypatch.setattr(command("soak"), "run", run)
    assert main(["soak", "--still", "-p", "rate_hz:=10.0"]) == 7
    assert seen == [["--still", "-p", "rate_hz:=10.0"]]


def test_help_imports_neither_torch_nor_ros(tmp_path):
    """Building the parser and every command's --help, in a fresh interpreter, leave torch,
    rclpy, any message package, Optuna and scikit-image unimported (`sngnn --help` stays fast)."""
    code = (
        "import contextlib, io, json, sys\n"
        "from sngnn_ros.cli import COMMANDS, build_parser, main\n"
        "build_parser()\n"
        "for argv in (['--help'], *([c, '--help'] for c in COMMANDS)):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(list(argv))\n"
        "heavy = ('torch', 'rclpy', 'optuna', 'sngnn_interfaces', 'skimage')\n"
        "tops = {m.split('.')[0] for m in sys.modules}\n"
        "print(json.dumps(sorted(t for t in tops if t in heavy or t.endswith('_msgs'))))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)  # not the repo: the installed package
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1]) == []
