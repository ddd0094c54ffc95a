"""Random hyper-parameter search over the paper's architectures, and the comparison table.

Trial k draws one set of hyper-parameters from the paper's Table 2 ranges (or
the scaled-down `cpu` space), seeded by (seed, k) only, so trial k is the same
config on every architecture and transform (a paired comparison) and on every
restart. Each trial trains with `sngnn_ros.train.train` (mirror augmentation,
dev early stopping; here capped at a few epochs and minutes) and appends one
JSON line to the results file; a restarted search skips trials already there.

The sampled `hidden` is the width of a hidden layer for every architecture: a
GAT layer of `heads` heads gets hidden // heads units per head (the GAT config
counts units per head), as do the GAT layers of the RGCN‖GAT models.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
import re
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import torch

from .archs import ARCHS, make_config
from .scene import LabelledScene
from .train import TrainConfig, train

ALL_ARCHS = ("gat", *ARCHS)
# the paper's Table 1 dev MSE, where we know the exact figure (else "—" in the table)
PAPER_MSE: dict[tuple[str, int], float] = {
    ("gat", 1): 0.01701, ("gcn", 1): 0.02283, ("rgcn", 2): 0.02827, ("ggnn", 2): 0.02718,
}  # fmt: skip
PAPER_RGCN_GAT_RANGE = (0.0182, 0.0224)  # its RGCN‖GAT variants, per cell unknown to us

# sampling ranges, closed intervals: Table 2 of the paper, and a CPU-sized version
SPACES: dict[str, dict[str, tuple[int, int]]] = {
    "paper": {"batch_size": (100, 1500), "hidden": (50, 320), "heads": (2, 9), "layers": (2, 8)},
    "cpu": {"batch_size": (100, 500), "hidden": (24, 96), "heads": (2, 4), "layers": (2, 5)},
}
LR_RANGES = {"paper": (1e-6, 1e-4), "wide": (1e-4, 5e-3)}  # log-uniform
WEIGHT_DECAY = (0.0, 1e-6)
ALPHA = (0.1, 0.3)  # GAT attention LeakyReLU slope
MARK_BEGIN, MARK_END = "<!-- sngnn table: begin -->", "<!-- sngnn table: end -->"


@dataclass(frozen=True)
class SearchConfig:
    space: str = "cpu"  # "paper" (Table 2 sizes) or "cpu" (scaled to a few CPU minutes)
    lr_range: str = "wide"  # "paper" (1e-6..1e-4) or "wide" (1e-4..5e-3, for few epochs)
    epochs: int = 4  # per-trial epoch cap
    trial_minutes: float = 2.0  # per-trial wall-clock cap (checked after each epoch)
    ema: float = 0.0  # TrainConfig.ema; off: a short run has too few steps to average over
    threads: int = 1  # torch threads
    seed: int = 0  # trial k draws from a generator seeded with (seed, k)

    def __post_init__(self) -> None:
        if self.space not in SPACES or self.lr_range not in LR_RANGES:
            raise ValueError(f"space must be in {sorted(SPACES)}, lr_range in {sorted(LR_RANGES)}")
        if self.epochs < 1 or self.trial_minutes <= 0 or self.threads < 1:
            raise ValueError(f"invalid search settings: {self}")


def sample_hyper(search: SearchConfig, trial: int) -> dict[str, Any]:
    """The hyper-parameters of trial `trial` (the same for every architecture)."""
    rng = np.random.default_rng([search.seed, trial])
    space = SPACES[search.space]
    h = {k: int(rng.integers(lo, hi + 1)) for k, (lo, hi) in space.items()}
    lo, hi = LR_RANGES[search.lr_range]
    h["lr"] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    h["weight_decay"] = float(rng.uniform(*WEIGHT_DECAY))
    h["alpha"] = float(rng.uniform(*ALPHA))
    return h


def trial_configs(
    arch: str, transform: int, trial: int, search: SearchConfig
) -> tuple[Any, TrainConfig]:
    """Model config and training config of one trial."""
    h = sample_hyper(search, trial)
    hidden = max(1, h["hidden"] // h["heads"]) if arch == "gat" else h["hidden"]
    model_config = make_config(arch, hidden=hidden, heads=h["heads"], layers=h["layers"],
                               alpha=h["alpha"], transform=transform)
    train_config = TrainConfig(
        epochs=search.epochs, patience=search.epochs, batch_size=h["batch_size"], lr=h["lr"],
        weight_decay=h["weight_decay"], seed=search.seed * 1000 + trial, mirror=True,
        max_minutes=search.trial_minutes, threads=search.threads, ema=search.ema,
    )
    return model_config, train_config


def _key(arch: str, transform: int, trial: int, search: dict[str, Any]) -> str:
    return json.dumps([arch, transform, trial, search], sort_keys=True)


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The finished trials of a results file (a torn last line from a kill is ignored)."""
    path = Path(path)
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def run_search(
    train_scenes: list[LabelledScene],
    dev_scenes: list[LabelledScene],
    archs: Sequence[str],
    transforms: Sequence[int],
    trials: int,
    search: SearchConfig,
    results: str | Path,
    minutes: float | None = None,
    command: str = "",
    log: TextIO = sys.stdout,
    train_log: TextIO | None = None,
) -> list[dict[str, Any]]:
    """Run trials 0..trials-1 of every (arch, transform), round-robin, appending to `results`.

    Trials already in the file (same arch, transform, trial and search
    settings) are skipped. No trial is started after `minutes`; a running one
    stops at the end of an epoch past its own cap (`search.trial_minutes`).
    Returns the rows written by this call.
    """
    for a in archs:
        if a not in ALL_ARCHS:
            raise ValueError(f"unknown architecture {a!r} (known: {ALL_ARCHS})")
    settings = dataclasses.asdict(search)
    done = {_key(r["arch"], r["transform"], r["trial"], r["search"]) for r in read_results(results)}
    todo = [(k, t, a) for k in range(trials) for t in transforms for a in archs
            if _key(a, t, k, settings) not in done]
    total = trials * len(transforms) * len(archs)
    print(f"search: {total - len(todo)} of {total} trials already in {results}, "
          f"{len(todo)} to run (budget {minutes if minutes else '∞'} min)", file=log, flush=True)
    t0 = time.monotonic()
    written = []
    Path(results).parent.mkdir(parents=True, exist_ok=True)
    quiet_cm = open(os.devnull, "w") if train_log is None else contextlib.nullcontext(train_log)
    with quiet_cm as quiet:
        for i, (k, t, a) in enumerate(todo, 1):
            elapsed = (time.monotonic() - t0) / 60
            if minutes is not None and elapsed >= minutes:
                print(f"search: budget of {minutes} min reached, {len(todo) - i + 1} trials "
                      "left (rerun the same command to continue)", file=log, flush=True)
                break
            mc, tc = trial_configs(a, t, k, search)
            if minutes is not None:
                tc = dataclasses.replace(tc, max_minutes=min(tc.max_minutes, minutes - elapsed))
            row = _run_trial(train_scenes, dev_scenes, a, t, k, mc, tc, settings, command, quiet)
            with open(results, "a") as fh:
                fh.write(json.dumps(row) + "\n")
            written.append(row)
            result = (f"dev {row['dev_mse']:.5f} @ epoch {row['best_epoch']}/{row['epochs_run']}"
                      if "error" not in row else f"failed: {row['error']}")
            sizes = _describe(a, row["model_config"], row["train_config"])
            print(f"[{i}/{len(todo)}] {a} T{t} trial {k}: {sizes}: {result} "
                  f"({row['seconds']:.0f} s; {(time.monotonic() - t0) / 60:.1f} min in all)",
                  file=log, flush=True)
    return written


