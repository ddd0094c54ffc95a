"""What an unknown facing direction costs: SocNav1 scenes scored with assumed headings.

ROS-free; backs ``sngnn orientation``. people_msgs and vision_msgs trackers
give no orientation for people standing still, so `sngnn_ros.estimator.tracks` must
assume one. This module replaces every human's yaw in SocNav1 scenes by each
candidate of `sngnn_ros.estimator.tracks.default_heading` (the robot is at the origin of
each scene, yaw 0) or by uniform random yaws, and reports the model's MSE
against the human labels (0..1 scale), both

- with the scenes' own links (only the orientation is wrong), and
- with links inferred from the assumed yaws by the node's rule
  (`sngnn_ros.core.interactions`), which is what the node does when a tracker gives
  neither orientations nor interactions.

The true yaws give the reference rows. Objects keep their orientation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.scene import Entity, LabelledScene
from ..estimator.tracks import HEADING_DEFAULTS, default_heading
from .evaluate import evaluate_scenes, with_links

__all__ = ["ROBOT_AT_ORIGIN", "STUDY_POLICIES", "orientation_study", "with_headings"]

ROBOT_AT_ORIGIN = (0.0, 0.0, 0.0)  # SocNav1 scenes are in the robot's frame


def with_headings(ls: LabelledScene, policy: str,
                  rng: np.random.Generator | None = None) -> LabelledScene:
    """`ls` with every human's yaw replaced: 'true' (unchanged), 'random' (uniform, needs
    `rng`) or a `default_heading` policy with the robot at the origin."""
    if policy == "true":
        return ls
    humans = ls.scene.humans
    if policy == "random":
        if rng is None:
            raise ValueError("policy 'random' needs an rng")
        yaws = rng.uniform(-math.pi, math.pi, len(humans))
    else:
        others = [(h.x, h.y) for h in humans]
        yaws = [default_heading(policy, h.x, h.y, ROBOT_AT_ORIGIN, others) for h in humans]
    new = tuple(Entity(h.id, h.x, h.y, float(y)) for h, y in zip(humans, yaws, strict=True))
    return dataclasses.replace(ls, scene=dataclasses.replace(ls.scene, humans=new))


#: The candidates measured: every default except 'zero', which in SocNav1's robot
#: frame (robot yaw 0) is the same as 'robot_heading'.
STUDY_POLICIES = tuple(p for p in HEADING_DEFAULTS if p != "zero")


def orientation_study(model: Any, scenes: list[LabelledScene], seeds: int = 5,
                      policies: tuple[str, ...] = STUDY_POLICIES) -> list[dict[str, Any]]:
    """One row per heading assumption: MSE with the given and with inferred links.

    Rows: 'true', each of `policies`, and 'random' (mean and standard deviation
    over `seeds` draws, seeds 0..seeds-1). Keys: policy, mse_given_links,
    mse_inferred_links, and for random also *_std.
    """
    rows = []

    def score(variant: list[LabelledScene]) -> tuple[float, float]:
        given = evaluate_scenes(model, variant)["mse"]
        inferred = evaluate_scenes(model, with_links(variant, "inferred"))["mse"]
        return given, inferred

    for policy in ("true", *policies):
        g, i = score([with_headings(ls, policy) for ls in scenes])
        rows.append({"policy": policy, "mse_given_links": g, "mse_inferred_links": i})
    if seeds > 0:
        draws = [score([with_headings(ls, "random", rng) for ls in scenes])
                 for rng in (np.random.default_rng(s) for s in range(seeds))]
        arr = np.array(draws)
        rows.append({"policy": "random", "mse_given_links": float(arr[:, 0].mean()),
                     "mse_inferred_links": float(arr[:, 1].mean()),
                     "mse_given_links_std": float(arr[:, 0].std()),
                     "mse_inferred_links_std": float(arr[:, 1].std()), "seeds": seeds})
    return rows
