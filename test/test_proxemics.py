"""The Gaussian personal-space baseline: its maths, fitting, files and the shipped parameters."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sngnn_ros.core.proxemics import (
    ProxemicsError,
    ProxemicsModel,
    ProxemicsParams,
    main,
    person_cost,
)
from sngnn_ros.core.scene import Entity, Interaction, Scene, read_socnav1
from sngnn_ros.offline.evaluate import evaluate_scenes

ROOM = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]


def one_person(x: float = 1.0, y: float = 0.5, yaw: float = 0.7) -> Scene:
    return Scene(humans=(Entity(1, x, y, yaw),), room=ROOM)


def ring(cx: float, cy: float, r: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), np.zeros(n)])


def test_cost_peaks_at_the_person():
    m = ProxemicsModel()
    sc = one_person()
    at = m.score(sc, [[1.0, 0.5, 0.0]])[0]
    assert at == pytest.approx(1.0 - m.params.amplitude, abs=1e-6)
    prev = np.full(16, at)
    for r in (0.2, 0.5, 1.0, 2.0, 4.0):  # compliance rises along every ray away from them
        c = m.score(sc, ring(1.0, 0.5, r))
        assert np.all(c > prev)
        prev = c
    assert prev.min() > 0.9  # far away nobody is disturbed


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, math.pi])
@pytest.mark.parametrize("d", [0.4, 0.8, 1.5])
def test_front_costs_more_than_back(yaw, d):
    m = ProxemicsModel()
    px, py = 1.0, 0.5
    sc = one_person(px, py, yaw)
    fx, fy = math.cos(yaw), math.sin(yaw)
    front, back, left, right = m.score(sc, [
        [px + d * fx, py + d * fy, 0.0],
        [px - d * fx, py - d * fy, 0.0],
        [px - d * fy, py + d * fx, 0.0],
        [px + d * fy, py - d * fx, 0.0],
    ])
    assert front < back  # lower compliance = higher cost in front
    assert left == pytest.approx(right, abs=1e-6)
    # the closed form along each axis
    p = m.params
    assert 1 - front == pytest.approx(p.amplitude * math.exp(-0.5 * (d / p.sigma_front) ** 2))
    assert 1 - back == pytest.approx(p.amplitude * math.exp(-0.5 * (d / p.sigma_back) ** 2))
    assert 1 - left == pytest.approx(p.amplitude * math.exp(-0.5 * (d / p.sigma_side) ** 2))


def test_person_cost_is_continuous_across_the_side_axis():
    p = ProxemicsParams()
    eps = 1e-9
    lat = np.array([0.3, 0.8])
    np.testing.assert_allclose(person_cost(np.full(2, eps), lat, p),
                               person_cost(np.full(2, -eps), lat, p), atol=1e-9)


def test_heading_of_the_robot_does_not_matter_and_frame_is_rigid():
    m = ProxemicsModel()
    sc = Scene(humans=(Entity(1, 1.0, 0.5, 0.3), Entity(2, -1.0, 2.0, 2.5)),
               objects=(Entity(3, 2.0, -1.0, 0.0),),
               interactions=(Interaction(1, 3),), room=ROOM)
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-3, 3, (50, 2)), rng.uniform(-3, 3, 50)])
    base = m.score(sc, poses)
    turned = poses.copy()
    turned[:, 2] += 1.0
    np.testing.assert_allclose(m.score(sc, turned), base)
    # move scene and poses by the same rigid transform: same scores
    tx, ty, th = 0.7, -1.2, 2.1
    c, s = math.cos(th), math.sin(th)
    moved = np.column_stack([c * poses[:, 0] - s * poses[:, 1] + tx,
                             s * poses[:, 0] + c * poses[:, 1] + ty, poses[:, 2] + th])
    np.testing.assert_allclose(m.score(sc.transformed(tx, ty, th), moved), base, atol=1e-6)


def test_interaction_costs_between_the_parties():
    alone = Scene(humans=(Entity(1, 0.0, -2.0, math.pi / 2), Entity(2, 0.0, 2.0, -math.pi / 2)),
                  room=ROOM)
    talking = Scene(humans=alone.humans, interactions=(Interaction(1, 2), Interaction(2, 1)),
                    room=ROOM)
    m = ProxemicsModel()
    mid, aside = [[0.0, 0.0, 0.0]], [[3.0, 0.0, 0.0]]
    assert m.score(talking, mid)[0] < m.score(alone, mid)[0] - 0.2
    p = m.params
    assert 1 - m.score(talking, mid)[0] == pytest.approx(p.interaction_amplitude, abs=1e-6)
    assert m.score(talking, aside)[0] == pytest.approx(m.score(alone, aside)[0], abs=1e-3)
    off = ProxemicsModel(ProxemicsParams(interaction_amplitude=0.0))
    assert off.score(talking, mid)[0] == pytest.approx(off.score(alone, mid)[0])


def test_nobody_means_full_compliance():
    m = ProxemicsModel()
    assert m.score(Scene(room=ROOM), ring(0, 0, 1.0)).tolist() == [1.0] * 16
    assert m.score(Scene(room=ROOM), np.zeros((0, 3))).shape == (0,)


def test_predict_scenes_equals_score_at_origin(fixture_scenes):
    m = ProxemicsModel()
    batched = m.predict_scenes(fixture_scenes)
    one_by_one = [m.score(ls.scene, [[0.0, 0.0, 0.0]])[0] for ls in fixture_scenes]
    np.testing.assert_allclose(batched, one_by_one, atol=1e-6)
    assert batched.std() > 0.05
    assert batched[[2, 16, 24, 38]].tolist() == [1.0] * 4  # the scenes with no humans


def test_fit_improves_training_mse(fixture_scenes):
    m = ProxemicsModel()
    before = evaluate_scenes(m, fixture_scenes)["mse"]
    m.fit(fixture_scenes)
    after = evaluate_scenes(m, fixture_scenes)["mse"]
    assert after < 0.9 * before
    fit = m.meta["fit"]
    assert fit["n_scenes"] == len(fixture_scenes)
    assert fit["initial_train_mse"] == pytest.approx(before)
    assert fit["train_mse"] == pytest.approx(after)
    with pytest.raises(ValueError, match="score"):
        ProxemicsModel().fit([])


def test_save_load_round_trip(tmp_path, fixture_scenes):
    m = ProxemicsModel(ProxemicsParams(0.8, 1.3, 0.4, 0.9, 0.3, 0.6), meta={"note": "x"})
    path = m.save(tmp_path / "sub" / "p.json")
    back = ProxemicsModel.load(path)
    assert back.params == m.params and back.meta == {"note": "x"}
    assert back.name == "proxemics"
    np.testing.assert_array_equal(back.predict_scenes(fixture_scenes),
                                  m.predict_scenes(fixture_scenes))


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        ({"format": "other/1", "params": {}}, "not a sngnn_ros.proxemics/1"),
        ({"format": "sngnn_ros.proxemics/1", "params": {"amplitude": 1.0}}, "missing"),
        ({"format": "sngnn_ros.proxemics/1",
          "params": {**ProxemicsParams().as_dict(), "sigma_back": -0.1}}, "sigma_back"),
        ({"format": "sngnn_ros.proxemics/1",
          "params": {**ProxemicsParams().as_dict(), "amplitude": 1.5}}, "amplitude"),
        ([1, 2], "not a sngnn_ros.proxemics/1"),
    ],
)
def test_load_rejects_bad_files(tmp_path, payload, match):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(payload))
    with pytest.raises(ProxemicsError, match=match):
        ProxemicsModel.load(path)
    path.write_text("{not json")
    with pytest.raises(ProxemicsError, match="not JSON"):
        ProxemicsModel.load(path)


def test_fit_command(tmp_path, fixture_path, capsys):
    out = tmp_path / "prox.json"
    assert main(["fit", "--train", str(fixture_path), "--out", str(out)]) == 0
    assert "train MSE" in capsys.readouterr().out
    m = ProxemicsModel.load(out)
    assert m.meta["fit"]["train_data"] == fixture_path.name
    assert m.meta["fit"]["train_mse"] < m.meta["fit"]["initial_train_mse"]
    assert main(["fit", "--train", str(tmp_path / "missing.json"), "--out", str(out)]) == 2


def test_shipped_parameters_load():
    m = ProxemicsModel.load_default()
    p = m.params
    assert p.sigma_front > p.sigma_back  # fitted on SocNav1: people mind more in front
    assert m.meta["fit"]["train_data"] == "socnav_training.json"


def test_shipped_parameters_reproduce_and_score_dev(socnav_dir):
    shipped = ProxemicsModel.load_default()
    refit = ProxemicsModel().fit(read_socnav1(socnav_dir / "socnav_training.json"))
    for k, v in shipped.params.as_dict().items():
        assert getattr(refit.params, k) == pytest.approx(v, abs=2e-3), k
    dev = read_socnav1(socnav_dir / "socnav_dev.json")
    mse = evaluate_scenes(shipped, dev)["mse"]
    y = np.array([s.score for s in dev])
    assert mse < 0.5 * float(np.var(y))  # far better than predicting the mean
