"""The `sngnn` command line: train, evaluate, bench — on the fixture and the real splits."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sngnn_ros.cli import main
from sngnn_ros.commands.common import model_arg
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.model import load_checkpoint


def last_json(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, fixture_path):
    """Train twice with the same seed on the fixture (train = dev = fixture, 2 epochs)."""
    outs = []
    for k in range(2):
        out = tmp_path_factory.mktemp(f"run{k}") / "m.pt"
        rc = main(["train", "--train", str(fixture_path), "--dev", str(fixture_path),
                   "--out", str(out), "--epochs", "2", "--hidden", "8", "--layers", "3",
                   "--batch-size", "16", "--seed", "3"])
        assert rc == 0
        outs.append(out)
    return outs


def test_train_writes_checkpoint_and_card(tiny_run):
    ckpt = tiny_run[0]
    model, meta = load_checkpoint(ckpt)
    assert model.config.hidden == 8 and model.config.layers == 3
    assert meta["epochs_run"] == 2 and meta["train_graphs"] == 2 * meta["dev_graphs"]  # mirrored
    card = ckpt.with_suffix(".md").read_text()
    assert "SocNav1" in card and "CC BY 4.0" in card
    assert "sngnn train" in card and "--seed 3" in card
    assert f"{meta['best_dev_mse']:.5f}" in card


def test_training_is_reproducible(tiny_run):
    a, _ = load_checkpoint(tiny_run[0])
    b, _ = load_checkpoint(tiny_run[1])
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(va, vb), ka


def constant_teacher(path: Path, value: float, meta: dict | None = None) -> Path:
    """A GAT checkpoint that scores every graph `value` (output layer: no weights, bias only)."""
    from sngnn_ros.core.model import GAT, GATConfig, save_checkpoint

    model = GAT(GATConfig(hidden=4, layers=2))
    with torch.no_grad():
        model.layers[-1].weight.zero_()
        model.layers[-1].bias.fill_(value)
    save_checkpoint(model, path, {"test": "constant teacher", **(meta or {})})
    return path


def test_distillation_fits_the_teacher_not_the_labels(tmp_path, fixture_path, fixture_scenes):
    """--teacher: the training targets are the teacher's scores (here a constant far from the
    labels), optionally mixed with the labels; dev selection still uses the human labels."""
    import io

    from sngnn_ros.core.model import GATConfig
    from sngnn_ros.offline.train import TrainConfig, train

    teacher = constant_teacher(tmp_path / "teacher.pt", 0.15)
    labels = np.array([ls.score for ls in fixture_scenes])
    final_train_mse = {}
    for name, kw in (("labels", {}), ("teacher", {"teachers": (str(teacher),)}),
                     ("half", {"teachers": (str(teacher),), "teacher_weight": 0.5})):
        cfg = TrainConfig(epochs=15, batch_size=16, lr=5e-3, threads=1, ema=0.0, seed=3,
                          patience=100, **kw)
        _, info = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=3), cfg,
                        log=io.StringIO())
        final_train_mse[name] = info["history"][-1]["train_mse"]
        if kw:
            assert [m["path"] for m in info["teacher"]["members"]] == [str(teacher)]
            assert info["teacher"]["train_mse_vs_labels"] == pytest.approx(
                np.mean((labels - 0.15) ** 2), rel=1e-4)
    # a constant target is learnt almost exactly; the labels (and half of them) are not
    assert final_train_mse["teacher"] < 0.3 * final_train_mse["half"], final_train_mse
    assert final_train_mse["half"] < 0.6 * final_train_mse["labels"], final_train_mse

    out = tmp_path / "student.pt"
    assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
                 str(out), "--epochs", "1", "--hidden", "8", "--layers", "3", "--teacher",
                 str(teacher)]) == 0
    card = out.with_suffix(".md").read_text()
    assert "Distilled" in card and "`teacher.pt`" in card and "--teacher" in card
    _, meta = load_checkpoint(out)
    assert [m["path"] for m in meta["teacher"]["members"]] == [str(teacher)]


def test_an_ensemble_of_teachers_of_either_transform_gives_their_mean(tmp_path, fixture_path,
                                                                      fixture_scenes):
    """Several --teacher files: the target is their mean score, each read on its own transform
    (a GCN on transform 2 may teach a GAT on transform 1); the card lists every member."""
    import io

    from sngnn_ros.core.archs import make_config
    from sngnn_ros.core.model import GATConfig, build_model, save_checkpoint
    from sngnn_ros.offline.train import TrainConfig, train

    low = constant_teacher(tmp_path / "low.pt", 0.2)
    gcn = build_model(make_config("gcn", hidden=4, layers=2, transform=2))
    with torch.no_grad():
        for p in gcn.parameters():
            p.zero_()
        gcn.layers[-1].bias.fill_(0.6)  # scores every graph 0.6 whatever its features
    save_checkpoint(gcn, tmp_path / "gcn.pt", {"test": "constant gcn teacher"})
    labels = np.array([ls.score for ls in fixture_scenes])
    cfg = TrainConfig(epochs=1, batch_size=16, threads=1, ema=0.0, seed=3,
                      teachers=(str(low), str(tmp_path / "gcn.pt")))
    _, info = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=3), cfg,
                    log=io.StringIO())
    t = info["teacher"]
    assert [m["transform"] for m in t["members"]] == [1, 2]
    assert [m["arch"] for m in t["members"]] == ["gat", "gcn"]
    assert t["train_mse_vs_labels"] == pytest.approx(np.mean((labels - 0.4) ** 2), rel=1e-4)
    assert t["members"][1]["dev_mse"] == pytest.approx(np.mean((labels - 0.6) ** 2), rel=1e-4)

    out = tmp_path / "student.pt"
    assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
                 str(out), "--epochs", "1", "--hidden", "8", "--layers", "3", "--teacher",
                 str(low), str(tmp_path / "gcn.pt")]) == 0
    card = out.with_suffix(".md").read_text()
    assert "the mean of 2 teachers" in card and "`low.pt`" in card and "`gcn.pt` | gcn | 2" in card


def test_teacher_does_not_change_the_students_seeded_stream(tmp_path, fixture_scenes):
    """With teacher weight 0 the targets are the labels, so the student must come out
    bit-identical to one trained without a teacher (same init, same shuffling)."""
    import io

    from sngnn_ros.core.model import GATConfig
    from sngnn_ros.offline.train import TrainConfig, train

    teacher = constant_teacher(tmp_path / "teacher.pt", 0.15)
    models = []
    for kw in ({}, {"teachers": (str(teacher),), "teacher_weight": 0.0}):
        cfg = TrainConfig(epochs=2, batch_size=16, threads=1, seed=5, **kw)
        model, _ = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=3), cfg,
                         log=io.StringIO())
        models.append(model.state_dict())
    for (k, a), b in zip(models[0].items(), models[1].values(), strict=True):
        assert torch.equal(a, b), k


def test_bad_teacher_is_refused(tmp_path, fixture_path, capsys):
    corrupt = tmp_path / "t.pt"
    corrupt.write_bytes(b"not a checkpoint")
    args = ["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
            str(tmp_path / "m.pt"), "--epochs", "1"]
    assert main([*args, "--teacher", str(corrupt)]) == 2
    assert "--teacher" in capsys.readouterr().err
    teacher = constant_teacher(tmp_path / "c.pt", 0.5)
    assert main([*args, "--teacher", str(teacher), str(corrupt)]) == 2  # one bad member
    assert "--teacher" in capsys.readouterr().err
    assert main([*args, "--teacher", str(teacher), "--teacher-weight", "1.5"]) == 2
    assert not (tmp_path / "m.pt").exists()


def test_folds_partition_the_training_scenes():
    """--folds K: every scene lies in exactly one fold, the folds differ in size by at most
    one, and the split is the same on every call (all K teachers must share it)."""
    from sngnn_ros.offline.train import TrainConfig, fold_of

    f = fold_of(103, 5)
    assert f.shape == (103,) and set(f.tolist()) == set(range(5))
    sizes = np.bincount(f)
    assert sizes.max() - sizes.min() <= 1 and sizes.sum() == 103
    assert np.array_equal(f, fold_of(103, 5))
    assert not np.array_equal(f[:20], np.arange(20) % 5)  # shuffled, not the file order
    for bad in ({"folds": 1}, {"folds": -2}, {"folds": 5, "fold": 5}, {"folds": 5, "fold": -1}):
        with pytest.raises(ValueError, match="folds"):
            TrainConfig(**bad)


def test_a_fold_model_trains_without_its_fold_and_scores_it(tmp_path, fixture_path,
                                                            fixture_scenes):
    from sngnn_ros.offline.data import GraphSet
    from sngnn_ros.offline.train import fold_of, mse

    out = tmp_path / "f1.pt"
    assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
                 str(out), "--epochs", "1", "--hidden", "8", "--layers", "3", "--folds", "3",
                 "--fold", "1"]) == 0
    model, meta = load_checkpoint(out)
    folds = fold_of(len(fixture_scenes), 3)
    held = [ls for ls, k in zip(fixture_scenes, folds, strict=True) if k == 1]
    assert 0 < len(held) < len(fixture_scenes)
    assert meta["train_graphs"] == 2 * (len(fixture_scenes) - len(held))  # mirrored
    assert meta["fold"] == {"fold": 1, "folds": 3, "scenes": len(fixture_scenes),
                            "held_out_scenes": len(held),
                            "held_out_mse": pytest.approx(mse(model, GraphSet(held, 1)))}
    card = out.with_suffix(".md").read_text()
    assert f"outside fold 1 of 3 of the {len(fixture_scenes)}" in card


def test_fold_teachers_score_only_the_scenes_they_never_saw(tmp_path, fixture_scenes):
    """Cross-fitting: each training graph (a scene, its mirror, its displaced copies) is
    scored by the teachers of its scene's fold plus those trained on everything."""
    from sngnn_ros.core.scene import mirror
    from sngnn_ros.offline.train import displaced, fold_of, teacher_scores

    n = len(fixture_scenes)
    base = list(fixture_scenes) + [mirror(s) for s in fixture_scenes]
    scenes = base + displaced(base, 1, 0.3, 15.0, seed=1)
    values = (0.1, 0.5, 0.9)
    paths = tuple(str(constant_teacher(tmp_path / f"f{k}.pt", v,
                                       {"fold": {"fold": k, "folds": 3, "scenes": n}}))
                  for k, v in enumerate(values))
    soft, info = teacher_scores(paths, scenes, fixture_scenes, {}, n_base=n)
    expected = np.array(values)[fold_of(n, 3)][np.arange(len(scenes)) % n]
    assert np.allclose(soft.numpy(), expected)
    assert [m["fold"]["fold"] for m in info["members"]] == [0, 1, 2]
    full = str(constant_teacher(tmp_path / "full.pt", 0.3))
    soft, _ = teacher_scores((*paths, full), scenes, fixture_scenes, {}, n_base=n)
    assert np.allclose(soft.numpy(), (expected + 0.3) / 2, atol=1e-6)
    with pytest.raises(ValueError, match="cover every fold"):
        teacher_scores(paths[:2], scenes, fixture_scenes, {}, n_base=n)
    with pytest.raises(ValueError, match="scene training split"):
        teacher_scores(paths, scenes[: 2 * (n - 1)], fixture_scenes, {}, n_base=n - 1)


