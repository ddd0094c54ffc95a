"""The cost of each social layer's map against the distance to the nearest person.

    .venv/bin/python tools/field_profile.py [--data ../shared/pedestrians] [--episodes 30]
        [--layer proxemics+motion gat+motion gat+motion^2 ...]
    .venv/bin/python tools/field_profile.py --walkers [--layer ...]
    .venv/bin/python tools/field_profile.py --socnav ../shared/socnav1/socnav_dev.json

For the first map of each of `--episodes` episodes of `sngnn navigate` (spread over
the sequences as `--episodes` spreads them; the crowd at the episode's start, the
robot at the walker's start facing the goal), every cell of the map each layer
publishes (the node's 8 m window at 0.05 m, `max_cost` 99) is binned by its distance
to the nearest person present, and the mean published cost per bin is printed, one row
a layer (layers as `sngnn navigate --layer` names them, e.g.
``gat+motion{nearest_people=4}``). It shows where along the
distance from people a layer's costs fall off, which is what a planner trades its
detour against (docs/navigation.md, "Why the curves differ"). A command of its own
(not `sngnn`).

With --walkers, each layer's row is split by where the cell lies from its nearest
person: that person standing (slower than the node's motion_min_speed), or walking with
the cell ahead of them (within 60 degrees of their velocity), beside them, or behind
(within 60 degrees of the opposite). It shows how much a layer anticipates walkers.

With --socnav FILE, the same bins over SocNav1's scenes instead: each scene by the
distance from the robot to its nearest person, the mean cost of its human label
(100 (1 - label)) and of the shipped network's score at the robot, per bin; then the
scenes with nobody within 2 m of the robot, by how many people they hold. It shows the
fall-off the labels ask for, and which crowds the network was never shown; and the
MSE against the labels of the network's published cost, linear, with cost_exponent 2 and
3, disturbing (cost_exponent 1 and 2) and stretched by a ramp (--ramp LOW HIGH): what each
shape of the map costs against the raters.
"""

from __future__ import annotations

import argparse

import numpy as np

from sngnn_ros.offline.navigate.layers import Layer, SocialMap
from sngnn_ros.offline.navigate.planner import PlannerSettings
from sngnn_ros.offline.navigate.run import BenchSettings, select
from sngnn_ros.offline.navigate.simulate import EpisodeRun, SimSettings

EDGES = (0.45, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0, 3.0, 5.0)  # [m] upper bounds; the last bin is open


WHERE = ("standing", "ahead of a walker", "beside a walker", "behind a walker")


def cell_distances(grid, people: np.ndarray) -> np.ndarray:
    """(H, W): each cell centre's distance [m] to the nearest of `people` (M, >= 2)."""
    return nearest_person(grid, people)[0]


def nearest_person(grid, people: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) each cell centre's distance [m] to the nearest of `people` (M, >= 2: x, y,
    ...) and that person's index."""
    centres = grid.cell_centres()
    d = np.full(len(centres), np.inf)
    who = np.zeros(len(centres), np.int64)
    for i, (x, y) in enumerate(people[:, :2]):
        di = np.hypot(centres[:, 0] - x, centres[:, 1] - y)
        who = np.where(di < d, i, who)
        d = np.minimum(d, di)
    shape = (grid.height, grid.width)
    return d.reshape(shape), who.reshape(shape)


def where_of(grid, people: np.ndarray, min_speed: float) -> np.ndarray:
    """(H, W) index into `WHERE` of each cell, from its nearest person (M, >= 4: x, y, vx,
    vy) and that person's velocity."""
    d, who = nearest_person(grid, people)
    centres = grid.cell_centres().reshape(grid.height, grid.width, 2)
    offset = centres - people[who, :2]
    v = people[who, 2:4]
    speed = np.hypot(v[..., 0], v[..., 1])
    cos = (offset * v).sum(-1) / np.maximum(speed * d, 1e-9)
    return np.where(speed < min_speed, 0, np.where(cos > 0.5, 1, np.where(cos < -0.5, 3, 2)))


