"""Defaults of `sngnn search` / `sngnn table` that the command line needs without Optuna.

(`sngnn --help` and every other command work where the `search` extra, Optuna,
is not installed.)
"""

from __future__ import annotations

import re

DEFAULT_STORAGE = "sqlite:///docs/architectures.db"  # beside docs/architectures.md
DEFAULT_STUDY = "sngnn"
PRUNER_NAMES = ("none", "median", "percentile25", "halving", "hyperband")
DEFAULT_PRUNER = "halving"  # chosen by `sngnn table --pruners` (docs/architectures.md, Pruning)
SAMPLERS = ("paired", "tpe")
GRACE_S = 90  # a running trial without a heartbeat for this long [s] is lost (its worker died)
NEEDS_OPTUNA = ("sngnn search and sngnn table need Optuna, the `search` extra: "
                "pip install 'sngnn_ros[search]' (tools/bootstrap installs it)")


def hide_password(url: str) -> str:
    """The storage URL as it may be printed or recorded: a password in it becomes ***.

    (`postgresql+psycopg://sngnn:secret@db/search` -> `postgresql+psycopg://sngnn:***@db/search`,
    as SQLAlchemy renders it; up to the host part's last @; URLs without a password are
    unchanged.)
    """
    return re.sub(r"^([\w+.-]+://[^:/@?#]*):[^/?#]*@", r"\1:***@", url)
