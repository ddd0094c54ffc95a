"""The record of a search: trials read from its Optuna studies, the comparison table in
markdown, the pruner comparison, and the one-time import of the old JSON-lines results.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState

from ..host import describe_host
from .markdown import MARK_BEGIN, MARK_END, write_between  # noqa: F401  (re-exported)
from .pruners import compare
from .study import (
    ALL_ARCHS,
    ALPHA,
    LR_RANGES,
    SPACES,
    WEIGHT_DECAY,
    SearchConfig,
    describe_trial,
    distributions,
    open_storage,
    quiet_optuna,
    sample_hyper,
    study_name,
)

# the paper's Table 1 dev MSE, where we know the exact figure (else "—" in the table)
PAPER_MSE: dict[tuple[str, int], float] = {
    ("gat", 1): 0.01701, ("gcn", 1): 0.02283, ("rgcn", 2): 0.02827, ("ggnn", 2): 0.02718,
}  # fmt: skip
PAPER_RGCN_GAT_RANGE = (0.0182, 0.0224)  # its RGCN‖GAT variants, per cell unknown to us
PRUNE_BEGIN = "<!-- sngnn table --pruners: begin -->"
PRUNE_END = "<!-- sngnn table --pruners: end -->"
STATES = {TrialState.COMPLETE: "complete", TrialState.PRUNED: "pruned", TrialState.FAIL: "failed"}


def study_cells(storage: optuna.storages.BaseStorage, study: str) -> list[optuna.Study]:
    """The studies of search `study` (one per architecture and transform), in table order."""
    names = optuna.get_all_study_names(storage)
    order = {a: i for i, a in enumerate(ALL_ARCHS)}
    cells = []
    for name in names:
        parts = name.split(":")
        if len(parts) == 3 and parts[0] == study and re.fullmatch(r"t\d", parts[2]):
            cells.append((int(parts[2][1:]), order.get(parts[1], 99), name))
    return [optuna.load_study(study_name=n, storage=storage) for *_, n in sorted(cells)]


def read_study(storage_url: str, study: str) -> list[dict[str, Any]]:
    """Every finished trial of search `study` as a row (complete, pruned, or failed in training).

    Trials still waiting or running, lost with a dead worker (rerun later), or
    skipped as another worker's duplicate are left out.
    """
    quiet_optuna()
    rows = []
    for s in study_cells(open_storage(storage_url, create=False), study):
        for t in s.get_trials(deepcopy=False):
            a = t.user_attrs
            if t.state not in STATES or "skipped" in a:
                continue
            if t.state == TrialState.FAIL and "error" not in a:
                continue
            rows.append({
                "arch": s.user_attrs["arch"], "transform": s.user_attrs["transform"],
                "trial": a.get("k", t.number), "state": STATES[t.state],
                "search": s.user_attrs["search"], "sampler": s.user_attrs.get("sampler"),
                "pruner": s.user_attrs.get("pruner"), "dev_mse": t.value,
                "model_config": a.get("model_config", {}),
                "train_config": a.get("train_config", {}),
                "best_epoch": a.get("best_epoch"), "epochs_run": a.get("epochs_run"),
                "seconds": a.get("seconds", 0.0), "history": a.get("history", []),
                "host": a.get("host", {}), "command": a.get("command", ""),
                "imported_from": a.get("imported_from"), "error": a.get("error"),
            })
    return rows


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
        ok = [r for r in rs if r["state"] == "complete" and r["dev_mse"] is not None
              and math.isfinite(r["dev_mse"])]
        best = min(ok, key=lambda r: r["dev_mse"]) if ok else None
        paper = PAPER_MSE.get((arch, t))
        notes = [f"{n} {s}" for s in ("pruned", "failed")
                 if (n := sum(r["state"] == s for r in rs))]
        sizes = describe_trial(arch, best["model_config"], best["train_config"]) if best else ""
        count = f"{len(rs)} ({', '.join(notes)})" if notes else f"{len(rs)}"
        lines.append(
            f"| {arch} | {t} | {count} | "
            + (f"{best['dev_mse']:.5f} | {sizes} | "
               f"{best['best_epoch']}/{best['epochs_run']} | " if best else "— | — | — | ")
            + f"{np.mean([r['seconds'] for r in rs]):.0f} | "
            + (f"{paper:.5f}" if paper is not None else "—") + " |"
        )
    out = ["\n".join(lines), ""]
    lo, hi = PAPER_RGCN_GAT_RANGE
    out.append(f"Paper column: the dev MSE of the paper's Table 1 where we know the exact figure "
               f"(GAT and GCN on transform 1, RGCN and GG-NN on transform 2); its RGCN‖GAT "
               f"variants scored between {lo} and {hi}, per variant not known to us (—). "
               "Best dev MSE is the best epoch of the best trial that ran to its end "
               "(predictions clamped to 0..1); pruned trials count in the trials column.")
    out.append("")
    seconds = sum(r["seconds"] for r in rows)
    out.append(f"Budget: {len(rows)} trials, {seconds / 60:.1f} min of training in all "
               f"(featurisation included).")
    for s in sorted({json.dumps(r["search"], sort_keys=True) for r in rows}):
        sd = json.loads(s)
        space = ", ".join(f"{k} {lo}–{hi}" for k, (lo, hi) in SPACES[sd["space"]].items())
        lr_lo, lr_hi = LR_RANGES[sd["lr_range"]]
        out.append(f"Search settings: {s}; space `{sd['space']}` ({space}), learning rate "
                   f"`{sd['lr_range']}` {lr_lo:g}–{lr_hi:g} (log-uniform), weight decay "
                   f"{WEIGHT_DECAY[0]:g}–{WEIGHT_DECAY[1]:g}, alpha {ALPHA[0]}–{ALPHA[1]}.")
    samplers = sorted({f"{r['sampler']}, pruner {r['pruner']}" for r in rows})
    out.append(f"Sampler: {'; '.join(samplers)}.")
    for h in sorted({json.dumps(r["host"], sort_keys=True) for r in rows if r["host"]}):
        out.append(f"Host: {describe_host(json.loads(h))}.")
    imported = sorted({r["imported_from"] for r in rows if r["imported_from"]})
    if imported:
        out.append(f"Imported from: {', '.join(f'`{p}`' for p in imported)} "
                   "(the JSON-lines record of the search before it moved to Optuna; its command "
                   "below is as recorded then).")
    out.append("")
    out.append("Command:")
    out.append("")
    # a recorded command of an imported record is history, not one to run: a text block
    out.append("```text" if imported else "```")
    out.extend(sorted({r["command"] for r in rows} - {""}) or ["(not recorded)"])
    out.append("```")
    return "\n".join(out) + "\n"


def render_pruners(rows: Iterable[dict[str, Any]], budget_fraction: float = 1 / 3) -> str:
    """Markdown: every pruner replayed on the unpruned trials of each cell, on a fixed budget.

    The budget of a cell is `budget_fraction` of the epochs its trials took
    without pruning, so a pruner that saves epochs reaches further down the list.
    Trials cut short by a time cap are left out (they would look like complete
    short curves).
    """
    cells: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in rows:  # unpruned trials that ran every epoch (not cut short by a time cap)
        if (r["state"] == "complete" and r["pruner"] == "none"
                and len(r["history"]) == r["train_config"].get("epochs")):
            cells.setdefault((r["arch"], r["transform"]), []).append(r)
    if not cells:
        raise ValueError("no unpruned full-length trials with per-epoch history (run with "
                         "--pruner none)")
    lines = ["| cell | pruner | trials in budget | pruned | epochs used / budget | best dev MSE "
             "in budget | all trials: epochs (saved) | all trials: best dev MSE |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (arch, t), rs in sorted(cells.items()):
        rs = sorted(rs, key=lambda r: r["trial"])
        curves = [[h[2] for h in r["history"]] for r in rs]
        epochs = max(r["train_config"]["epochs"] for r in rs)
        full = sum(len(c) for c in curves)
        budget = max(1, round(full * budget_fraction))
        for c in compare(curves, budget, epochs):
            lines.append(
                f"| {arch} T{t} ({len(rs)} trials) | {c.pruner} | {c.trials} | {c.pruned} | "
                f"{c.epochs} / {budget} | {c.best:.5f} | {c.all_epochs} "
                f"({1 - c.all_epochs / full:.0%}) | {c.all_best:.5f} |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------- the old record
def import_jsonl(path: str | Path, storage_url: str, study: str) -> int:
    """Add the trials of an old `sngnn search` JSON-lines file to the study; returns how many.

    Each row becomes a finished trial of `<study>:<arch>:t<transform>` with its
    paired hyper-parameters, per-epoch dev MSE as intermediate values and the
    row's record as user attributes. Rows already imported (same k) are skipped,
    so importing twice adds nothing; a torn last line is ignored.
    """
    quiet_optuna()
    storage = open_storage(storage_url)
    added = 0
    studies: dict[str, optuna.Study] = {}
    for line in Path(path).read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        search = SearchConfig(**row["search"])
        name = study_name(study, row["arch"], row["transform"])
        settings = {"search": row["search"], "arch": row["arch"], "transform": row["transform"],
                    "sampler": "paired", "pruner": "none"}
        if name not in studies:
            s = optuna.create_study(study_name=name, storage=storage, direction="minimize",
                                    load_if_exists=True)
            if not s.user_attrs:
                for key, value in {**settings, "ready": True}.items():
                    s.set_user_attr(key, value)
            elif {k: s.user_attrs.get(k) for k in settings} != settings:
                raise ValueError(f"study {name!r} holds trials of other settings; import into "
                                 "another --study")
            studies[name] = s
        s = studies[name]
        k = row["trial"]
        if any(t.user_attrs.get("k") == k for t in s.get_trials(deepcopy=False)):
            continue
        params = sample_hyper(search, k)
        if not math.isclose(params["lr"], row["train_config"]["lr"], rel_tol=1e-9):
            raise ValueError(f"{path}: {row['arch']} trial {k} is not the paired draw of its "
                             "settings (was it made by another version?)")
        failed = row.get("dev_mse") is None
        attrs = {key: row[key] for key in ("model_config", "train_config", "best_epoch",
                                           "epochs_run", "seconds", "params", "history", "host",
                                           "command", "finished", "error") if key in row}
        attrs.update(k=k, arch=row["arch"], transform=row["transform"],
                     imported_from=Path(path).name)
        s.add_trial(optuna.trial.create_trial(
            state=TrialState.FAIL if failed else TrialState.COMPLETE,
            value=None if failed else row["dev_mse"], params=params,
            distributions=distributions(search), user_attrs=attrs,
            intermediate_values={int(e): float(d) for e, _, d in row.get("history", [])},
        ))
        added += 1
    return added