def test_train_refuses_fold_teachers_that_leave_scenes_unscored(tmp_path, fixture_path,
                                                                fixture_scenes, capsys):
    n = len(fixture_scenes)
    args = ["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
            str(tmp_path / "s.pt"), "--epochs", "1", "--hidden", "8", "--layers", "2", "--teacher"]
    two = [str(constant_teacher(tmp_path / f"f{k}.pt", 0.5,
                                {"fold": {"fold": k, "folds": 3, "scenes": n}})) for k in (0, 2)]
    assert main([*args, *two]) == 2
    assert "lack fold(s) [1]" in capsys.readouterr().err
    other = str(constant_teacher(tmp_path / "o.pt", 0.5, {"fold": {"fold": 1, "folds": 4,
                                                                   "scenes": n}}))
    assert main([*args, *two, other]) == 2
    assert "different splits" in capsys.readouterr().err
    small = [str(constant_teacher(tmp_path / f"s{k}.pt", 0.5,
                                  {"fold": {"fold": k, "folds": 2, "scenes": n + 7}}))
             for k in (0, 1)]
    assert main([*args, *small]) == 2  # found once the split is read: a clean error too
    assert f"{n + 7}-scene training split" in capsys.readouterr().err
    assert not (tmp_path / "s.pt").exists()
    three = [*two, str(constant_teacher(tmp_path / "f1.pt", 0.5,
                                        {"fold": {"fold": 1, "folds": 3, "scenes": n}}))]
    assert main([*args, *three]) == 0
    card = (tmp_path / "s.md").read_text()
    assert "`f1.pt` (fold 1 of 3)" in card and "cross-fitted" in card


