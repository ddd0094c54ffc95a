"""Packaging for sngnn_ros (ament_python).

Installed layout (colcon build, or ``pip install .`` into a venv):

* Python: ``sngnn_ros`` and ``sngnn_ros.msg_adapters`` (from the top-level folder
  ``msg_adapters/``, mapped into the package so no generic top-level module is
  installed into a shared site-packages).
* Data under ``share/sngnn_ros``: package.xml, ``models/`` (weights + model card,
  found at run time through the ament index), ``config/``, ``launch/``, ``scenes/``,
  ``msg/<package>/`` (the .msg files of tools/people_msgs, hri_msgs, vision_msgs, for
  ``sngnn bag`` reading bags that carry no definitions).
* ``sngnn_ros._gat_kernel``: a small C extension (csrc/gat_kernel.c, CPython
  API only): the engine's forward pass (features, matmuls, attention). It is
  optional: without a C compiler the package installs without it and the
  engine runs the same maths as PyTorch ops (about 4x slower; ``sngnn bench``
  says which is in use).
* ``sngnn_ros._grid_astar``: a second optional C extension (csrc/grid_astar.c): the
  benchmark planner's A* search; without it the same search runs in Python, path for
  path the same, far slower.
* Executables: ``sngnn`` (CLI), ``estimator`` (the node), ``scene_player``.
  setup.cfg sends them to ``lib/sngnn_ros`` for ``ros2 run``; a wheel install
  (pip) puts them in the environment's ``bin/``.
"""

from glob import glob

from setuptools import Extension, find_packages, setup

PACKAGE = "sngnn_ros"
#: the optional message packages whose definitions tools/ ships (for sngnn bag)
MESSAGE_PACKAGES = ("people_msgs", "hri_msgs", "vision_msgs")


def files(*patterns: str) -> list[str]:
    """Files matching the glob patterns, sorted (evaluated at build time)."""
    return sorted({p for pattern in patterns for p in glob(pattern)})


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"])
    + [f"{PACKAGE}.msg_adapters"]
    + [f"{PACKAGE}.msg_adapters.{p}" for p in find_packages("msg_adapters")],
    package_dir={f"{PACKAGE}.msg_adapters": "msg_adapters"},
    ext_modules=[
        Extension(
            f"{PACKAGE}._gat_kernel",
            [f"{PACKAGE}/csrc/gat_kernel.c"],
            depends=[f"{PACKAGE}/csrc/gat_forward.h"],  # included once per vector width
            extra_compile_args=["-O3", "-std=c11", "-ffp-contract=fast"],
            optional=True,  # no compiler: install without it (engine falls back to torch)
        ),
        Extension(
            f"{PACKAGE}._grid_astar",
            [f"{PACKAGE}/csrc/grid_astar.c"],
            # no contraction: the Python search it must equal rounds every step
            extra_compile_args=["-O2", "-std=c11", "-ffp-contract=off"],
            optional=True,  # no compiler: the benchmark's planner runs the same search in Python
        ),
    ],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/models", files("models/*.pt", "models/*.md", "models/*.json")),
        (f"share/{PACKAGE}/config", files("config/*.yaml", "config/*.rviz")),
        (f"share/{PACKAGE}/launch", files("launch/*.py")),
        (f"share/{PACKAGE}/scenes", files("scenes/*.json")),
        # message definitions `sngnn bag` falls back on for bags that carry none
        *((f"share/{PACKAGE}/msg/{pkg}", files(f"tools/{pkg}/msg/*.msg", f"tools/{pkg}/*.md"))
          for pkg in MESSAGE_PACKAGES),
    ],
    python_requires=">=3.11",
    # rclpy, the messages and torch come from ROS / tools/requirements.txt,
    # not from pip metadata (a bare `torch` requirement would pull a CUDA build).
    install_requires=["setuptools", "numpy"],
    extras_require={
        "test": ["pytest", "pytest-xdist", "ruff", "torch-geometric==2.8.1",
                 "colcon-common-extensions"],
        "viz": ["matplotlib"],
        # sngnn search / sngnn table (Optuna studies), never the node; psycopg (3) is the
        # PostgreSQL driver the pinned SQLAlchemy uses for postgresql:// and
        # postgresql+psycopg:// storage URLs (workers on several machines)
        "search": ["optuna", "psycopg[binary]"],
        # sngnn navigate (the closed-loop benchmarks' planner, the pool's progress bar),
        # never the node
        "bench": ["scikit-image", "tqdm"],
        # sngnn bag (recorded bags in, social costmaps out, without ROS), never the node
        "bag": ["rosbags==0.11.9", "tqdm"],
    },
    tests_require=["pytest"],
    maintainer="sngnn_ros maintainers",
    maintainer_email="sngnn-ros@example.com",
    description="Social compliance of robot poses from a graph attention network (SNGNN).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sngnn = sngnn_ros.cli:main",
            "estimator = sngnn_ros.ros.estimator_main:main",
            "scene_player = sngnn_ros.ros.player_main:main",
        ],
    },
)
