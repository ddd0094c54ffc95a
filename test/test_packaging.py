"""Packaging: package.xml, the installed layout, executables and a colcon build.

Run through tools/test: it installs the package (non-editable) into .venv and runs
.venv/bin/pytest, so ``sys.prefix`` below is that venv.
"""

from __future__ import annotations

import ast
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import textwrap
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)
# console script -> module whose main() it runs
EXECUTABLES = {
    "sngnn": "sngnn_ros.cli",
    "estimator": "sngnn_ros.ros.estimator_main",
    "scene_player": "sngnn_ros.ros.player_main",
}
# Folders that make up the ament_python package (copied into a colcon workspace).
PACKAGE_ITEMS = (
    "package.xml",
    "setup.py",
    "setup.cfg",
    "resource",
    "sngnn_ros",
    "msg_adapters",
    "models",
    "config",
    "launch",
    "scenes",
)
# Non-ROS imports that need a rosdep key in package.xml.
PYTHON_KEYS = {"numpy": "python3-numpy", "torch": "python3-pytorch-pip"}


def _package_xml() -> ET.Element:
    return ET.parse(REPO / "package.xml").getroot()


def _imported_top_level_modules(*folders: str) -> dict[str, set[str]]:
    """Absolute imports under the folders: top-level module -> files importing it."""
    found: dict[str, set[str]] = {}
    for folder in folders:
        for path in sorted((REPO / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    rel = str(path.relative_to(REPO))
                    found.setdefault(name.split(".")[0], set()).add(rel)
    return found


def _ament_packages() -> set[str]:
    """Names of the ROS packages registered in the ament index of this environment."""
    prefixes = [
        PREFIX,
        *map(Path, filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(":"))),
    ]
    names: set[str] = set()
    for prefix in prefixes:
        index = prefix / "share" / "ament_index" / "resource_index" / "packages"
        if index.is_dir():
            names.update(p.name for p in index.iterdir())
    return names


def _is_ros_package(name: str, ament: set[str]) -> bool:
    return (
        name in ament
        or name in {"rclpy", "ament_index_python", "launch", "launch_ros", "tf2_ros"}
        or name.endswith(("_msgs", "_srvs", "_interfaces"))
    )


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in {"PYTHONPATH", "PYTHONSAFEPATH"}}
    env.update(extra)
    return env


# --- package.xml -------------------------------------------------------------


def test_package_xml_is_valid_format3_ament_python() -> None:
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(REPO / "package.xml"))  # validates, e.g. the e-mail
    assert pkg.name == "sngnn_ros"
    assert pkg.package_format == 3
    assert pkg.get_build_type() == "ament_python"
    assert _package_xml().get("format") == "3"


def test_package_xml_declares_every_imported_ros_package() -> None:
    root = _package_xml()
    declared = {e.text.strip() for e in root.iter() if e.tag in {"exec_depend", "depend"}}
    ament = _ament_packages()
    imports = _imported_top_level_modules("sngnn_ros", "msg_adapters")
    assert imports, "no Python sources found under sngnn_ros/ and msg_adapters/"
    missing = {}
    for module, files in imports.items():
        key = PYTHON_KEYS.get(module) or (module if _is_ros_package(module, ament) else None)
        if key and module != "sngnn_ros" and key not in declared:
            missing[key] = sorted(files)
    assert not missing, f"package.xml lacks <exec_depend> for (key: importing files): {missing}"


