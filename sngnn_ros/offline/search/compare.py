"""The paper's Table 1 at the full training budget (`sngnn compare`).

Every `Row` of `PLAN` is one architecture on one scene-to-graph transform at one
size. Each is trained `seeds` times by `sngnn train` with that command's defaults
— the recipe of the shipped teacher: 40 epochs, Adam with cosine decay, weight
averaging (EMA 0.998), early stopping on the dev split — one torch thread per run
and `jobs` runs side by side. A run writes its checkpoint, model card and log under
`runs/`; the record (a JSON-lines file) gets one line per finished run, so a rerun
trains only what is missing, and a checkpoint that a killed driver left complete
is adopted rather than trained again.

The cost per map is measured apart from training (`measure_costs`), once the
machine is idle: microseconds per pose through `ComplianceEstimator` — the
engine's GAT fast path for `gat`, its edge-list path for the others — on the
typical dev scene's 8 m × 8 m grid at 0.1 m. It depends on the architecture and
size only, not on the weights, so it is timed on an untrained model.

Needs no Optuna; the node never imports it.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import statistics
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

DEFAULT_RESULTS = "docs/architectures_full.jsonl"
DEFAULT_RUNS = "runs/compare"
BEGIN, END = "<!-- sngnn compare: begin -->", "<!-- sngnn compare: end -->"


@dataclass(frozen=True)
class Row:
    """One architecture on one transform at one size.

    `hidden` is what `sngnn train --hidden` takes: units per head for `gat`, the
    width of every hidden layer for the others. Every row is 5 layers deep and 64
    wide (the GAT: 2 heads × 32), the shape of the shipped teacher, which was
    chosen on dev among a few GAT sizes; holding depth and width equal compares
    the kinds of layer, not the sizes (parameter counts differ and are reported).
    """

    arch: str
    transform: int
    hidden: int = 64
    heads: int = 2
    layers: int = 5
    paper: float | None = None  # the paper's Table 1 dev MSE, where the exact figure is known
    optional: bool = False  # "if the budget allows"

    @property
    def name(self) -> str:
        return f"{self.arch}_t{self.transform}"

    def train_args(self, seed: int, out: Path) -> list[str]:
        return ["train", "--arch", self.arch, "--transform", str(self.transform),
                "--hidden", str(self.hidden), "--heads", str(self.heads),
                "--layers", str(self.layers), "--seed", str(seed), "--threads", "1",
                "--out", str(out)]

    def model_config(self) -> Any:
        from ...core.archs import make_config

        return make_config(self.arch, hidden=self.hidden, heads=self.heads, layers=self.layers,
                           transform=self.transform)


PLAN = (
    Row("gat", 1, hidden=32, paper=0.01701),
    Row("gcn", 1, paper=0.02283),
    Row("rgcn", 2, paper=0.02827),
    Row("ggnn", 2, paper=0.02718),
    Row("rgcn_gat_stacked", 2),
    Row("rgcn_gat_interleaved", 2),
    Row("rgcn_gat_decreasing", 2),
    Row("gat", 2, hidden=32, optional=True),
    Row("ggnn", 1, optional=True),
)


def select_rows(names: str, optional: bool) -> list[Row]:
    """'all' (the required rows, plus the optional ones with `optional`) or names like gat_t1."""
    if names == "all":
        return [r for r in PLAN if optional or not r.optional]
    by_name = {r.name: r for r in PLAN}
    rows = []
    for n in names.split(","):
        if n.strip() not in by_name:
            raise ValueError(f"unknown row {n.strip()!r}; rows are {', '.join(by_name)}")
        rows.append(by_name[n.strip()])
    return rows


# ------------------------------------------------------------------ the record
def read_record(path: str | Path) -> list[dict[str, Any]]:
    p = Path(path)
    if not p.is_file():
        return []
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]


def _append(path: str | Path, rec: dict[str, Any]) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("a") as f:
        f.write(json.dumps(rec, sort_keys=True) + "\n")


def _run_record(row: Row, seed: int, ckpt: Path, extra: Sequence[str]) -> dict[str, Any] | None:
    """The record of a finished run from its checkpoint, or None when it is not this run's."""
    from ...core.model import CheckpointError, file_sha256, load_checkpoint

    try:
        model, meta = load_checkpoint(ckpt)
    except CheckpointError:
        return None
    mc, tc = meta.get("model_config", {}), meta.get("train_config", {})
    want = vars(row.model_config())
    if tc.get("seed") != seed or tc.get("threads") != 1 or \
            any(mc.get(k) != want[k] for k in ("arch", "hidden", "heads", "layers", "transform")
                if k in want):
        return None
    return {"kind": "run", "row": row.name, "arch": row.arch, "transform": row.transform,
            "hidden": row.hidden, "heads": row.heads, "layers": row.layers, "seed": seed,
            "dev_mse": meta["best_dev_mse"], "best_epoch": meta["best_epoch"],
            "epochs_run": meta["epochs_run"], "minutes": meta["minutes"],
            "parameters": sum(p.numel() for p in model.parameters()),
            "host": meta.get("host", {}), "checkpoint": str(ckpt),
            "sha256": file_sha256(ckpt),
            "command": "sngnn " + shlex.join([*row.train_args(seed, ckpt), *extra])}