def profile(data: str, specs: list[str], n_episodes: int, walkers: bool = False
            ) -> tuple[dict[str, list[float]], int]:
    """Mean published cost per distance bin (`EDGES`) for each layer, and the number of
    maps; with `walkers`, one row per layer and `WHERE` (keys ``"layer | where"``)."""
    crowds, _, eps = select(data, BenchSettings(episodes=n_episodes))
    maps = [SocialMap(Layer.parse(spec)) for spec in specs]
    groups = len(WHERE) if walkers else 1
    sums = np.zeros((len(maps), groups, len(EDGES) + 1))
    counts = np.zeros_like(sums)
    used = 0
    try:
        for ep in eps:
            run = EpisodeRun(ep, crowds[ep.folder], PlannerSettings(), SimSettings())
            people = run.people()
            if not len(people):
                continue
            used += 1
            for i, social in enumerate(maps):
                social.start(run.room)
                grid, cost = social.costs(people, run.state.pose)
                bins = np.digitize(cell_distances(grid, people), EDGES)
                where = (where_of(grid, people, social.config.motion_min_speed) if walkers
                         else np.zeros_like(bins))
                known = cost >= 0
                at = (where[known], bins[known])
                np.add.at(sums[i], at, cost[known].astype(np.float64))
                np.add.at(counts[i], at, 1.0)
    finally:
        for social in maps:
            social.close()
    means = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    if not walkers:
        return {spec: means[i, 0].tolist() for i, spec in enumerate(specs)}, used
    return {f"{spec} | {w}": means[i, k].tolist() for i, spec in enumerate(specs)
            for k, w in enumerate(WHERE)}, used


def shaped_mse(label: np.ndarray, model: np.ndarray, ramp: tuple[float, float]
               ) -> dict[str, float]:
    """MSE against the labels' cost / 100 of the network's cost / 100 as published linear,
    with ``cost_exponent`` 2 and 3, with ``cost_shape`` disturbing (exponent 1 and 2), and
    stretched by a ramp
    (costs up to `ramp[0]` free, from `ramp[1]` on full, between stretched to 0..100;
    docs/navigation.md, "a cost ramp")."""
    from sngnn_ros.core.costmap import cost_fraction

    low, high = ramp
    compliance = 1.0 - model / 100.0
    shapes = {"linear": model, "cost_exponent 2": 100.0 * (model / 100.0) ** 2,
              "cost_exponent 3": 100.0 * (model / 100.0) ** 3,
              "cost_shape disturbing": 100.0 * cost_fraction(compliance, 1.0, "disturbing"),
              "cost_shape disturbing, cost_exponent 2": 100.0 * cost_fraction(
                  compliance, 2.0, "disturbing"),
              f"ramp {low:g}..{high:g}": 100.0 * np.clip((model - low) / (high - low), 0, 1)}
    return {name: float(np.mean(((c - label) / 100.0) ** 2)) for name, c in shapes.items()}


def nearest_and_label_cost(scenes) -> tuple[np.ndarray, np.ndarray]:
    """For SocNav1 scenes that hold people: the distance [m] from the robot to its nearest
    person, and the label's cost 100 (1 - label)."""
    near = np.array([min(np.hypot(h.x, h.y) for h in s.scene.humans) for s in scenes])
    return near, 100.0 * (1.0 - np.array([s.score for s in scenes]))