def test_setup_extras_are_in_the_bootstrap_requirements() -> None:
    """tools/bootstrap installs tools/requirements.txt; it must cover the extras."""
    tree = ast.parse((REPO / "setup.py").read_text())
    extras = next(
        ast.literal_eval(kw.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup"
        for kw in node.keywords
        if kw.arg == "extras_require"
    )

    def norm(req: str) -> str:
        return re.sub(r"[-_.]+", "-", req.split("#")[0].strip().lower())

    lines = (REPO / "tools" / "requirements.txt").read_text().splitlines()
    wanted = {norm(line) for line in lines if norm(line)}
    missing = [req for reqs in extras.values() for req in reqs if norm(req) not in wanted]
    assert not missing, f"extras not in tools/requirements.txt: {missing}"


# --- installed layout ----------------------------------------------------------


def test_installed_package_layout(tmp_path: Path) -> None:
    """The venv has sngnn_ros.msg_adapters, but no top-level msg_adapters / models."""
    probe = textwrap.dedent(
        """
        import importlib.util, json
        out = {}
        for name in ("sngnn_ros", "sngnn_ros.msg_adapters", "msg_adapters", "models",
                     "sngnn_ros._gat_kernel", "sngnn_ros._grid_astar"):
            spec = importlib.util.find_spec(name)
            out[name] = spec.origin if spec else None
        print(json.dumps(out))
        """
    )
    # -P and a neutral cwd: nothing from the source tree may be on sys.path.
    proc = subprocess.run(
        [str(PREFIX / "bin" / "python"), "-P", "-c", probe],
        cwd=tmp_path,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    origins = json.loads(proc.stdout.strip().splitlines()[-1])
    site = Path(origins["sngnn_ros"] or "").parent.parent
    assert origins["sngnn_ros"] and Path(origins["sngnn_ros"]).is_relative_to(PREFIX), (
        f"sngnn_ros is not imported from the venv {PREFIX}: {origins}"
    )
    assert origins["sngnn_ros.msg_adapters"] == str(
        site / "sngnn_ros" / "msg_adapters" / "__init__.py"
    ), origins
    assert origins["msg_adapters"] is None, "a top-level msg_adapters module is installed"
    assert origins["models"] is None, "a top-level models module is installed"
    if _have_c_compiler():
        assert origins["sngnn_ros._gat_kernel"], "the engine's C kernel was not built"
        assert origins["sngnn_ros._grid_astar"], "the planner's C search was not built"


def _have_c_compiler() -> bool:
    """The compiler setuptools builds extensions with is on PATH (then the kernel must build)."""
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(cc) is not None


def test_installed_share_files() -> None:
    share = PREFIX / "share" / "sngnn_ros"
    assert (PREFIX / "share/ament_index/resource_index/packages/sngnn_ros").is_file()
    assert (share / "package.xml").is_file()
    for folder, patterns in {
        "models": ("*.pt", "*.md", "*.json"),
        "config": ("*.yaml", "*.rviz"),
        "launch": ("*.py",),
        "scenes": ("*.json",),
    }.items():
        for pattern in patterns:
            for src in (REPO / folder).glob(pattern):
                assert (share / folder / src.name).is_file(), f"{src.name} not in {share / folder}"


def test_interfaces_import_without_sourcing(tmp_path: Path) -> None:
    code = (
        "from sngnn_interfaces.srv import GetCompliance\n"
        "r = GetCompliance.Response(compliance=[0.25], costs=[75.0])\n"
        "assert list(GetCompliance.Request().poses) == []\n"
        "print(r.costs[0])\n"
    )
    env = _clean_env()
    env.pop("LD_LIBRARY_PATH", None)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.run(
        [str(PREFIX / "bin" / "python"), "-P", "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "75.0"


@pytest.mark.parametrize("name", EXECUTABLES)
def test_console_scripts_installed(name: str) -> None:
    exe = PREFIX / "bin" / name
    assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing"
    assert f"from {EXECUTABLES[name]} import main" in exe.read_text()


def test_cli_help_runs(tmp_path: Path) -> None:
    proc = subprocess.run(
        [str(PREFIX / "bin" / "sngnn"), "--help"],
        cwd=tmp_path,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()


# --- colcon build in a scratch workspace ----------------------------------------


@pytest.fixture(scope="module")
def colcon_ws(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Copy the package + sngnn_interfaces into ws/src and colcon-build them."""
    colcon = PREFIX / "bin" / "colcon"
    if not colcon.is_file():
        pytest.fail("colcon not installed in the venv (extras 'test'; run tools/bootstrap)")
    ws = tmp_path_factory.mktemp("colcon_ws")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    dst = ws / "src" / "sngnn_ros"
    dst.mkdir(parents=True)
    for item in PACKAGE_ITEMS:
        src = REPO / item
        if src.is_dir():
            shutil.copytree(src, dst / item, ignore=ignore)
        elif src.is_file():
            shutil.copy2(src, dst / item)
    shutil.copytree(REPO / "sngnn_interfaces", ws / "src" / "sngnn_interfaces", ignore=ignore)
    env = _clean_env(
        CMAKE_PREFIX_PATH=str(PREFIX),
        AMENT_PREFIX_PATH=str(PREFIX),
        PATH=f"{PREFIX / 'bin'}:{os.environ.get('PATH', '/usr/bin:/bin')}",
    )
    proc = subprocess.run(
        [
            str(colcon),
            "build",
            "--base-paths",
            "src/sngnn_ros",
            "src/sngnn_interfaces",
            "--event-handlers",
            "console_cohesion+",
            "--cmake-args",
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={PREFIX}/bin/python",
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, (
        f"colcon build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    )
    return ws


def _sourced(ws: Path, command: str) -> list[str]:
    # colcon's setup scripts break under `set -u`; plain bash -c is fine.
    return ["bash", "-c", f"source install/setup.bash && exec {command}"]


@pytest.mark.slow
def test_colcon_build_installs_ros2_run_layout(colcon_ws: Path) -> None:
    install = colcon_ws / "install" / "sngnn_ros"
    for name in EXECUTABLES:
        exe = install / "lib" / "sngnn_ros" / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing"
    assert (install / "share" / "sngnn_ros" / "models").is_dir()
    assert (install / "share" / "sngnn_ros" / "package.xml").is_file()
    if _have_c_compiler():  # colcon builds the engine's C extension too
        assert list(install.glob("lib/python*/site-packages/sngnn_ros/_gat_kernel*.so"))
    proc = subprocess.run(
        _sourced(colcon_ws, "install/sngnn_ros/lib/sngnn_ros/sngnn --help"),
        cwd=colcon_ws,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr


@pytest.mark.slow
@pytest.mark.ros
def test_colcon_installed_estimator_starts_and_stops_on_sigint(colcon_ws: Path) -> None:
    env = _clean_env(RCUTILS_LOGGING_BUFFERED_STREAM="1", PYTHONUNBUFFERED="1")
    cmd = _sourced(
        colcon_ws,
        "install/sngnn_ros/lib/sngnn_ros/estimator"
        " --ros-args -r __node:=packaging_test_estimator -p use_sim_time:=false",
    )
    proc = subprocess.Popen(
        cmd,
        cwd=colcon_ws,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    lines: queue.Queue[str] = queue.Queue()
    log: list[str] = []

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)

    threading.Thread(target=pump, daemon=True).start()
    try:
        deadline = time.monotonic() + 15.0
        ready = False
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                line = lines.get(timeout=0.2)
            except queue.Empty:
                continue
            log.append(line)
            if re.search(r"\bready\b", line, re.IGNORECASE):
                ready = True
                time.sleep(1.0)  # let it get from "ready" into spin()
                break
        assert proc.poll() is None, f"estimator died (rc={proc.returncode}):\n{''.join(log)}"
        # `exec` in the bash command: the signal reaches the node process itself.
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=15)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    time.sleep(0.2)
    while not lines.empty():
        log.append(lines.get())
    output = "".join(log)
    assert rc == 0, f"estimator exited with {rc} on SIGINT:\n{output}"
    assert "Traceback" not in output, output
    # Not logging "ready" is fine as long as it stayed up for the whole 15 s.
    assert ready or time.monotonic() >= deadline, output
