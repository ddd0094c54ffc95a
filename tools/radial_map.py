"""The GAT's mean fall-off from people without its judgement of each situation, in the loop.

    .venv/bin/python tools/radial_map.py --out radial.json [--layer gat+motion ...]
        [--episodes 300] [--rest] [--factors 1 3 8 20] [--shard K/N] [--profile-episodes 60]
    .venv/bin/python tools/radial_map.py --plot falloff.png [--layer ...] [--episodes 300]
        [--rest] [--profile-episodes 60] [--socnav ../shared/socnav1/socnav_training.json]

A diagnostic for docs/navigation.md ("Testing the diagnosis"), not a layer to use. First,
for each `--layer` (as `sngnn navigate` names them; default the shipped GAT with motion),
R(d) is measured: the mean cost the layer publishes at distance d from the nearest
person or walker's predicted position
(the nodes the network scores: each walker at least the node's motion_min_speed also at
its position motion_horizon_s ahead), over the first map of `--profile-episodes` episodes
of the same selection, in 0.05 m bins. Then the benchmark's robot drives every episode
on maps whose cells cost R(distance to the nearest of those nodes): the layer's fall-off
on average, the same for every person, side and crowd. The records (layer `NAME radial`,
e.g. `gat+motion radial`) are in `sngnn navigate --out`'s format, so `sngnn navigate
--from docs/navigation_rest_results.json radial.json --compare 'gat+motion radial'
proxemics+motion` compares them with the others. `proxemics+motion` made radial is the
control: what making a field the same on every side costs by itself.

The grid is the node's window around the robot, unknown outside the room as the node's
maps are; R itself is printed first. With --plot PNG, only the R of each layer
is measured and drawn (needs matplotlib, the `viz` extra), and nothing is driven; with
--socnav FILE also SocNav1's labels: the mean label cost of the file's scenes by the
distance from the robot to its nearest person (0.25 m bins of at least 20 scenes); with
--out and --socnav, that fall-off is also driven as a map of its own ("SocNav1 labels
radial": a field that follows the raters exactly, by distance).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np
from field_profile import cell_distances, nearest_and_label_cost  # tools/, beside this
from numpy.typing import NDArray

from sngnn_ros.core.costmap import GridGeometry
from sngnn_ros.core.motion import Motion, with_predictions
from sngnn_ros.core.scene import Entity, Scene
from sngnn_ros.estimator.node_config import EstimatorConfig
from sngnn_ros.estimator.pipeline import grid_for
from sngnn_ros.offline.navigate.layers import Layer, SocialMap, layer_config
from sngnn_ros.offline.navigate.planner import PlannerSettings
from sngnn_ros.offline.navigate.run import BenchSettings, run_benchmark, select
from sngnn_ros.offline.navigate.simulate import EpisodeRun, SimSettings

STEP = 0.05  # [m] bins of R
REACH = 12.0  # [m] R is kept constant beyond this


@dataclass(frozen=True)
class RadialName:
    name: str


def nodes(people: NDArray[np.float64], cfg: EstimatorConfig) -> NDArray[np.float64]:
    """(K, 2) the people's positions (M, 5: x, y, vx, vy, yaw) and the predicted ones the
    node adds for its walkers under `cfg`'s motion settings (`core.motion`)."""
    scene = Scene(humans=tuple(Entity(i, float(p[0]), float(p[1]), float(p[4]), float(p[2]),
                                      float(p[3])) for i, p in enumerate(people)))
    motion = Motion(cfg.motion_horizon_s, cfg.motion_steps, cfg.motion_min_speed)
    return np.array([(h.x, h.y) for h in with_predictions(scene, motion).humans]
                    ).reshape(-1, 2)