def socnav_profile(path: str, ramp: tuple[float, float] = (15.5, 84.0)) -> None:
    """Print the labels' and the shipped network's mean cost by the nearest person's
    distance over the scenes of a SocNav1 file (see the module docstring), and what the
    published cost's shapes cost against the labels (`shaped_mse`)."""
    from sngnn_ros.core.engine import ComplianceEstimator
    from sngnn_ros.core.scene import read_socnav1
    from sngnn_ros.offline.evaluate import predict_scenes

    every = read_socnav1(path)
    every_label = 100.0 * (1.0 - np.array([s.score for s in every]))
    every_model = 100.0 * (1.0 - predict_scenes(ComplianceEstimator.load(), every))
    with_people = np.array([bool(s.scene.humans) for s in every])
    scenes = [s for s, p in zip(every, with_people, strict=True) if p]
    empty = [s.score for s in every if not s.scene.humans and not s.scene.objects]
    near, label = nearest_and_label_cost(scenes)
    model = every_model[with_people]
    people = np.array([len(s.scene.humans) for s in scenes])
    bins = np.digitize(near, EDGES)
    print(f"mean cost by distance from the robot to its nearest person [m], {len(scenes)} "
          f"scenes with people of {path}:")
    print("| | " + " | ".join(_heads()) + " |")
    print("| --- |" + " --- |" * (len(EDGES) + 1))
    for name, cost in (("label", label), ("shipped network", model)):
        print(f"| {name} | " + " | ".join(
            f"{cost[bins == i].mean():.1f}" if (bins == i).any() else "-"
            for i in range(len(EDGES) + 1)) + " |")
    print("| scenes | " + " | ".join(str(int((bins == i).sum()))
                                   for i in range(len(EDGES) + 1)) + " |")
    if empty:
        print(f"empty rooms (no people, no objects): {len(empty)} scenes, label cost "
              f"{100.0 * (1.0 - float(np.mean(empty))):.1f}")
    print(f"MSE against the labels over all {len(every)} scenes, the published cost / 100: "
          + ", ".join(f"{name} {v:.5f}"
                      for name, v in shaped_mse(every_label, every_model, ramp).items()))
    alone = near >= 2.0
    print("scenes with nobody within 2 m of the robot, by people in the scene: "
          + ", ".join(f"{lo}-{hi}: {int((alone & (people >= lo) & (people <= hi)).sum())}"
                      for lo, hi in ((1, 3), (4, 7), (8, 20))))


def _heads() -> list[str]:
    heads = [f"< {EDGES[0]:g}"] + [f"{a:g}-{b:g}" for a, b in zip(EDGES, EDGES[1:],
                                                                   strict=False)]
    return heads + [f">= {EDGES[-1]:g}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/pedestrians")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--layer", nargs="+",
                    default=["proxemics+motion", "gat+motion", "gat+motion^2"])
    ap.add_argument("--walkers", action="store_true", help="split each layer's row by "
                    "where the cell lies from its nearest person (standing, or ahead of, "
                    "beside or behind a walker)")
    ap.add_argument("--ramp", type=float, nargs=2, default=[15.5, 84.0],
                    metavar=("LOW", "HIGH"), help="with --socnav: the ramp whose cost "
                    "against the labels is printed (default: the one fitted in "
                    "docs/navigation.md)")
    ap.add_argument("--socnav", metavar="FILE", help="profile a SocNav1 file's labels and "
                    "the shipped network's scores instead")
    args = ap.parse_args()
    if args.socnav:
        socnav_profile(args.socnav, tuple(args.ramp))
        return
    if any(Layer.parse(spec).model == "none" for spec in args.layer):
        ap.error("layer none has no map to profile")
    rows, used = profile(args.data, args.layer, args.episodes, args.walkers)
    heads = _heads()
    print(f"mean published cost by distance to the nearest person [m], first map of "
          f"{used} episodes:")
    first = "layer | nearest person" if args.walkers else "layer"
    print(f"| {first} | " + " | ".join(heads) + " |")
    print("| --- |" + " --- |" * (len(heads) + args.walkers))
    for spec, means in rows.items():
        print(f"| {spec} | " + " | ".join(f"{m:.1f}" for m in means) + " |")


if __name__ == "__main__":
    main()