# ------------------------------------------------------------------ training
def run_plan(rows: list[Row], seeds: Iterable[int], results: str | Path, runs: str | Path,
             jobs: int = 2, train_args: Sequence[str] = (), log: TextIO | None = None) -> int:
    """Train every (row, seed) not yet in the record, `jobs` at a time; returns failures.

    `train_args` go to every `sngnn train` after the row's own (e.g. --train/--dev).
    """
    log = log or sys.stdout  # looked up per call: a caller may have replaced sys.stdout
    done = {(r["row"], r["seed"]) for r in read_record(results) if r["kind"] == "run"}
    todo = [(row, s) for row in rows for s in seeds if (row.name, s) not in done]
    runs = Path(runs)
    runs.mkdir(parents=True, exist_ok=True)
    extra = list(train_args)
    running: list[tuple[Row, int, Path, subprocess.Popen, Any]] = []
    failures = 0
    t0 = time.monotonic()
    print(f"sngnn compare: {len(done)} runs recorded, {len(todo)} to go, {jobs} at a time",
          file=log, flush=True)

    def finish(row: Row, seed: int, ckpt: Path, rec: dict[str, Any] | None, rc: int) -> None:
        nonlocal failures
        if rec is None:
            failures += 1
            print(f"  {row.name} seed {seed}: FAILED (exit {rc}; see {ckpt.with_suffix('.log')})",
                  file=log, flush=True)
            return
        _append(results, rec)
        print(f"  {row.name} seed {seed}: dev MSE {rec['dev_mse']:.5f} (epoch {rec['best_epoch']}"
              f"), {rec['minutes']:.1f} min  [{(time.monotonic() - t0) / 60:.1f} min]",
              file=log, flush=True)

    while todo or running:
        while todo and len(running) < jobs:
            row, seed = todo.pop(0)
            ckpt = runs / f"{row.name}_s{seed}.pt"
            adopted = _run_record(row, seed, ckpt, extra)  # None: no such finished run
            if adopted is not None:
                finish(row, seed, ckpt, adopted, 0)  # finished before the driver was stopped
                continue
            logf = ckpt.with_suffix(".log").open("w")
            cmd = [sys.executable, "-m", "sngnn_ros.cli", *row.train_args(seed, ckpt), *extra]
            env = dict(os.environ, OMP_NUM_THREADS="1")
            running.append((row, seed, ckpt, subprocess.Popen(cmd, stdout=logf, stderr=logf,
                                                               env=env), logf))
        time.sleep(0.5)
        for item in list(running):
            row, seed, ckpt, proc, logf = item
            if proc.poll() is not None:
                logf.close()
                running.remove(item)
                rc = proc.returncode
                finish(row, seed, ckpt, _run_record(row, seed, ckpt, extra) if rc == 0 else None,
                       rc)
    return failures


# ------------------------------------------------------------------ cost per map
def typical_scene(dev: str | Path) -> Any:
    from ...core.scene import read_socnav1
    from ..bench import pick_scenes

    return pick_scenes(read_socnav1(dev))[0]