def measure_profile(data: str, spec: str, settings: BenchSettings, n_maps: int
                    ) -> NDArray[np.float64]:
    """R: layer `spec`'s mean published cost per `STEP` bin of the distance to the nearest
    node, over the first map of up to `n_maps` of the selection's episodes."""
    crowds, _, eps = select(data, settings)
    social = SocialMap(Layer.parse(spec))
    bins = int(REACH / STEP) + 1
    sums, counts = np.zeros(bins), np.zeros(bins)
    try:
        for ep in eps[:: max(1, len(eps) // n_maps)][:n_maps]:
            run = EpisodeRun(ep, crowds[ep.folder], PlannerSettings(), SimSettings())
            people = run.people()
            if not len(people):
                continue
            social.start(run.room)
            grid, cost = social.costs(people, run.state.pose)
            d = cell_distances(grid, nodes(people, social.config))
            k = cost >= 0
            b = np.minimum((d[k] / STEP).astype(int), bins - 1)
            np.add.at(sums, b, cost[k].astype(np.float64))
            np.add.at(counts, b, 1.0)
    finally:
        social.close()
    seen = counts > 0
    centres = (np.arange(bins) + 0.5) * STEP
    return np.interp(centres, centres[seen], sums[seen] / counts[seen])


class RadialMap:
    """Maps whose every cell costs R(distance to the nearest node), on the node's grid
    around the robot, unknown (-1) outside the room as the node's maps are; the interface
    `simulate` uses (layer.name, start, costs, close)."""

    def __init__(self, name: str, profile: NDArray[np.float64]) -> None:
        self.layer = RadialName(name)
        self.profile = profile
        self.config = layer_config(Layer.parse("proxemics+motion"))
        self.room = np.zeros((0, 2))

    def start(self, room: NDArray[np.float64]) -> None:
        self.room = np.asarray(room, np.float64)

    def costs(self, people: NDArray[np.float64], robot: tuple[float, float, float]
              ) -> tuple[GridGeometry, NDArray[np.int8]]:
        cfg = self.config
        grid = grid_for(cfg, robot)
        d = cell_distances(grid, nodes(people, cfg))
        b = (np.minimum(d, REACH) / STEP).astype(int)  # nobody there: R's far value
        cost = np.rint(np.minimum(self.profile[b], cfg.max_cost)).astype(np.int8)
        inside = grid.inside(self.room).reshape(grid.height, grid.width)
        return grid, np.where(inside, cost, cfg.outside_room_cost).astype(np.int8)

    def close(self) -> None:
        pass


def label_profile(path: str, width: float = 0.25, least: int = 20
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SocNav1's mean label cost (100 (1 - label)) by the distance from the robot to its
    nearest person, in bins of `width` [m] holding at least `least` scenes: (centres,
    costs)."""
    from sngnn_ros.core.scene import read_socnav1

    near, cost = nearest_and_label_cost([s for s in read_socnav1(path) if s.scene.humans])
    b = (near / width).astype(int)
    bins = [i for i in np.unique(b) if (b == i).sum() >= least]
    return (np.array([(i + 0.5) * width for i in bins]),
            np.array([cost[b == i].mean() for i in bins]))


def draw(profiles: dict[str, NDArray[np.float64]], out: str,
         labels: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None) -> None:
    """Each layer's R against the distance, 0 to 4 m, to `out` (PNG); `labels`: SocNav1's
    (`label_profile`), dashed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, profile in profiles.items():
        d = (np.arange(len(profile)) + 0.5) * STEP
        keep = d <= 4.0
        ax.plot(d[keep], profile[keep], lw=1.6, label=name)
    if labels is not None:
        keep = labels[0] <= 4.0
        ax.plot(labels[0][keep], labels[1][keep], "k--", lw=1.2,
                label="SocNav1's labels (by the robot's nearest person)")
    ax.axvline(1.2, color="0.5", lw=0.8, ls="--")
    ax.axvline(0.5, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("distance from the nearest person or predicted walker position [m]")
    ax.set_ylabel("mean published cost (0..100)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("how far from people each layer's cost reaches (the crowds' first maps)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/pedestrians")
    ap.add_argument("--layer", nargs="*", default=["gat+motion"])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--rest", action="store_true")
    ap.add_argument("--factors", type=float, nargs="+", default=[1.0, 3.0, 8.0, 20.0])
    ap.add_argument("--shard", default="0/1")
    ap.add_argument("--profile-episodes", type=int, default=60)
    out = ap.add_mutually_exclusive_group(required=True)
    out.add_argument("--out", help="drive the episodes on the radial maps; their records here")
    out.add_argument("--plot", metavar="PNG", help="only draw each layer's R to this PNG")
    ap.add_argument("--socnav", metavar="FILE", help="also SocNav1's labels' fall-off: "
                    "drawn with --plot, driven as a map 'SocNav1 labels radial' with --out")
    args = ap.parse_args()
    k, n = (int(v) for v in args.shard.split("/"))
    whole = BenchSettings(episodes=args.episodes, rest=args.rest)
    radial = []
    for spec in args.layer:  # the same R for every shard: measured on the whole selection
        profile = measure_profile(args.data, spec, whole, args.profile_episodes)
        print(f"R of {spec} [cost by distance to the nearest node, m]: " + ", ".join(
            f"{d:g}: {profile[int(d / STEP)]:.1f}"
            for d in (0.3, 0.5, 0.8, 1.0, 1.2, 1.5, 2.0, 3.0, 5.0)))
        radial.append(RadialMap(f"{spec} radial", profile))
    if args.socnav and args.out:  # the labels' own fall-off, driven as the layers' are
        at, cost = label_profile(args.socnav)
        d = (np.arange(int(REACH / STEP) + 1) + 0.5) * STEP
        radial.append(RadialMap("SocNav1 labels radial", np.interp(d, at, cost)))
    if args.plot:
        labels = label_profile(args.socnav) if args.socnav else None
        draw({m.layer.name.removesuffix(" radial"): m.profile for m in radial}, args.plot,
             labels)
        for m in radial:
            m.close()
        return
    settings = BenchSettings(episodes=args.episodes, rest=args.rest, shard=(k, n))
    result = run_benchmark(args.data, [], args.factors, settings, maps=radial)
    result["layers"] = [m.layer.name for m in radial]
    result["profiles"] = {m.layer.name: m.profile.tolist() for m in radial}
    with open(args.out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main()
