"""What the node publishes besides its maps, without ROS (the node and `sngnn bag` share it).

- `LastMap`: the grid and frame of the last map, and the rule that replaces it by one
  with no social cost, once, when the inputs go stale or the room is lost (Nav2 never
  expires a latched map);
- `node_statuses`: the statuses of ``/diagnostics`` (`health.assess`, the clock's,
  the derived room's and the transforms' counts).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..core.costmap import GridGeometry
from .clock import ClockJumps
from .frames import FrameTransformer
from .health import InputTally, MapStats, Status, assess
from .node_config import EstimatorConfig
from .pipeline import OBJECTS, PEOPLE, ROBOT, ROOM

__all__ = ["REPLACED_BY_EMPTY", "LastMap", "node_statuses"]

#: why no map can be made (`InputError.kind`) that empties the last one
REPLACED_BY_EMPTY = ("stale", "room")


class LastMap:
    """The last map published: its grid and frame, and whether a placeholder replaced it."""

    def __init__(self) -> None:
        self.where: tuple[GridGeometry, str] | None = None
        self.cleared = False  # replaced by one with no social cost

    def published(self, grid: GridGeometry, frame: str, placeholder: bool = False) -> None:
        self.where, self.cleared = (grid, frame), placeholder

    def replace(self, kind: str) -> tuple[GridGeometry, str] | None:
        """No map for reason `kind`: the grid and frame to publish a map with no social
        cost on (once, until a map is published again), or None."""
        if kind not in REPLACED_BY_EMPTY or self.where is None or self.cleared:
            return None
        self.cleared = True
        return self.where


def node_statuses(now: float, state: str, cfg: EstimatorConfig, stats: MapStats,
                  tally: InputTally, now_ns: int, model: Mapping[str, object],
                  clock: ClockJumps, sim_time: bool, rooms: Any = None,
                  transformer: FrameTransformer | None = None) -> list[Status]:
    """The node's statuses (`assess`) with the clock's, and in ``inputs`` the derived room
    (``room_source: map``) and how many transforms failed or fell back to the latest.

    Args:
        now: the time of the map rates [s]; now_ns: the node's clock [ns].
    """
    used = (PEOPLE, OBJECTS, ROOM) + ((ROBOT,) if cfg.needs_robot else ())
    statuses = assess(now, state, cfg, stats, tally, now_ns, model, used)
    statuses.append(clock.status(now, sim_time))
    inputs = next(st for st in statuses if st.name == "inputs")
    if rooms is not None:  # room_source map: the derived room, or why there is none
        inputs.values.update(rooms.describe())
    if transformer is not None:  # transforms into global_frame: how many fell back
        tf = transformer.counts()
        inputs.values["transforms failed"] = str(tf["errors"])
        inputs.values["transforms from the latest instead of the stamp"] = str(tf["fallbacks"])
    return statuses
