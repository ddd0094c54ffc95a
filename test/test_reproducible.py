"""What retraining reproduces (issue #16): a seeded training repeats bit for bit on one machine.

Across CPU types the weights differ (BLAS rounding depends on the instruction
set); that tolerance is measured and documented (docs/model.md), not
asserted here. What is asserted is the part that must always hold: the same
seed, data, thread count and machine give the same weights, the same history
and the same dev MSE, with and without distillation; and the record of a run
names the CPU it ran on.
"""

from __future__ import annotations

import io

import pytest
import torch

from sngnn_ros.core.model import GATConfig, load_checkpoint, save_checkpoint
from sngnn_ros.offline.host import cpu_model, describe_host, host_info
from sngnn_ros.offline.model_card import write_model_card
from sngnn_ros.offline.train import TrainConfig, train, train_files

MODEL = GATConfig(hidden=8, heads=2, layers=3)


def _run(scenes, **kw):
    cfg = TrainConfig(epochs=2, patience=2, batch_size=16, seed=7, **kw)
    return train(scenes[40:], scenes[:40], MODEL, cfg, log=io.StringIO())


def _same_weights(a: torch.nn.Module, b: torch.nn.Module) -> list[str]:
    """Names of the tensors that are not bit-identical."""
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    return [k for k in sa if not torch.equal(sa[k], sb[k])]


@pytest.mark.parametrize("threads", [1, 2])
def test_seeded_training_repeats_bit_for_bit(fixture_scenes, threads):
    (m1, i1), (m2, i2) = _run(fixture_scenes, threads=threads), _run(fixture_scenes,
                                                                       threads=threads)
    assert _same_weights(m1, m2) == []
    strip = [{k: v for k, v in h.items() if k != "seconds"} for h in i1["history"]]
    assert strip == [{k: v for k, v in h.items() if k != "seconds"} for h in i2["history"]]
    assert i1["best_dev_mse"] == i2["best_dev_mse"]
    # the check can fail: another seed gives other weights
    other, _ = train(fixture_scenes[40:], fixture_scenes[:40], MODEL,
                     TrainConfig(epochs=2, batch_size=16, seed=8, threads=threads),
                     log=io.StringIO())
    assert _same_weights(m1, other) != []


def test_distilled_training_repeats_bit_for_bit(fixture_scenes, tmp_path):
    teacher, _ = _run(fixture_scenes, threads=1)
    path = tmp_path / "teacher.pt"
    save_checkpoint(teacher, path, {})
    (m1, i1), (m2, _) = (_run(fixture_scenes, threads=1, teachers=(str(path),)) for _ in range(2))
    assert _same_weights(m1, m2) == []
    assert i1["teacher"]["members"][0]["sha256"] and i1["best_dev_mse"] > 0


def test_the_record_names_the_cpu(fixture_path, tmp_path):
    """Checkpoint metadata and model card say which CPU, torch and threads made the weights."""
    out = tmp_path / "m.pt"
    cfg = TrainConfig(epochs=1, batch_size=16, seed=7, threads=1)
    info = train_files(fixture_path, fixture_path, out, MODEL, cfg, log=io.StringIO())
    host = info["host"]
    assert host == host_info(1) and host["cpu"] == cpu_model() and host["threads"] == 1
    assert host["torch"] == torch.__version__ and host["cpu"] in describe_host(host)
    assert load_checkpoint(out)[1]["host"] == host
    card = write_model_card(out, info, "sngnn train ...", fixture_path, fixture_path).read_text()
    assert describe_host(host) in " ".join(card.split())
    assert "bit for bit" in card and "another CPU type" in card


def test_cpu_model_reads_cpuinfo(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\n"
                    "model name\t: AMD EPYC 9B14 96-Core Processor\nflags\t\t: fpu avx512f\n")
    assert cpu_model(info) == "AMD EPYC 9B14 96-Core Processor"
    assert cpu_model(tmp_path / "missing")  # falls back to what platform reports