def test_fold_students_take_teachers_of_their_own_fold_only(tmp_path, fixture_path,
                                                          fixture_scenes, capsys):
    """A fold model as a student (a K-fold run of a distillation recipe): its teacher must be
    of the same fold, and then scores every training graph it was trained on too."""
    n = len(fixture_scenes)
    own = str(constant_teacher(tmp_path / "own.pt", 0.15,
                               {"fold": {"fold": 1, "folds": 3, "scenes": n}}))
    other = str(constant_teacher(tmp_path / "other.pt", 0.5,
                                 {"fold": {"fold": 2, "folds": 3, "scenes": n}}))
    full = str(constant_teacher(tmp_path / "full.pt", 0.5))
    args = ["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--epochs", "1",
            "--hidden", "8", "--layers", "2", "--folds", "3", "--fold", "1", "--teacher"]
    for bad in ([other], [full], [own, full]):
        assert main([*args, *bad, "--out", str(tmp_path / "s.pt")]) == 2
        assert "needs teachers of that same fold" in capsys.readouterr().err
    assert not (tmp_path / "s.pt").exists()
    assert main([*args, own, "--out", str(tmp_path / "s.pt")]) == 0
    from sngnn_ros.offline.train import fold_of

    _, meta = load_checkpoint(tmp_path / "s.pt")
    kept = fold_of(n, 3) != 1  # the student's training scenes: the teacher scores them all
    y = np.array([ls.score for ls in fixture_scenes])[kept]
    assert meta["teacher"]["train_mse_vs_labels"] == pytest.approx(np.mean((0.15 - y) ** 2))
    card = (tmp_path / "s.md").read_text()
    assert "the teacher of the same fold" in card and "a fold model: only the scenes" in card


