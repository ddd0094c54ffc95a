"""Shared test set-up.

Tests import the *installed* package (tools/test: .venv/bin/pytest with
--import-mode=importlib). When a developer runs them against the source tree
instead (PYTHONPATH=<repo>), `msg_adapters/` is not inside `sngnn_ros/`: map
it the way setup.py's package_dir does, so `sngnn_ros.msg_adapters` imports.

One section per area; add yours in a section of its own.
"""

from __future__ import annotations

import os
import random
import sys
from pathlib import Path

import pytest

import sngnn_ros
from sngnn_ros.core.resources import DEFAULT_MODEL, ResourceError, find_resource
from sngnn_ros.core.scene import LabelledScene, read_socnav1

# ============================================================ parallel runs (pytest-xdist)
# tools/test runs the suite on several worker processes. Each gets a DDS domain of its
# own, set before any test initialises rclpy (child processes inherit it), so nodes of
# tests running side by side never see each other's topics.
# Tests take their domains from `harness.ros_domain()`; without a ROS_DOMAIN_ID
# (pytest run by hand) the base is drawn at random, away from other runs on the machine.
_XDIST_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
_base = os.environ.get("ROS_DOMAIN_ID", "")
_base = int(_base) if _base.isdigit() else random.randrange(102)
if _XDIST_WORKER.startswith("gw"):
    _base += int(_XDIST_WORKER[2:])
os.environ["ROS_DOMAIN_ID"] = str(_base % 102)


# ============================================================ source-tree runs (node / adapters)
_REPO = Path(__file__).resolve().parents[1]
if Path(sngnn_ros.__file__).resolve().parent == _REPO / "sngnn_ros":
    if str(_REPO) not in sngnn_ros.__path__:
        sngnn_ros.__path__.append(str(_REPO))  # sngnn_ros.msg_adapters -> <repo>/msg_adapters


# ============================================================ data and models (core)
TEST_DATA = Path(__file__).resolve().parent / "data"
# SocNav1 (Manso, Bachiller, Núñez, Calderita, Faria; CC BY 4.0): a 60-line
# fixture that is always there (test/data/README.md), and the full splits,
# which only some machines have (tests using them are marked `dataset`).


@pytest.fixture(scope="session")
def fixture_path() -> Path:
    """test/data/socnav1_fixture.json: 60 SocNav1 lines (dev and training, see its README)."""
    return TEST_DATA / "socnav1_fixture.json"


@pytest.fixture(scope="session")
def _fixture_scenes_cache(fixture_path: Path) -> tuple[LabelledScene, ...]:
    return tuple(read_socnav1(fixture_path))


@pytest.fixture
def fixture_scenes(_fixture_scenes_cache: tuple[LabelledScene, ...]) -> list[LabelledScene]:
    """`read_socnav1` of the fixture (a fresh list per test; the scenes are immutable)."""
    return list(_fixture_scenes_cache)


@pytest.fixture(scope="session")
def socnav_dir() -> Path:
    """The SocNav1 splits: $SNGNN_DATA, else ../shared/socnav1 beside the repository.

    Skips the test when they are absent; tests using this fixture get the
    `dataset` marker automatically (see `pytest_collection_modifyitems`).
    """
    env = os.environ.get("SNGNN_DATA")
    path = Path(env) if env else _REPO.parent / "shared" / "socnav1"
    needed = ("socnav_training.json", "socnav_dev.json")
    if not all((path / name).is_file() for name in needed):
        pytest.skip(f"SocNav1 data set not found in {path} (set SNGNN_DATA)")
    return path


@pytest.fixture(scope="session")
def shipped_model_path() -> Path:
    """The GAT checkpoint installed with the package (share/sngnn_ros/models)."""
    try:
        return find_resource("models", DEFAULT_MODEL)
    except ResourceError as exc:
        pytest.skip(f"shipped model not installed: {exc}")


# Modules whose tests train models, start the installed executables or inference
# processes, or build with colcon: all `slow` (tools/test --quick leaves them out).
SLOW_MODULES = frozenset({"test_cli.py", "test_compare.py", "test_executables.py",
                          "test_packaging.py", "test_reproducible.py", "test_scorer.py",
                          "test_search.py", "test_search_pg.py", "test_stop.py",
                          "test_service_bound.py"})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test that uses `socnav_dir` as `dataset` (deselect with -m "not dataset")
    and every test of `SLOW_MODULES` as `slow`."""
    for item in items:
        if "socnav_dir" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.dataset)
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)


# ============================================================ stand-ins (packages not on PyPI)
# test/standins.py: people_msgs, hri_msgs, vision_msgs and tf2_ros with exactly the
# real fields / API. Tests `import standins`; with --import-mode=importlib the
# test folder is not on sys.path by itself.
if str(TEST_DATA.parent) not in sys.path:
    sys.path.insert(0, str(TEST_DATA.parent))


# ============================================================ no process left behind
# test/reaper.py: an interrupted run (SIGINT, SIGTERM) leaves no estimator, player,
# worker or server running; its hooks are this conftest's.
from reaper import pytest_configure, pytest_unconfigure  # noqa: E402, F401