def _run_trial(
    train_scenes: list[LabelledScene], dev_scenes: list[LabelledScene], arch: str,
    transform: int, trial: int, mc: Any, tc: TrainConfig, settings: dict[str, Any],
    command: str, log: TextIO,
) -> dict[str, Any]:
    """Train one trial; its results-file row (with an `error` if training raised)."""
    t0 = time.monotonic()
    row: dict[str, Any] = {
        "arch": arch, "transform": transform, "trial": trial, "search": settings,
        "model_config": dataclasses.asdict(mc), "train_config": dataclasses.asdict(tc),
    }
    try:
        model, info = train(train_scenes, dev_scenes, mc, tc, log)
    except (RuntimeError, ValueError) as exc:  # e.g. out of memory: record, go on
        row.update(error=str(exc)[:300], dev_mse=None, seconds=time.monotonic() - t0)
        return row
    row.update(
        dev_mse=info["best_dev_mse"], best_epoch=info["best_epoch"],
        epochs_run=info["epochs_run"], seconds=time.monotonic() - t0,
        params=sum(p.numel() for p in model.parameters()),
        history=[[h["epoch"], round(h["train_mse"], 6), round(h["dev_mse"], 6)]
                 for h in info["history"]],
        host={"machine": platform.machine(), "cpus": os.cpu_count(), "threads": tc.threads,
              "torch": torch.__version__},
        command=command, finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    )
    return row