def test_evaluate_scores_a_split_out_of_fold_with_its_fold_models(tmp_path, fixture_path,
                                                                   fixture_scenes, capsys):
    """--model F0,F1,F2: each scene is scored by the fold model that never saw it."""
    from sngnn_ros.offline.evaluate import CrossFitted, predict_scenes
    from sngnn_ros.offline.train import fold_of

    paths = []
    for k in range(3):
        paths.append(str(tmp_path / f"f{k}.pt"))
        assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path),
                     "--out", paths[-1], "--epochs", "1", "--hidden", "8", "--layers", "2",
                     "--folds", "3", "--fold", str(k), "--seed", str(k)]) == 0
    oof = CrossFitted(list(reversed(paths)))  # any order
    got = oof.predict_scenes(fixture_scenes)
    fold = fold_of(len(fixture_scenes), 3)
    for k, path in enumerate(paths):
        own = ComplianceEstimator.load(path)
        idx = np.flatnonzero(fold == k)
        assert np.allclose(got[idx], predict_scenes(own, [fixture_scenes[i] for i in idx]))
        assert not np.allclose(got[idx], predict_scenes(ComplianceEstimator.load(
            paths[(k + 1) % 3]), [fixture_scenes[i] for i in idx]))
    capsys.readouterr()
    assert main(["evaluate", "--data", str(fixture_path), "--model", ",".join(paths),
                 "--json"]) == 0
    out = capsys.readouterr().out
    y = np.array([ls.score for ls in fixture_scenes])
    assert "out of fold, 3 x gat 2 layers 2x8" in out
    assert last_json(out)["mse"] == pytest.approx(np.mean((got - y) ** 2))
    with pytest.raises(ValueError, match="score only that split"):
        oof.predict_scenes(fixture_scenes[:-1])
    for bad, why in ((paths[:2], "one model per fold"),
                     ([*paths[:2], str(constant_teacher(tmp_path / "c.pt", 0.5))], "not a fold")):
        assert main(["evaluate", "--data", str(fixture_path), "--model", ",".join(bad)]) == 2
        assert why in capsys.readouterr().err


