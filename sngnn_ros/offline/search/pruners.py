"""The pruners `sngnn search` offers, and how the default was chosen: a replay.

A pruner decides after each epoch, from the dev MSE curves of the trials before,
whether a trial is losing. Training is deterministic on one machine, so a search
run without pruning (`--pruner none`) records everything needed to know what any
pruner would have done: `replay` feeds the recorded curves, in trial order, to
the pruner in an in-memory study and notes where it stops each trial. `compare`
then puts every candidate on the same fixed budget of epochs and reports how
many trials it got through, how many it pruned, and the best dev MSE reached.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import optuna

from .defaults import PRUNER_NAMES

# name -> factory(epochs per trial); what `--pruner` accepts
PRUNERS: dict[str, Callable[[int], optuna.pruners.BasePruner]] = {
    "none": lambda epochs: optuna.pruners.NopPruner(),
    # worse than the median of the earlier trials at the same epoch (epochs are steps 1, 2,
    # ...; a step below n_warmup_steps is never pruned: so from epoch 2, after 3 trials)
    "median": lambda epochs: optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=2),
    # stricter: outside the best quarter
    "percentile25": lambda epochs: optuna.pruners.PercentilePruner(
        25.0, n_startup_trials=3, n_warmup_steps=2),
    # asynchronous successive halving: keep the best third at epochs 1, 3, 9, ...
    "halving": lambda epochs: optuna.pruners.SuccessiveHalvingPruner(
        min_resource=1, reduction_factor=3),
    "hyperband": lambda epochs: optuna.pruners.HyperbandPruner(
        min_resource=1, max_resource=epochs, reduction_factor=3),
}


assert tuple(PRUNERS) == PRUNER_NAMES, "search.defaults.PRUNER_NAMES is out of step"


def make_pruner(name: str, epochs: int) -> optuna.pruners.BasePruner:
    """The pruner `name` (a key of PRUNERS) for trials of `epochs` epochs."""
    if name not in PRUNERS:
        raise ValueError(f"unknown pruner {name!r} (known: {sorted(PRUNERS)})")
    return PRUNERS[name](epochs)


@dataclass(frozen=True)
class Replayed:
    """One recorded trial under a pruner: epochs it would have run, and its best dev MSE then."""

    epochs: int
    pruned: bool
    best: float  # best dev MSE over the epochs it ran


def replay(curves: Sequence[Sequence[float]], pruner: optuna.pruners.BasePruner,
           name: str = "replay") -> list[Replayed]:
    """What `pruner` does to trials with these per-epoch dev MSE curves, run in this order."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=name, direction="minimize", pruner=pruner,
                                sampler=optuna.samplers.RandomSampler(seed=0))
    out = []
    for curve in curves:
        trial = study.ask()
        ran: list[float] = []
        pruned = False
        for epoch, value in enumerate(curve, 1):
            trial.report(value, epoch)
            ran.append(value)
            if trial.should_prune():
                pruned = True
                break
        if pruned:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, min(ran))
        out.append(Replayed(epochs=len(ran), pruned=pruned, best=min(ran)))
    return out


@dataclass(frozen=True)
class Comparison:
    pruner: str
    trials: int  # trials started within the budget
    pruned: int
    epochs: int  # epochs spent (≤ budget)
    best: float  # best dev MSE of a trial that ran to the end (what the table reports)
    best_any: float  # best dev MSE seen at any epoch, pruned trials included
    all_epochs: int  # epochs it needs for every recorded trial
    all_best: float  # best complete trial over every recorded trial


def compare(curves: Sequence[Sequence[float]], budget: int, epochs: int,
            names: Sequence[str] | None = None) -> list[Comparison]:
    """Every pruner on the same recorded curves, cut at a budget of `budget` epochs.

    A pruner that saves epochs gets further down the list of recorded trials for
    the same budget; one that prunes the eventual best trial loses it.
    """
    rows = []
    for name in names or PRUNERS:
        res = replay(curves, make_pruner(name, epochs), name)
        spent, used = 0, []
        for r in res:
            if spent + r.epochs > budget:
                break
            spent += r.epochs
            used.append(r)
        complete = [r.best for r in used if not r.pruned]
        rows.append(Comparison(
            pruner=name, trials=len(used), pruned=sum(r.pruned for r in used), epochs=spent,
            best=min(complete, default=float("nan")), best_any=min((r.best for r in used),
                                                                   default=float("nan")),
            all_epochs=sum(r.epochs for r in res),
            all_best=min((r.best for r in res if not r.pruned), default=float("nan")),
        ))
    return rows
