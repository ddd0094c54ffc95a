"""Defaults of `sngnn search` / `sngnn table` that the command line needs without Optuna.

(`sngnn --help` and every other command work where the `search` extra, Optuna,
is not installed.)
"""

from __future__ import annotations

DEFAULT_STORAGE = "sqlite:///docs/architectures.db"  # beside docs/architectures.md
DEFAULT_STUDY = "sngnn"
PRUNER_NAMES = ("none", "median", "percentile25", "halving", "hyperband")
DEFAULT_PRUNER = "halving"  # chosen by `sngnn table --pruners` (docs/architectures.md, Pruning)
SAMPLERS = ("paired", "tpe")
NEEDS_OPTUNA = ("sngnn search and sngnn table need Optuna, the `search` extra: "
                "pip install 'sngnn_ros[search]' (tools/bootstrap installs it)")