def test_tools_kfold_trains_every_fold_and_prints_the_recipes_k_fold_mse(tmp_path, fixture_path):
    """tools/kfold: one fold model per fold ({k} in the arguments is the fold), then the
    out-of-fold MSE, which is the scene-weighted mean of the folds' held-out MSEs."""
    repo = Path(__file__).resolve().parents[1]
    if not (repo / ".venv" / "bin" / "sngnn").exists():
        pytest.skip("tools/kfold runs .venv/bin/sngnn (run tools/bootstrap)")
    fx = str(fixture_path)
    res = subprocess.run(["bash", str(repo / "tools" / "kfold"), str(tmp_path), "r", "--train",
                          fx, "--dev", fx, "--epochs", "1", "--hidden", "8", "--layers", "2",
                          "--threads", "1", "--seed", "{k}"],
                         capture_output=True, text=True, timeout=300, env={**os.environ,
                                                                           "FOLDS": "2"})
    assert res.returncode == 0, res.stderr
    metas = [load_checkpoint(tmp_path / f"r_f{k}.pt")[1] for k in range(2)]
    assert not (tmp_path / "r_f2.pt").exists()
    assert [m["train_config"]["seed"] for m in metas] == [0, 1]
    assert [m["fold"]["fold"] for m in metas] == [0, 1]
    held = sum(m["fold"]["held_out_mse"] * m["fold"]["held_out_scenes"] for m in metas) / 60
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("out of fold, 2 x gat 2 layers 2x8") and "over 60 scenes" in last
    assert float(last.split("MSE ")[1].split()[0]) == pytest.approx(held, abs=6e-6)


def test_evaluate_with_inferred_or_no_links_scores_what_a_tracker_gives(fixture_path,
                                                                         fixture_scenes, capsys):
    """--links inferred / none: the same scenes with the node's default interaction rule's
    links, or none, instead of SocNav1's hand-made ones."""
    import dataclasses

    from sngnn_ros.core.interactions import with_inferred_interactions
    from sngnn_ros.offline.evaluate import evaluate_scenes

    est = ComplianceEstimator.load()
    variants = {
        "given": fixture_scenes,
        "inferred": [dataclasses.replace(ls, scene=with_inferred_interactions(ls.scene))
                     for ls in fixture_scenes],
        "none": [dataclasses.replace(ls, scene=dataclasses.replace(ls.scene, interactions=()))
                 for ls in fixture_scenes]}
    got = {}
    for links, scenes in variants.items():
        assert main(["evaluate", "--data", str(fixture_path), "--links", links, "--json"]) == 0
        out = capsys.readouterr().out
        got[links] = last_json(out)
        assert got[links]["links"] == links and ("links)" in out) == (links != "given")
        assert got[links]["mse"] == pytest.approx(evaluate_scenes(est, scenes)["mse"])
    assert len({round(r["mse"], 6) for r in got.values()}) == 3  # the links reach the model


def test_evaluate_with_the_nearest_people_scores_as_the_node_does(fixture_path, fixture_scenes,
                                                                   capsys):
    """--nearest-people K: each scene scored at the robot with its K nearest people (the
    node's nearest_people); a scene of K people or fewer scores as it does whole, a busier
    one as the scene of its K nearest."""
    from sngnn_ros.core.nearest import Nearest
    from sngnn_ros.offline.evaluate import NearestOnly, predict_scenes

    est = ComplianceEstimator.load()
    whole = predict_scenes(est, fixture_scenes)
    got = NearestOnly(est, 2).predict_scenes(fixture_scenes)
    n = np.array([len(ls.scene.humans) for ls in fixture_scenes])
    assert (n <= 2).any() and (n > 2).any()
    np.testing.assert_allclose(got[n <= 2], whole[n <= 2], atol=1e-5)
    assert np.abs(got[n > 2] - whole[n > 2]).max() > 1e-3  # the far people are left out
    busy = int(np.flatnonzero(n > 2)[0])
    sub = Nearest(2, 9).sub_scene(fixture_scenes[busy].scene, np.zeros(3))
    assert len(sub.humans) == 2
    assert got[busy] == pytest.approx(float(est.score(sub, np.zeros((1, 3)))[0]), abs=1e-5)
    assert main(["evaluate", "--data", str(fixture_path), "--nearest-people", "2", "--json"]) == 0
    res = last_json(capsys.readouterr().out)
    y = np.array([ls.score for ls in fixture_scenes])
    assert res["mse"] == pytest.approx(float(np.mean((got - y) ** 2)), abs=1e-7)
    assert "the 2 nearest people" in res["model"]
    assert main(["evaluate", "--data", str(fixture_path), "--model", "proxemics",
                 "--nearest-people", "2"]) == 2
    assert "--nearest-people" in capsys.readouterr().err


def test_evaluate_json(tiny_run, fixture_path, capsys):
    assert main(["evaluate", "--data", str(fixture_path), "--model", str(tiny_run[0]),
                 "--json"]) == 0
    res = last_json(capsys.readouterr().out)
    assert res["n"] == 60 and 0 <= res["mse"] < 1
    _, meta = load_checkpoint(tiny_run[0])
    assert res["mse"] == pytest.approx(meta["best_dev_mse"], abs=1e-6)


