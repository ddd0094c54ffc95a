"""Shared test set-up.

Tests import the *installed* package (tools/test: .venv/bin/pytest with
--import-mode=importlib). When a developer runs them against the source tree
instead (PYTHONPATH=<repo>), `msg_adapters/` is not inside `sngnn_ros/`: map
it the way setup.py's package_dir does, so `sngnn_ros.msg_adapters` imports.
"""

from __future__ import annotations

from pathlib import Path

import sngnn_ros

_REPO = Path(__file__).resolve().parents[1]
if Path(sngnn_ros.__file__).resolve().parent == _REPO / "sngnn_ros":
    if str(_REPO) not in sngnn_ros.__path__:
        sngnn_ros.__path__.append(str(_REPO))  # sngnn_ros.msg_adapters -> <repo>/msg_adapters
