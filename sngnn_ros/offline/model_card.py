"""The model card written beside every trained checkpoint."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any

from ..core.engine import ComplianceEstimator
from ..core.model import file_sha256
from ..core.scene import read_socnav1
from .evaluate import LINKS, evaluate_scenes, with_links
from .host import describe_host, host_info


def write_model_card(
    checkpoint: Path, info: dict[str, Any], command: str, train_path: Path, dev_path: Path
) -> Path:
    """Evaluate the written checkpoint on dev (as `sngnn evaluate` does) and describe it."""
    est = ComplianceEstimator.load(checkpoint)
    dev_scenes = read_socnav1(dev_path)
    dev = {links: evaluate_scenes(est, with_links(dev_scenes, links)) for links in LINKS}
    card = checkpoint.with_name("MODEL_CARD.md") if checkpoint.name == "sngnn_gat.pt" \
        else checkpoint.with_suffix(".md")
    arch = getattr(est.model, "ARCH", "gat")
    n_params = sum(p.numel() for p in est.model.parameters())
    host = info.get("host") or host_info(info["train_config"]["threads"])
    card.write_text("".join((
        _summary(checkpoint, arch, info["model_config"]),
        _data(info, train_path, dev_path),
        _command(info, command, host),
        _reproducibility(host),
        _metrics(dev, f"sngnn evaluate --data {dev_path.name} --model {checkpoint.name}"),
        _architecture(arch, info["model_config"], n_params),
        _training(info),
        _files(checkpoint),
        USE_AND_LIMITS,
    )), encoding="utf-8")
    return card


def _summary(checkpoint: Path, arch: str, mc: dict[str, Any]) -> str:
    return f"""# Model card: `{checkpoint.name}`

A graph neural network (`{arch}`) that scores how socially acceptable it is
for a robot to stand at a pose, given the people, objects, interactions and
walls around it: 1 = nobody disturbed, 0 = very disturbing. It follows "Graph
Neural Networks for Human-aware Social Navigation" (Manso et al.), on the
paper's scene-to-graph transform {mc.get('transform', 1)}, trained by this
package's own training command.

"""


def _data(info: dict[str, Any], train_path: Path, dev_path: Path) -> str:
    """The data section: the splits, the copies trained on, the teachers, model selection."""
    tc = info["train_config"]
    teacher = info.get("teacher")
    distilled = (_distilled(teacher, tc["teacher_weight"], bool(info.get("fold")))
                 if teacher else "")
    return f"""## Data

SocNav1 by Luis J. Manso, Pilar Bachiller, Pedro Núñez, Luis V. Calderita and
Diego R. Faria, licensed CC BY 4.0 (upstream: gnns4hri/SocNav1). This model is
derived from it.

- training: `{train_path.name}`, {info['train_graphs']} graphs ({_scenes_line(info)});
- development: `{dev_path.name}`, {info['dev_graphs']} scenes, used for early
  stopping and model selection only;
- the test split was not used.
{distilled}
Model selection: the size, activation, training options and seed were chosen
by their dev MSE among a few runs (docs/model.md lists them);
early stopping keeps the epoch with the best dev MSE. Nothing else is fitted
to the dev split.

"""


def _scenes_line(info: dict[str, Any]) -> str:
    """What the training graphs are: the scenes, their mirror images and other copies."""
    tc = info["train_config"]
    copies = 1 + tc.get("augment", 0)  # the labelled graphs and their displaced copies
    relinks = (1 if tc.get("relink") else 0) + (1 if tc.get("unlink") else 0)
    n_train = info["train_graphs"] // (copies + relinks) // (2 if tc["mirror"] else 1)
    line = (f"{n_train} scenes plus their left-right mirror images" if tc["mirror"]
            else f"{n_train} scenes, no mirror augmentation")
    if copies > 1:
        line += (f", and {copies - 1} unlabelled copies of each with the robot displaced "
                 f"by up to {tc['augment_m']:g} m and {tc['augment_deg']:g}°, scored by "
                 "the teachers")
    if tc.get("relink"):
        line += (", and one more copy of each labelled graph with the interactions the "
                 "node infers by default in place of the hand-made ones, trained to the "
                 "original's target")
    if tc.get("unlink"):
        line += (", and one more copy of each labelled graph without any interactions, "
                 "trained to the original's target")
    fold = info.get("fold")
    if fold:
        line += (f"; a fold model: only the scenes outside fold {fold['fold']} of "
                 f"{fold['folds']} of the {fold['scenes']}, its MSE on the "
                 f"{fold['held_out_scenes']} held out {fold['held_out_mse']:.5f} (as a "
                 "teacher it scores only those; `sngnn evaluate` pools the folds)")
    return line


def _command(info: dict[str, Any], command: str, host: dict[str, Any]) -> str:
    rebuild = ("Rebuilding it needs the teacher files named by `--teacher`. "
               if info.get("teacher") else "")
    return f"""## Command

```
{command}
```

{rebuild}{info['epochs_run']} epochs run in {info['minutes']:.1f} min on
{describe_host(host)}; best epoch {info['best_epoch']}.

"""


def _reproducibility(host: dict[str, Any]) -> str:
    return f"""## Reproducibility