def test_evaluate_proxemics(fixture_path, capsys):
    assert main(["evaluate", "--data", str(fixture_path), "--model", "proxemics", "--json"]) == 0
    res = last_json(capsys.readouterr().out)
    assert res["model"] == "proxemics" and res["n"] == 60


def test_evaluate_an_ensemble(tiny_run, fixture_path, fixture_scenes, capsys):
    """Several --model: each is scored, then the mean of their predictions."""
    from sngnn_ros.offline.evaluate import predict_scenes

    assert main(["evaluate", "--data", str(fixture_path), "--model", str(tiny_run[0]),
                 "proxemics", "--json"]) == 0
    res = last_json(capsys.readouterr().out)
    assert [m["model"] for m in res["members"]][1] == "proxemics"
    members = [ComplianceEstimator.load(tiny_run[0]), model_arg("proxemics")]
    mean = np.mean([predict_scenes(m, fixture_scenes) for m in members], axis=0)
    labels = np.array([ls.score for ls in fixture_scenes])
    assert res["model"] == "mean of 2 models" and res["n"] == 60
    assert res["mse"] == pytest.approx(float(np.mean((mean - labels) ** 2)), rel=1e-6)
    assert res["mse"] != pytest.approx(res["members"][0]["mse"], rel=1e-3)


def test_evaluate_says_whether_a_difference_outlasts_another_draw_of_scenes(
        tiny_run, fixture_path, capsys):
    """Several --model: each one's MSE minus the first's, with a paired bootstrap spread."""
    args = ["evaluate", "--data", str(fixture_path), "--model", str(tiny_run[0]), "proxemics"]
    assert main([*args, "--json"]) == 0
    out = capsys.readouterr().out
    res = last_json(out)
    first, prox = res["members"]
    assert "vs_first" not in first
    for r in (prox, res):  # the second model and the ensemble
        v = r["vs_first"]
        assert v["diff"] == pytest.approx(r["mse"] - first["mse"], abs=1e-9)
        assert v["low"] < v["diff"] < v["high"] and v["sd"] > 0 and v["resamples"] == 2000
    assert "minus the first" in out and "paired bootstrap sd" in out
    assert main([*args, "--json", "--bootstrap", "0"]) == 0
    assert "vs_first" not in last_json(capsys.readouterr().out)["members"][1]


def test_paired_difference_is_the_bootstrap_of_the_mean_difference() -> None:
    from sngnn_ros.offline.evaluate import paired_difference

    rng = np.random.default_rng(5)
    a = rng.uniform(0, 0.1, 500)
    b = a + rng.normal(0.002, 0.01, 500)  # b is worse by 0.002 on average, noisily
    v = paired_difference(a, b, resamples=4000)
    d = b - a
    assert v["diff"] == pytest.approx(d.mean())
    # the bootstrap's spread of a mean is the standard error of the paired differences
    assert v["sd"] == pytest.approx(d.std() / np.sqrt(len(d)), rel=0.1)
    assert v["low"] < d.mean() < v["high"]
    assert paired_difference(a, b, resamples=4000) == v  # seeded: the same every run
    same = paired_difference(a, a)
    assert same["diff"] == 0 and same["sd"] == 0
    with pytest.raises(ValueError):
        paired_difference(a, b[:-1])
    with pytest.raises(ValueError):
        paired_difference(a, b, resamples=1)


