"""What several `sngnn` commands share: the default data folder, the --model argument,
the adaptive map's flags."""

from __future__ import annotations

import argparse
import os
import sys
from importlib import import_module
from pathlib import Path
from types import ModuleType


def default_data_dir() -> Path:
    env = os.environ.get("SNGNN_DATA")
    if env:
        return Path(env)
    for cand in (Path.cwd() / ".." / "shared" / "socnav1", Path.cwd() / "shared" / "socnav1"):
        if cand.is_dir():
            return cand.resolve()
    return Path("socnav1")


def missing_file(paths: list[Path] | tuple[Path, ...]) -> Path | None:
    """The first of `paths` that is not a file (None: all are there)."""
    return next((p for p in paths if not p.is_file()), None)


def search_modules(command: str, *names: str) -> tuple[ModuleType, ...] | None:
    """The modules `names` of sngnn_ros.offline.search, imported; None, the reason printed,
    where Optuna (the `search` extra) is not installed."""
    try:
        return tuple(import_module(f"{__package__.rpartition('.')[0]}.offline.search.{name}")
                     for name in names)
    except ModuleNotFoundError as exc:
        if exc.name != "optuna":
            raise
        from ..offline.search.defaults import NEEDS_OPTUNA

        print(f"sngnn {command}: {NEEDS_OPTUNA}", file=sys.stderr)
        return None


def model_arg(value: str | None):
    """Load the model named on the command line ('proxemics' = the model-based baseline;
    'a.pt,b.pt,...' = fold models scoring their split out of fold)."""
    if value and "," in value:
        from ..offline.evaluate import CrossFitted

        return CrossFitted([v for v in value.split(",") if v])
    if value == "proxemics":
        from ..core.proxemics import ProxemicsModel

        return ProxemicsModel.load_default()
    from ..core.engine import ComplianceEstimator

    return ComplianceEstimator.load(value)


def add_adaptive_arguments(p: argparse.ArgumentParser) -> None:
    """The adaptive map's flags (`sngnn bench --adaptive`, `sngnn accuracy`)."""
    from ..core.adaptive import AdaptiveSettings

    d = AdaptiveSettings()
    p.add_argument("--tolerance", type=float, default=d.tolerance,
                   help=f"adaptive: refinement threshold [cost units] (default {d.tolerance:g}; "
                   "the finest level's threshold and the range limit scale with it)")
    p.add_argument("--coarse-m", type=float, default=d.coarse_m,
                   help=f"adaptive: coarsest block size [m] (default {d.coarse_m:g})")
    p.add_argument("--max-range", type=float, default=None,
                   help="adaptive: a block whose values span more than this [cost units] is "
                        f"refined (default {d.max_range / d.tolerance:g} x tolerance)")
    p.add_argument("--recheck", type=float, default=d.recheck,
                   help="adaptive: a block whose surplus is within this fraction of the "
                        "tolerance of it gets its sub-block centres scored too (default "
                        f"{d.recheck:g}; 0 = off)")


def adaptive_settings(args: argparse.Namespace):
    """The AdaptiveSettings of the flags of `add_adaptive_arguments`."""
    from ..core.adaptive import AdaptiveSettings

    return AdaptiveSettings.for_tolerance(args.tolerance, max_range=args.max_range,
                                          coarse_m=args.coarse_m, recheck=args.recheck)
