"""The picture of a bag's social cost at the robot (``sngnn bag --summary PNG``).

Two panels, from the ``compliance`` messages (the score at the robot's pose, 1 =
nobody disturbed): the compliance over the bag's time, and the share of the
bag's time the robot stood where the published cost (``cost_shape`` and
``cost_exponent`` as the node shapes it, at most ``max_cost``) was above each value,
each score holding until the next. Needs matplotlib (the ``viz`` extra).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ...core.costmap import compliance_to_cost

__all__ = ["cost_of", "draw_summary", "share_above"]


def cost_of(compliance: NDArray[np.float64], exponent: float, max_cost: int,
            shape: str = "power") -> NDArray:
    """The published cost [0..max_cost] of compliance scores (`Costmap.shaped`, capped)."""
    c = np.asarray(compliance, dtype=np.float32)
    return np.minimum(compliance_to_cost(c, exponent, shape).astype(np.float64), max_cost)


def share_above(times_s: NDArray[np.float64], costs: NDArray[np.float64],
                thresholds: NDArray[np.float64]) -> NDArray[np.float64]:
    """For each threshold, the share of the time [0..1] the cost was above it (each value
    holds until the next time; the last one for the median step)."""
    t = np.asarray(times_s, dtype=np.float64)
    if len(t) == 0:
        return np.zeros(len(thresholds))
    steps = np.diff(t)
    held = np.append(steps, np.median(steps) if len(steps) else 1.0)
    total = held.sum()
    return np.array([held[costs > c].sum() / total for c in thresholds])


def draw_summary(path: Path, times_s: Sequence[float], compliance: Sequence[float],
                 exponent: float, max_cost: int, title: str, shape: str = "power") -> None:
    """Write the PNG (module doc); `times_s` from the bag's start [s].

    Raises:
        ImportError: no matplotlib.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, c = np.asarray(times_s, dtype=np.float64), np.asarray(compliance, dtype=np.float64)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), constrained_layout=True)
    top.plot(t, c, lw=1.0, color="tab:blue")
    top.set(xlabel="bag time [s]", ylabel="compliance at the robot", ylim=(-0.02, 1.02),
            title=title)
    top.grid(alpha=0.3)
    levels = np.arange(0, 101)
    share = share_above(t, cost_of(c, exponent, max_cost, shape), levels)
    bottom.plot(levels, 100 * share, color="tab:red")
    bottom.set(xlabel="published cost at the robot", ylabel="% of the time above it",
               xlim=(0, 100), ylim=(0, 100))
    bottom.grid(alpha=0.3)
    for level in (25, 50):
        k = int(level)
        bottom.annotate(f"{100 * share[k]:.1f} % above {level}", (level, 100 * share[k]),
                        textcoords="offset points", xytext=(6, 6), fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