def test_evaluate_errors(tmp_path, fixture_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{broken\n")
    assert main(["evaluate", "--data", str(bad)]) == 2
    assert "bad.json:1" in capsys.readouterr().err
    corrupt = tmp_path / "m.pt"
    corrupt.write_bytes(b"not a checkpoint")
    assert main(["evaluate", "--data", str(fixture_path), "--model", str(corrupt)]) == 2
    assert "cannot read model file" in capsys.readouterr().err
    assert main(["evaluate", "--data", str(tmp_path / "missing.json")]) == 2


def test_installed_entry_point(fixture_path):
    exe = shutil.which("sngnn") or str(Path(sys.executable).with_name("sngnn"))
    if not Path(exe).exists():
        pytest.skip("sngnn entry point not installed (run tools/bootstrap)")
    res = subprocess.run([exe, "evaluate", "--data", str(fixture_path), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert last_json(res.stdout)["n"] == 60


def test_bench_json(fixture_path, capsys):
    assert main(["bench", "--data", str(fixture_path), "--poses", "1", "50", "--repeats", "1",
                 "--no-pyg", "--memory-poses", "300", "--threads", "1", "--json"]) == 0
    res = last_json(capsys.readouterr().out)
    assert res["matmul_gflops"] > 0
    assert {r["poses"] for r in res["results"]} == {1, 50}
    keys = {"scene", "nodes", "poses", "ms", "us_per_pose", "speedup_vs_loop", "speedup_vs_pyg",
            "gflops"}
    for r in res["results"]:
        assert keys <= set(r) and r["ms"] > 0
    assert res["memory"]["peak_rss_mb"] > 0
    # the 50-pose batch beats 50 single-graph passes
    row = next(r for r in res["results"] if r["poses"] == 50)
    assert row["speedup_vs_loop"] > 1 and not math.isnan(row["gflops"])


def test_bench_runs_the_kernel_level_asked_for(fixture_path, capsys):
    from sngnn_ros.core import engine

    kernel = engine._gat_kernel
    if kernel is None:
        pytest.skip("sngnn_ros._gat_kernel not built")
    default = kernel.forward_level()
    args = ["bench", "--data", str(fixture_path), "--poses", "20", "--repeats", "1", "--no-pyg",
            "--memory-poses", "300", "--threads", "1", "--json"]
    try:
        assert main([*args, "--kernel-level", "base"]) == 0
        assert last_json(capsys.readouterr().out)["engine_backend"] == "c kernel (base forward)"
    finally:
        kernel.set_forward_level(default)
    if "avx512" not in kernel.forward_levels():
        assert main([*args, "--kernel-level", "avx512"]) == 2
        assert "not available" in capsys.readouterr().err


@pytest.mark.dataset
def test_shipped_model_dev_mse(socnav_dir, shipped_model_path):
    """The shipped model's dev MSE, with the links the node infers (what a robot with an
    off-the-shelf tracker gets), with none and with the hand-made ones, is what its model
    card reports."""
    from sngnn_ros.core.scene import read_socnav1
    from sngnn_ros.offline.evaluate import evaluate_scenes, with_links

    est = ComplianceEstimator.load(shipped_model_path)
    scenes = read_socnav1(socnav_dir / "socnav_dev.json")
    card = (shipped_model_path.parent / "MODEL_CARD.md").read_text()
    for links, label in (("inferred", "inferred by the node"), ("none", "none"),
                         ("given", "hand-made")):
        res = evaluate_scenes(est, with_links(scenes, links))
        assert res["n"] == 556
        row = next(line for line in card.splitlines()
                   if line.startswith(f"| development | {label}"))
        assert f"{res['mse']:.5f}" in row, (links, res["mse"], row)


def test_displaced_copies_move_the_robot_a_little_and_keep_the_scene(fixture_scenes):
    """--augment: each copy is the same scene seen from a robot pose near the labelled one."""
    from sngnn_ros.offline.train import displaced

    base = fixture_scenes[:6]
    out = displaced(base, 2, 0.3, 15.0, seed=1)
    assert len(out) == 12 and all(math.isnan(ls.score) for ls in out)
    assert [(a.scene.humans, a.scene.room.tolist()) for a in out] == \
        [(b.scene.humans, b.scene.room.tolist()) for b in displaced(base, 2, 0.3, 15.0, seed=1)]
    moved_any = False
    for k, ls in enumerate(out):
        orig = base[k % len(base)].scene
        for e0, e1 in zip(orig.humans, ls.scene.humans, strict=True):
            # the robot moved by at most 0.3 m: every distance to it changes by at most that
            assert abs(math.hypot(e0.x, e0.y) - math.hypot(e1.x, e1.y)) <= 0.3 + 1e-9
            moved_any |= abs(e0.x - e1.x) > 1e-6
        # a rigid motion: the room keeps its shape (side lengths)
        sides = lambda r: np.hypot(*np.diff(np.vstack([r, r[:1]]), axis=0).T)  # noqa: E731
        assert np.allclose(sides(orig.room), sides(ls.scene.room))
    assert moved_any
    other = displaced(base, 1, 0.3, 15.0, seed=2)
    assert other[0].scene.room.tolist() != out[0].scene.room.tolist()


def test_relink_adds_each_labelled_scene_with_inferred_links_and_its_target(
        tmp_path, fixture_path, fixture_scenes):
    """--relink: one more copy of every labelled graph, its links those the node infers,
    trained to its original's target (here the label: no NaN reaches the loss)."""
    from sngnn_ros.core.interactions import infer_interactions
    from sngnn_ros.offline.train import relinked

    copies = relinked(fixture_scenes)
    assert len(copies) == len(fixture_scenes)
    for ls, c in zip(fixture_scenes, copies, strict=True):
        assert math.isnan(c.score) and c.scene.humans == ls.scene.humans
        assert c.scene.interactions == infer_interactions(ls.scene.humans, ls.scene.objects)
    assert any(c.scene.interactions != ls.scene.interactions
               for ls, c in zip(fixture_scenes, copies, strict=True))
    out = tmp_path / "r.pt"
    assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
                 str(out), "--epochs", "2", "--hidden", "8", "--layers", "2", "--relink",
                 "--teacher", str(constant_teacher(tmp_path / "t.pt", 0.15)), "--augment",
                 "1"]) == 0
    _, meta = load_checkpoint(out)
    n = len(fixture_scenes)
    assert meta["train_graphs"] == 2 * n * 3  # mirrored; + 1 displaced, + 1 relinked copy
    assert meta["train_config"]["relink"] is True
    import io

    from sngnn_ros.core.model import GATConfig
    from sngnn_ros.offline.train import TrainConfig, train

    for teachers in ((), (str(tmp_path / "t.pt"),)):  # labels only, and distilled
        _, info = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=2),
                        TrainConfig(epochs=1, threads=1, relink=True, teachers=teachers),
                        log=io.StringIO())
        assert info["train_graphs"] == 2 * n * 2
        assert math.isfinite(info["history"][0]["train_mse"])  # every target is a number
    card = out.with_suffix(".md").read_text()
    assert f"{n} scenes plus their left-right mirror images" in card
    assert "the interactions the node infers" in card


