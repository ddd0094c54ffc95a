"""`sngnn walkers` (issue 24) on a small synthetic pedestrian sequence in the obsmat.txt form."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sngnn_ros.cli import main
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.motion import Motion, with_predictions
from sngnn_ros.offline.walkers import (
    annotation_step,
    folders,
    measure,
    read_obsmat,
    summarise,
    walker_cases,
)

STEP = 6  # frame numbers per annotation (not the 10 of ETH/UCY: the step is derived)
DT = 0.4  # [s] per annotation


def write_sequence(folder: Path, n_frames: int = 40, gap_at: int = 21) -> Path:
    """Person 1 walks +x at 1.25 m/s the whole time; 2 stands near the path; 3 strolls at
    0.3 m/s; 4 walks fast but only for two annotations; 5 walks 20 m away. One gap of
    4 steps in the frame numbers after annotation `gap_at`."""
    rows = []
    for k in range(n_frames):
        f = 100 + STEP * (k + (4 if k > gap_at else 0))
        t = k * DT
        rows.append((f, 1, -4.0 + 1.25 * t, 0, 0.0, 1.25, 0, 0.0))
        rows.append((f, 2, 0.0, 0, 1.5, 0.0, 0, 0.0))
        rows.append((f, 3, 1.0 + 0.3 * t, 0, -2.0, 0.3, 0, 0.0))
        if k < 2:
            rows.append((f, 4, 2.0, 0, 2.0 + 1.5 * t, 0.0, 0, 1.5))
        rows.append((f, 5, 20.0, 0, 20.0 - 1.0 * t, 0.0, 0, -1.0))
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / "obsmat.txt", np.array(rows, dtype=np.float64), fmt="%.7e")
    return folder


@pytest.fixture(scope="module")
def estimator(shipped_model_path) -> ComplianceEstimator:
    return ComplianceEstimator.load(shipped_model_path, workers=1)


def test_cases_follow_the_definition(tmp_path):
    rows = read_obsmat(write_sequence(tmp_path / "seq") / "obsmat.txt")
    assert annotation_step(rows[:, 0]) == STEP
    cases = walker_cases(rows, folder="seq")
    # every 10th annotated frame: annotations 0, 10, 20, 30 (frames 100, 160, 220, 304);
    # walkers 1 and 5 at each, except at 220: 3 steps later (238) falls in the gap after
    # annotation 21; 3 is too slow, 4 is gone 3 steps later
    by = {(c.frame, c.person) for c in cases}
    assert by == {(100, 1), (100, 5), (160, 1), (160, 5), (304, 1), (304, 5)}
    c = next(c for c in cases if (c.frame, c.person) == (160, 1))
    assert [round(h.x, 6) for h in c.scene.humans] == [1.0, 0.0, 2.2]  # 1, 2 and 3; 5 is far
    walker = c.scene.humans[0]
    assert (walker.vx, walker.vy, walker.yaw) == (1.25, 0.0, 0.0)
    np.testing.assert_allclose(c.ahead, (1.0 + 1.25 * 3 * DT, 0.0), atol=1e-6)
    np.testing.assert_allclose(c.behind, (1.0 - 1.25 * 3 * DT, 0.0), atol=1e-6)
    assert c.scene.objects == () and c.scene.interactions == ()
    np.testing.assert_allclose(c.scene.room[:4], [(-7, -8), (9, -8), (9, 8), (-7, 8)])


def test_measure_scores_each_point_over_eight_headings(tmp_path, estimator):
    rows = read_obsmat(write_sequence(tmp_path / "seq") / "obsmat.txt")
    case = walker_cases(rows)[0]
    motion = Motion(horizon_s=1.2, steps=3)
    got = measure(estimator, [case], motion)[0]
    scene = with_predictions(case.scene, motion)
    for point, value in zip((case.ahead, case.behind), got, strict=True):
        one_by_one = [float(estimator.score_reference(scene, np.array([[*point, y]]))[0])
                      for y in 2 * math.pi * np.arange(8) / 8]
        assert value == pytest.approx(np.mean(one_by_one), abs=1e-5)


def test_summary_numbers():
    s = summarise(np.array([[0.2, 0.6], [0.5, 0.4], [0.3, 0.3]]))
    assert s["n"] == 3
    assert s["ahead_costlier"] == pytest.approx(1 / 3)
    assert s["gap"] == pytest.approx((0.4 - 0.1 + 0.0) / 3)
    assert (s["ahead"], s["behind"]) == (pytest.approx(1.0 / 3), pytest.approx(1.3 / 3))


def test_folders(tmp_path):
    write_sequence(tmp_path / "b")
    write_sequence(tmp_path / "a")
    assert [p.name for p in folders(tmp_path)] == ["a", "b"]
    assert folders(tmp_path / "a") == [tmp_path / "a"]
    with pytest.raises(ValueError, match="obsmat"):
        folders(tmp_path / "a" / "nothing")


def test_command_off_and_on(tmp_path, capsys, shipped_model_path):
    write_sequence(tmp_path / "one")
    write_sequence(tmp_path / "two")
    rc = main(["walkers", "--data", str(tmp_path), "--horizon", "0", "1.2", "--json"])
    assert rc == 0
    out = capsys.readouterr().out
    study = json.loads(out.strip().splitlines()[-1])
    off, on = study["rows"]
    assert off["motion"]["horizon_s"] == 0 and on["motion"]["horizon_s"] == 1.2
    assert set(off["folders"]) == {"one", "two"}
    assert off["overall"]["n"] == 12 and off["folders"]["one"]["n"] == 6
    assert on["overall"]["gap"] > off["overall"]["gap"] + 0.1
    assert on["overall"]["ahead_costlier"] == 1.0
    assert "overall" in out and "ahead costlier" in out
    assert main(["walkers", "--data", str(tmp_path / "none")]) == 2


# ------------------------------------------------------------------ the picture (docs/node.md)
def test_walking_figure_maps_and_png(tmp_path, estimator, shipped_model_path):
    pytest.importorskip("matplotlib")
    from sngnn_ros.offline.walking_figure import corridor_pair, draw_walking_figure, pair_maps

    grid, still, moving = pair_maps(estimator, resolution=0.25, headings=4)
    first = corridor_pair().humans[0]  # at (-2, 0.6) walking +x at 1.3 m/s
    ahead = grid.cell_of(first.x + 1.3, first.y)
    behind = grid.cell_of(first.x - 1.3, first.y)
    assert moving[ahead] < still[ahead] - 0.2
    assert abs(moving[behind] - still[behind]) < 0.1
    out = draw_walking_figure(tmp_path / "w.png", str(shipped_model_path), resolution=0.25,
                              dpi=40)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