Training is seeded and deterministic on one kind of machine: on the same CPU
model ({host.get('cpu', 'not recorded')}), with torch {host.get('torch', '?')} and
{host.get('threads', '?')} torch thread(s), the command above rebuilds these weights bit for bit
(`test/test_reproducible.py` checks that a seeded run repeats exactly). On
another CPU type the floating-point kernels round differently (they depend on
the instruction set), so the weights come out slightly different and the dev
MSE agrees only within a tolerance; the differences measured between CPU types
are in docs/model.md.

"""


def _metrics(dev: dict[str, dict[str, Any]], eval_cmd: str) -> str:
    """The dev MSE with the node's inferred links, none and the hand-made ones."""
    rows = "\n".join(
        f"| development | {label} | {bold}{dev[links]['mse']:.5f}{bold} | {dev[links]['n']} "
        f"| `{eval_cmd}{flag}` |"
        for links, label, bold, flag in (
            ("inferred", "inferred by the node (a tracker without interactions)", "**",
             " --links inferred"),
            ("none", "none", "", " --links none"),
            ("given", "hand-made (SocNav1's own)", "**", "")))
    return f"""## Metrics

| split | interactions | MSE (0..1 scale) | scenes | measured by |
| --- | --- | --- | --- | --- |
{rows}

"Inferred" is what the node scores when its people come from a tracker that
publishes no interactions: it infers them from the geometry
(`infer_interactions`, docs/node.md). The hand-made links are the dataset's.

For reference (from the paper, not measured here): best GAT 0.01701 on dev
after 5,000 runs and 0.03173 on test; humans relabelling the dev split 0.022.
The dataset's label noise floor (pooled within-scenario variance) is about
0.0158.

"""


def _architecture(arch: str, mc: dict[str, Any], n_params: int) -> str:
    config_rows = "\n".join(f"| {k} | {v} |" for k, v in mc.items() if k not in ("transform",))
    return f"""## Architecture

| field | value |
| --- | --- |
| architecture | `{arch}` on scene-to-graph transform {mc.get('transform', 1)} |
{config_rows}
| parameters | {n_params} |
| input | node features standardised with training-set statistics |

"""


def _training(info: dict[str, Any]) -> str:
    """The optimiser's settings and the MSE of every epoch."""
    tc = info["train_config"]
    rows = "\n".join(
        f"| {h['epoch']} | {h['train_mse']:.5f} | {h['dev_mse']:.5f} |" for h in info["history"]
    )
    return f"""## Training

Adam, lr {tc['lr']} cosine-decayed to lr/20, batch {tc['batch_size']} graphs,
weight decay {tc['weight_decay']}, exponential moving average of the weights
(decay {tc['ema']}) evaluated and kept, early stopping with patience
{tc['patience']} on the dev MSE, seed {tc['seed']}.

| epoch | train MSE | dev MSE |
| --- | --- | --- |
{rows}

"""


def _files(checkpoint: Path) -> str:
    return f"""## Files

- `{checkpoint.name}`: sha256 `{file_sha256(checkpoint)}`
- written {_dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}

"""


USE_AND_LIMITS = """## Use and limits

Scores are relative to the robot pose; scenes in any frame are supported.
SocNav1 is simulated single-room scenes labelled by a small group of people;
it says nothing about crowds, children, corridors or cultural differences.
Its scenes hold at most 20 people and 9 objects, and with more in one graph
the network underrates the person beside the robot: the engine scores each
pose with only its nearest 20 people and 9 objects (docs/crowds.md).
"""


def _distilled(teacher: dict[str, Any], weight: float, fold_model: bool = False) -> str:
    """The card's paragraph on distillation: the teachers, their figures, the target."""
    members = teacher.get("members") or [teacher]  # a single-teacher record predates ensembles
    mix = "" if weight == 1 else f" plus {1 - weight:g} × the human labels"
    rows = "\n".join(
        f"| `{Path(m['path']).name}`{_fold_note(m)} | {m.get('arch', 'gat')} "
        f"| {m.get('transform', 1)} "
        f"| `{m['sha256'][:16]}…` | {m['dev_mse']:.5f} |" for m in members)
    what = "the teacher" if len(members) == 1 else f"the mean of {len(members)} teachers"
    if fold_model:
        what += " of the same fold (trained on the same scenes, it scores them all)"
    elif any(m.get("fold") for m in members):
        what += (" (cross-fitted: a teacher trained with `--folds K --fold k` scores only the "
                 "scenes of its fold k, which it never saw)")
    subject = "It" if len(members) == 1 else "Their mean"
    return f"""
Distilled: the training targets were not the human labels but
{weight:g} × the scores of {what}{mix} on the same training graphs:

| teacher | architecture | transform | sha256 | dev MSE |
| --- | --- | --- | --- | --- |
{rows}

{subject} scores the dev split at MSE {teacher['dev_mse']:.5f} and the training
labels at {teacher['train_mse_vs_labels']:.5f}. This lets a narrower network, cheaper
per costmap, keep the teachers' accuracy. Each teacher was trained on the human
labels by `sngnn train` without `--teacher`; its own card lies beside it. None
used the test split.
"""


def _fold_note(member: dict[str, Any]) -> str:
    """' (fold k of K)' for a cross-fitting teacher, else nothing."""
    fold = member.get("fold")
    return f" (fold {fold['fold']} of {fold['folds']})" if fold else ""