def test_unlink_adds_each_labelled_scene_without_links_and_its_target(
        tmp_path, fixture_path, fixture_scenes):
    """--unlink (link dropout): one more copy of every labelled graph with no interactions,
    trained to its original's target; with --relink both copies are added."""
    import io

    from sngnn_ros.core.model import GATConfig
    from sngnn_ros.offline.train import TrainConfig, train, unlinked

    copies = unlinked(fixture_scenes)
    assert [c.scene.humans for c in copies] == [ls.scene.humans for ls in fixture_scenes]
    assert all(c.scene.interactions == () and math.isnan(c.score) for c in copies)
    assert any(ls.scene.interactions for ls in fixture_scenes)
    n = len(fixture_scenes)
    for relink in (False, True):  # labels only: a copy without its original's target is NaN
        _, info = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=2),
                        TrainConfig(epochs=1, threads=1, unlink=True, relink=relink),
                        log=io.StringIO())
        assert info["train_graphs"] == 2 * n * (3 if relink else 2)
        assert math.isfinite(info["history"][0]["train_mse"])
    out = tmp_path / "u.pt"
    assert main(["train", "--train", str(fixture_path), "--dev", str(fixture_path), "--out",
                 str(out), "--epochs", "1", "--hidden", "8", "--layers", "2", "--relink",
                 "--unlink", "--teacher", str(constant_teacher(tmp_path / "t.pt", 0.15)),
                 "--augment", "1"]) == 0
    _, meta = load_checkpoint(out)
    assert meta["train_graphs"] == 2 * n * 4  # mirrored; displaced, relinked, unlinked
    assert meta["train_config"]["unlink"] is True
    card = out.with_suffix(".md").read_text()
    assert f"{n} scenes plus their left-right mirror images" in card
    assert "without any interactions" in card


def test_augmented_distillation_fits_the_teacher_on_the_displaced_copies(tmp_path,
                                                                         fixture_scenes):
    import io

    from sngnn_ros.core.model import GATConfig
    from sngnn_ros.offline.train import TrainConfig, train

    with pytest.raises(ValueError, match="needs teachers"):
        TrainConfig(augment=1)
    teacher = constant_teacher(tmp_path / "t.pt", 0.15)
    cfg = TrainConfig(epochs=1, batch_size=16, threads=1, ema=0.0, seed=3,
                      teachers=(str(teacher),), augment=2)
    _, info = train(fixture_scenes, fixture_scenes, GATConfig(hidden=8, layers=3), cfg,
                    log=io.StringIO())
    assert info["train_graphs"] == 2 * 3 * len(fixture_scenes)  # mirrored, then 2 copies each
    assert math.isfinite(info["teacher"]["train_mse_vs_labels"])
    assert math.isfinite(info["history"][0]["train_mse"])