def cost_us_per_pose(row: Row, scene: Any, repeats: int = 5) -> tuple[float, int]:
    """Best-of-`repeats` µs per pose of an 8 m × 8 m map at 0.1 m (6,400 poses), and the
    engine's worker threads (its default: one per core, at most 4)."""
    import numpy as np
    import torch

    from ...core.costmap import GridGeometry
    from ...core.engine import ComplianceEstimator
    from ...core.model import build_model

    torch.manual_seed(0)
    est = ComplianceEstimator(build_model(row.model_config()).eval())
    cells = GridGeometry.centred(0.0, 0.0, 8.0, 8.0, 0.1).cell_centres()
    poses = np.column_stack([cells, np.zeros(len(cells))])
    plan = est.plan(scene)
    est.score_plan(plan, poses)  # warm-up
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        est.score_plan(plan, poses)
        best = min(best, time.perf_counter() - t)
    return best / len(poses) * 1e6, est.workers


def measure_costs(rows: list[Row], results: str | Path, dev: str | Path,
                  log: TextIO | None = None, again: bool = False) -> None:
    """Time every row that has no cost in the record yet, or (`again`) every row, on an
    otherwise idle machine; the record keeps earlier timings, the table reads the newest."""
    log = log or sys.stdout
    from ..host import host_info

    have = set() if again else {r["row"] for r in read_record(results) if r["kind"] == "cost"}
    missing = [r for r in rows if r.name not in have]
    if not missing:
        return
    label, scene = typical_scene(dev)
    for row in missing:
        us, workers = cost_us_per_pose(row, scene.scene)
        _append(results, {"kind": "cost", "row": row.name, "us_per_pose": us, "workers": workers,
                          "scene": label, "poses": 6400, "host": host_info(1)})
        print(f"  {row.name}: {us:.2f} µs per pose ({label}, 6,400 poses)", file=log, flush=True)


# ------------------------------------------------------------------ the table
def table(rows: list[Row], results: str | Path) -> str:
    """Markdown: one line per row, mean ± sd and best over its seeds, beside the paper."""
    from ..host import describe_host

    rec = read_record(results)
    costs = {r["row"]: r for r in rec if r["kind"] == "cost"}
    lines = ["| architecture | transform | size | parameters | seeds | dev MSE mean ± sd | best "
             "| best epochs | min / run | µs / pose | paper, Table 1 |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    hosts, minutes, n_runs = set(), 0.0, 0
    for row in rows:
        runs = sorted((r for r in rec if r["kind"] == "run" and r["row"] == row.name),
                      key=lambda r: r["seed"])
        if not runs:
            continue
        mses = [r["dev_mse"] for r in runs]
        sd = statistics.stdev(mses) if len(mses) > 1 else float("nan")
        size = (f"{row.layers}×{row.hidden * row.heads} ({row.heads}×{row.hidden})"
                if row.arch == "gat" else f"{row.layers}×{row.hidden}")
        cost = f"{costs[row.name]['us_per_pose']:.1f}" if row.name in costs else "—"
        paper = f"{row.paper:.5f}" if row.paper else "—"
        epochs = ", ".join(str(r["best_epoch"]) for r in runs)
        lines.append(
            f"| {row.arch} | {row.transform} | {size} | {runs[0]['parameters']:,} | {len(runs)} "
            f"| {statistics.mean(mses):.5f} ± {sd:.5f} | {min(mses):.5f} | {epochs} "
            f"| {statistics.mean(r['minutes'] for r in runs):.1f} | {cost} | {paper} |")
        hosts.update(describe_host(r["host"]) for r in runs)
        minutes += sum(r["minutes"] for r in runs)
        n_runs += len(runs)
    cost_host = {f"{describe_host(c['host'])} per worker, {c['workers']} worker threads"
                 for c in costs.values()}
    lines += ["", f"Budget: {n_runs} runs, {minutes:.0f} min of training in all (single-thread "
              "runs, two side by side on 2 cores: about half that in wall-clock time).",
              "Training host: " + "; ".join(sorted(hosts)) + ".",
              "Cost host: " + "; ".join(sorted(cost_host)) + " (the engine's defaults)."
              if cost_host else "Cost: not measured yet."]
    return "\n".join(lines)