def _describe(arch: str, mc: dict[str, Any], tc: dict[str, Any]) -> str:
    """One trial's sizes in a few words: layers × width, heads, batch, learning rate."""
    width = mc["hidden"] if "arch" in mc else mc["hidden"] * mc["heads"]  # gat: units per head
    heads = f", {mc['heads']} heads" if arch == "gat" or arch.startswith("rgcn_gat") else ""
    return f"{mc['layers']}×{width}{heads}, batch {tc['batch_size']}, lr {tc['lr']:.2g}"


# ----------------------------------------------------------------------- table
def render_table(rows: Iterable[dict[str, Any]]) -> str:
    """Markdown: one line per (architecture, transform) with trials, best dev MSE, paper figure."""
    rows = list(rows)
    cells: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["arch"], r["transform"]), []).append(r)
    order = {a: i for i, a in enumerate(ALL_ARCHS)}
    lines = [
        "| architecture | transform | trials | best dev MSE | best trial (layers × width, heads, "
        "batch, lr) | epochs | s / trial | paper, Table 1 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for (arch, t), rs in sorted(cells.items(), key=lambda kv: (kv[0][1], order.get(kv[0][0], 99))):
        ok = [r for r in rs if r.get("dev_mse") is not None and np.isfinite(r["dev_mse"])]
        best = min(ok, key=lambda r: r["dev_mse"]) if ok else None
        paper = PAPER_MSE.get((arch, t))
        failed = len(rs) - len(ok)
        sizes = _describe(arch, best["model_config"], best["train_config"]) if best else ""
        lines.append(
            f"| {arch} | {t} | {len(rs)}{f' ({failed} failed)' if failed else ''} | "
            + (f"{best['dev_mse']:.5f} | {sizes} | "
               f"{best['best_epoch']}/{best['epochs_run']} | " if best else "— | — | — | ")
            + f"{np.mean([r['seconds'] for r in rs]):.0f} | "
            + (f"{paper:.5f}" if paper is not None else "—") + " |"
        )
    searches = sorted({json.dumps(r["search"], sort_keys=True) for r in rows})
    commands = sorted({r.get("command", "") for r in rows} - {""})
    seconds = sum(r["seconds"] for r in rows)
    out = ["\n".join(lines), ""]
    lo, hi = PAPER_RGCN_GAT_RANGE
    out.append(f"Paper column: the dev MSE of the paper's Table 1 where we know the exact figure "
               f"(GAT and GCN on transform 1, RGCN and GG-NN on transform 2); its RGCN‖GAT "
               f"variants scored between {lo} and {hi}, per variant not known to us (—). "
               "Best dev MSE is the best epoch of the best trial (predictions clamped to 0..1).")
    out.append("")
    out.append(f"Budget: {len(rows)} trials, {seconds / 60:.1f} min of training in all "
               f"(featurisation included).")
    for s in searches:
        sd = json.loads(s)
        space = ", ".join(f"{k} {lo}–{hi}" for k, (lo, hi) in SPACES[sd["space"]].items())
        lr_lo, lr_hi = LR_RANGES[sd["lr_range"]]
        out.append(f"Search settings: {s}; space `{sd['space']}` ({space}), learning rate "
                   f"`{sd['lr_range']}` {lr_lo:g}–{lr_hi:g} (log-uniform), weight decay "
                   f"{WEIGHT_DECAY[0]:g}–{WEIGHT_DECAY[1]:g}, alpha {ALPHA[0]}–{ALPHA[1]}.")
    hosts = sorted({json.dumps(r["host"], sort_keys=True) for r in rows if "host" in r})
    for h in hosts:
        out.append(f"Host: {h}.")
    out.append("")
    out.append("Command:")
    out.append("")
    out.append("```")
    out.extend(commands or ["(not recorded)"])
    out.append("```")
    return "\n".join(out) + "\n"


def write_table(results: str | Path, out: str | Path | None = None) -> str:
    """Render the table of `results`; with `out`, put it between the markers of that file

    (or write a new file holding just the table between markers).
    """
    text = render_table(read_results(results))
    if out is None:
        return text
    out = Path(out)
    block = f"{MARK_BEGIN}\n{text}{MARK_END}"
    old = out.read_text() if out.is_file() else ""
    if MARK_BEGIN in old and MARK_END in old:
        pattern = re.escape(MARK_BEGIN) + ".*?" + re.escape(MARK_END)
        new = re.sub(pattern, lambda _: block, old, count=1, flags=re.S)
    else:
        new = (old.rstrip() + "\n\n" if old else "# Architecture comparison\n\n") + block + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(new)
    return text
