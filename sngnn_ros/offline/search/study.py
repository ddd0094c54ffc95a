"""Hyper-parameter search over the paper's architectures, on Optuna studies.

One Optuna study per (architecture, transform), named `<study>:<arch>:t<transform>`,
all in one storage (a SQLite file by default; any SQL database URL, e.g.
PostgreSQL, for workers on several machines). Every `sngnn search` process
pointed at the same storage and study works on the same queue: Optuna hands
each waiting trial to exactly one process, records every trial (complete,
pruned or failed) as it ends, and a rerun carries on where the last stopped.

Paired design (`sampler="paired"`, the default): trial k of every study is
enqueued with the hyper-parameters `sample_hyper(search, k)` draws from a
generator seeded with (seed, k) only, so trial k is the same configuration for
every architecture and transform, on every machine and after every restart.
`sampler="tpe"` lets Optuna's TPE sampler propose each study's trials from its
own results instead (same ranges; not paired, for extending a search).

Each trial trains with `sngnn_ros.offline.train.train` (mirror augmentation, dev
selection, capped at a few epochs and minutes), reports its dev MSE after every
epoch, and the study's pruner may stop it there (`sngnn_ros.offline.search.pruners`).

The sampled `hidden` is the width of a hidden layer for every architecture: a
GAT layer of `heads` heads gets hidden // heads units per head (the GAT config
counts units per head), as do the GAT layers of the RGCN‖GAT models.

Optuna is imported here and in the other `search_*` modules only: it is the
`search` extra, never needed by the node.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import os
import socket
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import optuna
import sqlalchemy.event
import sqlalchemy.exc
from optuna.trial import TrialState

from ...core.archs import ARCHS, make_config
from ...core.scene import LabelledScene
from ..host import host_info
from ..train import TrainConfig, train
from .defaults import (
    DEFAULT_PRUNER,
    DEFAULT_STORAGE,
    DEFAULT_STUDY,
    GRACE_S,
    SAMPLERS,
    hide_password,
)
from .pruners import PRUNERS, make_pruner

ALL_ARCHS = ("gat", *ARCHS)
# sampling ranges, closed intervals: Table 2 of the paper, and a CPU-sized version
SPACES: dict[str, dict[str, tuple[int, int]]] = {
    "paper": {"batch_size": (100, 1500), "hidden": (50, 320), "heads": (2, 9), "layers": (2, 8)},
    "cpu": {"batch_size": (100, 500), "hidden": (24, 96), "heads": (2, 4), "layers": (2, 5)},
}
LR_RANGES = {"paper": (1e-6, 1e-4), "wide": (1e-4, 5e-3)}  # log-uniform
WEIGHT_DECAY = (0.0, 1e-6)
ALPHA = (0.1, 0.3)  # GAT attention LeakyReLU slope
HEARTBEATS_PER_GRACE = 4.5  # a running trial writes a heartbeat every grace / 4.5 s (20 s of 90)
WAIT_POLL_S = 2.0  # a worker waiting for others' trials looks this often whether they ended [s]
STORAGE_TRIES = 5  # attempts to open a storage whose tables another worker is creating
READY_WAIT_S = 60.0  # how long a worker waits for another to finish setting up a new study [s]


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
    """The hyper-parameters of paired trial `trial` (the same for every architecture)."""
    rng = np.random.default_rng([search.seed, trial])
    space = SPACES[search.space]
    h = {k: int(rng.integers(lo, hi + 1)) for k, (lo, hi) in space.items()}
    lo, hi = LR_RANGES[search.lr_range]
    h["lr"] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    h["weight_decay"] = float(rng.uniform(*WEIGHT_DECAY))
    h["alpha"] = float(rng.uniform(*ALPHA))
    return h


def distributions(search: SearchConfig) -> dict[str, optuna.distributions.BaseDistribution]:
    """The search space as Optuna distributions (what `sample_hyper` draws from)."""
    dists: dict[str, optuna.distributions.BaseDistribution] = {
        k: optuna.distributions.IntDistribution(lo, hi)
        for k, (lo, hi) in SPACES[search.space].items()
    }
    dists["lr"] = optuna.distributions.FloatDistribution(*LR_RANGES[search.lr_range], log=True)
    dists["weight_decay"] = optuna.distributions.FloatDistribution(*WEIGHT_DECAY)
    dists["alpha"] = optuna.distributions.FloatDistribution(*ALPHA)
    return dists


def suggest(trial: optuna.Trial, search: SearchConfig) -> dict[str, Any]:
    """Ask `trial` for every hyper-parameter (a queued paired trial gets its fixed values)."""
    h: dict[str, Any] = {}
    for name, d in distributions(search).items():
        if isinstance(d, optuna.distributions.IntDistribution):
            h[name] = trial.suggest_int(name, d.low, d.high)
        else:
            h[name] = trial.suggest_float(name, d.low, d.high, log=d.log)
    return h


def trial_configs(
    arch: str, transform: int, trial: int, search: SearchConfig, h: dict[str, Any] | None = None
) -> tuple[Any, TrainConfig]:
    """Model and training config of trial `trial` (hyper-parameters `h`; default: paired)."""
    h = sample_hyper(search, trial) if h is None else h
    hidden = max(1, h["hidden"] // h["heads"]) if arch == "gat" else h["hidden"]
    model_config = make_config(arch, hidden=hidden, heads=h["heads"], layers=h["layers"],
                               alpha=h["alpha"], transform=transform)
    train_config = TrainConfig(
        epochs=search.epochs, patience=search.epochs, batch_size=h["batch_size"], lr=h["lr"],
        weight_decay=h["weight_decay"], seed=search.seed * 1000 + trial, mirror=True,
        max_minutes=search.trial_minutes, threads=search.threads, ema=search.ema,
    )
    return model_config, train_config


# ----------------------------------------------------------------------- storage and studies
def study_name(study: str, arch: str, transform: int) -> str:
    return f"{study}:{arch}:t{transform}"


def heartbeat_s(grace: int) -> int:
    """How often a running trial writes its heartbeat [s], for a grace period of `grace` s."""
    return max(1, round(grace / HEARTBEATS_PER_GRACE))


def open_storage(url: str, create: bool = True, grace: int = GRACE_S
                 ) -> optuna.storages.RDBStorage:
    """An Optuna RDB storage for `url`, with heartbeats (so lost trials are rerun).

    A running trial writes a heartbeat every `heartbeat_s(grace)` seconds; one
    silent for `grace` seconds (its worker was killed, or lost its machine or
    network) is failed by the next worker that looks, and its k queued again.

    A relative SQLite path (`sqlite:///docs/x.db`) is relative to the current
    directory; its folder is created (with `create`; else a missing file is a
    ValueError). SQLite waits up to 60 s for a lock held by another process
    instead of failing, and every transaction on it takes the write lock at once
    (`_serialise_sqlite`), so that two workers can never both pop one queued trial.
    A database that cannot be reached, or whose driver is missing, is a ValueError
    naming it (the password left out).
    """
    if grace < 1:
        raise ValueError(f"the grace period must be at least 1 s (got {grace})")
    # a server's connections can drop under a long search (a restart, an idle timeout, a
    # network blip): each is checked when taken from the pool, and a dead one replaced,
    # instead of failing the heartbeat or the trial that next uses it
    engine_kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("sqlite:///"):
        path = Path(url.removeprefix("sqlite:///"))
        if not create and not path.is_file():
            raise ValueError(f"no such study storage: {path}")
        path.parent.mkdir(parents=True, exist_ok=True)
        engine_kwargs = {"connect_args": {"timeout": 60}}  # a file: nothing to drop
    for attempt in range(STORAGE_TRIES):
        try:
            with warnings.catch_warnings():  # heartbeats are "experimental" since Optuna 2.9
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                storage = optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs,
                                                     heartbeat_interval=heartbeat_s(grace),
                                                     grace_period=grace)
            if url.startswith("sqlite:///"):
                _serialise_sqlite(storage.engine)
            return storage
        except ImportError as exc:  # Optuna's "Failed to import DB access module ..."
            raise ValueError(
                f"no database driver for {hide_password(url)} ({exc.__cause__ or exc}); for "
                "PostgreSQL install psycopg 3 (pip install 'sngnn_ros[search]', or "
                "'psycopg[binary]') and use postgresql+psycopg://USER@HOST:5432/DATABASE"
            ) from exc
        except sqlalchemy.exc.SQLAlchemyError as exc:
            # workers starting together on a new database race to create its tables
            # ("table studies already exists"): the loser finds them there next time
            if attempt == STORAGE_TRIES - 1:
                if isinstance(exc, sqlalchemy.exc.OperationalError):  # unreachable, refused
                    raise ValueError(f"cannot open the storage {hide_password(url)}: "
                                     f"{str(exc.orig or exc).strip()}") from exc
                raise
            time.sleep(0.5 * (attempt + 1))
    raise AssertionError("unreachable")


def _serialise_sqlite(engine: sqlalchemy.engine.Engine) -> None:
    """Make every transaction on a SQLite engine BEGIN IMMEDIATE.

    Optuna pops a queued trial by reading it as WAITING and writing RUNNING in
    one transaction ("SELECT ... FOR UPDATE", which SQLite ignores). With
    SQLite's deferred transactions two processes can both read WAITING before
    either writes, both run the trial, and the second to finish fails with
    "Cannot tell a COMPLETE trial". An immediate transaction holds the write
    lock from its first read, so the second reader waits and then sees RUNNING.
    """

    @sqlalchemy.event.listens_for(engine, "connect")
    def _no_implicit_begin(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # the driver's own BEGIN handling off

    @sqlalchemy.event.listens_for(engine, "begin")
    def _begin_immediate(connection: Any) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    engine.dispose()  # connections opened while creating the storage lack the hook


def quiet_optuna() -> None:
    """Optuna's per-trial INFO lines off (our own progress lines say more); warnings stay."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def _covered(trial: optuna.trial.FrozenTrial) -> bool:
    """Does this trial account for its k (waiting, running, finished, or failed in training)?"""
    if trial.state in (TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE,
                       TrialState.PRUNED):
        return True
    return trial.state == TrialState.FAIL and "error" in trial.user_attrs


def open_study(
    storage: optuna.storages.BaseStorage, name: str, arch: str, transform: int,
    search: SearchConfig, sampler: str, pruner: str, trials: int, grace: int = GRACE_S,
) -> optuna.Study:
    """Create or load the study of one (arch, transform) and queue its paired trials 0..trials-1.

    The process that creates the study records its settings and fills the queue;
    the others wait for that, then check their settings match. Each call
    re-queues paired trials that are missing (never run, or lost with a dead
    worker or Ctrl-C); a trial that failed in training stays failed.
    """
    settings = {"search": dataclasses.asdict(search), "arch": arch, "transform": transform,
                "sampler": sampler, "pruner": pruner}
    opt_sampler = (optuna.samplers.TPESampler(seed=search.seed) if sampler == "tpe"
                   else optuna.samplers.RandomSampler(seed=search.seed))  # paired: never asked
    kw = {"study_name": name, "storage": storage, "sampler": opt_sampler,
          "pruner": make_pruner(pruner, search.epochs)}
    try:
        study = optuna.create_study(direction="minimize", **kw)
        for key, value in settings.items():
            study.set_user_attr(key, value)
        _queue(study, search, sampler, trials)
        study.set_user_attr("ready", True)
        return study
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(**kw)
    deadline = time.monotonic() + READY_WAIT_S
    while not study.user_attrs.get("ready"):
        if time.monotonic() > deadline:
            raise ValueError(f"study {name!r} exists but was never set up (a worker died while "
                             "creating it); delete it or use another --study")
        time.sleep(0.2)
    theirs = {k: study.user_attrs.get(k) for k in settings}
    if theirs != settings:
        raise ValueError(f"study {name!r} was made with other settings: {theirs}, these are "
                         f"{settings}; use the same options or another --study")
    fail_lost_trials(study, grace)
    _queue(study, search, sampler, trials)
    return study


def fail_lost_trials(study: optuna.Study, grace: int = GRACE_S) -> list[int]:
    """Fail the running trials whose worker is gone; the numbers of those failed.

    Optuna fails a trial whose heartbeat went silent for the grace period. A
    worker that died between Optuna's pop and the trial's first heartbeat (and
    before the objective named it, its first act) left a trial with no
    heartbeat to go stale: it is failed here once it has been running for the
    grace period (`grace` s) without a worker, so that `_queue` can queue its k again.
    """
    optuna.storages.fail_stale_trials(study)
    storage = study._storage  # the study's own: Optuna offers no public handle
    now = datetime.datetime.now()
    failed = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        started = t.datetime_start
        if "worker" in t.user_attrs or started is None \
                or (now - started).total_seconds() < grace:
            continue
        try:
            storage.set_trial_user_attr(t._trial_id, "lost",
                                        "its worker died before the trial's first heartbeat")
            if storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL):
                failed.append(t.number)
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # another worker failed it first (or it ended after all)
    return failed


def _queue(study: optuna.Study, search: SearchConfig, sampler: str, trials: int) -> None:
    """Queue every paired trial k < trials that no trial of the study accounts for."""
    if sampler != "paired":
        return
    have = {t.user_attrs.get("k") for t in study.get_trials(deepcopy=False) if _covered(t)}
    for k in range(trials):
        if k not in have:
            study.enqueue_trial(sample_hyper(search, k), user_attrs={"k": k})


class SkippedTrial(Exception):
    """A trial this worker did not run: its k is another trial's (workers raced)."""


@dataclass
class _Cell:
    arch: str
    transform: int
    study: optuna.Study

    def waiting_ks(self, trials: int) -> list[int]:
        """The queued paired trials k < trials, in order."""
        return sorted(k for t in self.study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
                      if (k := t.user_attrs.get("k", -1)) < trials)

    def n_trials(self) -> int:
        return sum(_covered(t) for t in self.study.get_trials(deepcopy=False))

    def n_running(self, trials: int, sampler: str) -> int:
        """Trials running now in a worker (in others, when this one is between trials); paired:
        those of k < trials (a larger k is left to a run with a larger --trials).

        Only trials that name their worker count: a trial whose worker died between
        Optuna's pop and its first heartbeat (a few ms) has no heartbeat that could go
        stale, and waiting for it would never end.
        """
        return sum("worker" in t.user_attrs
                   and (sampler != "paired" or t.user_attrs.get("k", -1) < trials)
                   for t in self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))

    def requeue_lost(self, search: SearchConfig, sampler: str, trials: int,
                     grace: int) -> None:
        """Fail the running trials whose worker fell silent or died before its first
        heartbeat (`fail_lost_trials`), and queue their k again."""
        fail_lost_trials(self.study, grace)
        _queue(self.study, search, sampler, trials)


def run_search(
    train_scenes: list[LabelledScene],
    dev_scenes: list[LabelledScene],
    archs: Sequence[str],
    transforms: Sequence[int],
    trials: int,
    search: SearchConfig,
    storage: str = DEFAULT_STORAGE,
    study: str = DEFAULT_STUDY,
    minutes: float | None = None,
    sampler: str = "paired",
    pruner: str = DEFAULT_PRUNER,
    command: str = "",
    log: TextIO | None = None,
    train_log: TextIO | None = None,
    grace: int = GRACE_S,
) -> list[optuna.trial.FrozenTrial]:
    """Run trials 0..trials-1 of every (arch, transform) on the shared study, round-robin.

    Trials already recorded (by any process) are not run again. No trial is
    started after `minutes`; a running one stops at the end of an epoch past its
    own cap (`search.trial_minutes`). With nothing left to start while other
    workers still run trials, this one waits for them, and reruns any whose
    worker fell silent for `grace` seconds, so that the search is complete when
    its last worker returns. Returns the trials this call finished.
    """
    log = log or sys.stdout  # looked up per call: a caller may have replaced sys.stdout
    for a in archs:
        if a not in ALL_ARCHS:
            raise ValueError(f"unknown architecture {a!r} (known: {ALL_ARCHS})")
    if sampler not in SAMPLERS or pruner not in PRUNERS:
        raise ValueError(f"sampler must be in {SAMPLERS}, pruner in {sorted(PRUNERS)}")
    quiet_optuna()
    rdb = open_storage(storage, grace=grace)
    cells = [_Cell(a, t, open_study(rdb, study_name(study, a, t), a, t, search, sampler, pruner,
                                    trials, grace))
             for t in transforms for a in archs]
    total = trials * len(cells)
    done = sum(c.n_trials() for c in cells) if sampler == "tpe" else \
        total - sum(len(c.waiting_ks(trials)) for c in cells)
    print(f"search: {done} of {total} trials done or running in study {study!r} of "
          f"{hide_password(storage)}, "
          f"{total - done} to run (budget {minutes if minutes else '∞'} min; sampler {sampler}, "
          f"pruner {pruner})", file=log, flush=True)
    quiet_cm = open(os.devnull, "w") if train_log is None else contextlib.nullcontext(train_log)
    with quiet_cm as quiet:
        worker = _Worker(cells, search, sampler, trials, grace, log, time.monotonic())
        return worker.run(minutes, lambda cell, cap: _Objective(
            cell.arch, cell.transform, search, sampler, trials, cap, train_scenes, dev_scenes,
            command, quiet))


class _Worker:
    """`run_search`'s loop: the next queued trial of any cell, or a wait for other workers'."""

    def __init__(self, cells: list[_Cell], search: SearchConfig, sampler: str, trials: int,
                 grace: int, log: TextIO, t0: float) -> None:
        self.cells, self.search, self.sampler, self.trials = cells, search, sampler, trials
        self.grace, self.log, self.t0 = grace, log, t0
        self.finished: list[optuna.trial.FrozenTrial] = []
        self._waiting, self._next_check = False, 0.0  # said so already; next look for lost

    def run(self, minutes: float | None,
            objective: Any) -> list[optuna.trial.FrozenTrial]:
        """Trials until none is left to start or run, or `minutes` are up; the finished ones.

        ``objective(cell, cap_minutes)`` makes the objective of a trial of `cell`.
        """
        while True:
            elapsed = (time.monotonic() - self.t0) / 60
            cell = _next_cell(self.cells, self.trials, self.sampler)
            running = 0 if cell is not None else sum(c.n_running(self.trials, self.sampler)
                                                      for c in self.cells)
            if cell is None and not running:
                return self.finished
            if minutes is not None and elapsed >= minutes:
                print(f"search: budget of {minutes} min reached (rerun the same command to "
                      "continue)", file=self.log, flush=True)
                return self.finished
            if cell is None:  # the rest is running elsewhere: wait, take over what is lost
                self._wait(running)
                continue
            self._waiting = False
            cap = self.search.trial_minutes if minutes is None else min(
                self.search.trial_minutes, minutes - elapsed)
            self._run_one(cell, objective(cell, cap))
            self._requeue_lost()  # what a dead worker lost meanwhile

    def _wait(self, running: int) -> None:
        if not self._waiting:
            self._waiting = True
            print(f"search: nothing left to start; waiting for {running} trial(s) running in "
                  f"other workers (one silent for {self.grace} s is rerun here)",
                  file=self.log, flush=True)
        time.sleep(min(WAIT_POLL_S, heartbeat_s(self.grace)))
        if time.monotonic() >= self._next_check:  # heartbeats change no faster than this
            self._next_check = time.monotonic() + heartbeat_s(self.grace)
            self._requeue_lost()

    def _requeue_lost(self) -> None:
        for c in self.cells:
            c.requeue_lost(self.search, self.sampler, self.trials, self.grace)

    def _run_one(self, cell: _Cell, objective: Any) -> None:
        ran: list[optuna.trial.FrozenTrial] = []
        cell.study.optimize(objective, n_trials=1, catch=(RuntimeError, ValueError, SkippedTrial),
                            callbacks=[lambda _s, t: ran.append(t)])
        for t in ran:
            if "skipped" in t.user_attrs:
                continue
            self.finished.append(t)
            seconds = t.user_attrs.get("seconds", 0.0)
            print(f"[{len(self.finished)}] {cell.arch} T{cell.transform} trial "
                  f"{t.user_attrs.get('k')}: {_outcome(t)} ({seconds:.0f} s; "
                  f"{(time.monotonic() - self.t0) / 60:.1f} min in all)", file=self.log,
                  flush=True)


def _next_cell(cells: list[_Cell], trials: int, sampler: str) -> _Cell | None:
    """The cell whose next trial comes first in (k, transform, arch) order, or None: all done."""
    best, best_k = None, None
    for c in cells:
        if sampler == "paired":
            ks = c.waiting_ks(trials)
            k = ks[0] if ks else None
        else:
            n = c.n_trials()
            k = n if n < trials else None
        if k is not None and (best_k is None or k < best_k):
            best, best_k = c, k
    return best


def _outcome(t: optuna.trial.FrozenTrial) -> str:
    sizes = describe_trial(t.user_attrs.get("arch", ""), t.user_attrs.get("model_config", {}),
                           t.user_attrs.get("train_config", {}))
    if t.state == TrialState.COMPLETE:
        return (f"{sizes}: dev {t.value:.5f} @ epoch {t.user_attrs['best_epoch']}/"
                f"{t.user_attrs['epochs_run']}")
    if t.state == TrialState.PRUNED:
        return f"{sizes}: pruned after epoch {t.user_attrs.get('epochs_run')}"
    return f"failed: {t.user_attrs.get('error', 'interrupted')}"


def describe_trial(arch: str, mc: dict[str, Any], tc: dict[str, Any]) -> str:
    """One trial's sizes in a few words: layers × width, heads, batch, learning rate."""
    if not mc or not tc:
        return "?"
    width = mc["hidden"] if "arch" in mc else mc["hidden"] * mc["heads"]  # gat: units per head
    heads = f", {mc['heads']} heads" if arch == "gat" or arch.startswith("rgcn_gat") else ""
    return f"{mc['layers']}×{width}{heads}, batch {tc['batch_size']}, lr {tc['lr']:.2g}"


class _Objective:
    """Train one trial of one (arch, transform); its value is the best epoch's dev MSE."""

    def __init__(self, arch: str, transform: int, search: SearchConfig, sampler: str,
                 trials: int, cap_minutes: float, train_scenes: list[LabelledScene],
                 dev_scenes: list[LabelledScene], command: str, log: TextIO) -> None:
        self.arch, self.transform, self.search, self.sampler = arch, transform, search, sampler
        self.trials = trials
        self.cap, self.train_scenes, self.dev_scenes = cap_minutes, train_scenes, dev_scenes
        self.command, self.log = command, log

    def _k(self, trial: optuna.Trial) -> int:
        k = trial.user_attrs.get("k")
        if k is None and self.sampler == "paired":  # the queue ran dry between look and pop
            trial.set_user_attr("skipped", "no queued trial left: another worker took it")
            raise SkippedTrial("queue empty")
        if k is None:
            trial.set_user_attr("k", trial.number)
            return trial.number
        if k >= self.trials:  # queued by a run with a larger --trials: left to such a run
            trial.set_user_attr("skipped", f"k={k} is beyond this run's --trials {self.trials}")
            raise SkippedTrial(f"k={k} >= {self.trials}")
        for other in trial.study.get_trials(deepcopy=False):
            # finished ones always win; of two queued or running copies, the older one does
            if other.number != trial.number and other.user_attrs.get("k") == k and _covered(
                other) and (other.state not in (TrialState.WAITING, TrialState.RUNNING)
                            or other.number < trial.number):
                trial.set_user_attr("skipped", f"duplicate of trial #{other.number}")
                raise SkippedTrial(f"k={k} is trial #{other.number}'s")
        return int(k)

    def __call__(self, trial: optuna.Trial) -> float:
        # first: a trial whose worker dies names it (host:pid) in the record
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        k = self._k(trial)
        h = suggest(trial, self.search)
        mc, tc = trial_configs(self.arch, self.transform, k, self.search, h)
        tc = dataclasses.replace(tc, max_minutes=self.cap)
        for key, value in {"arch": self.arch, "transform": self.transform,
                           "model_config": dataclasses.asdict(mc),
                           "train_config": dataclasses.asdict(tc), "command": self.command,
                           "host": host_info(tc.threads)}.items():
            trial.set_user_attr(key, value)
        t0 = time.monotonic()
        history: list[list[float]] = []

        def on_epoch(row: dict[str, Any]) -> None:
            history.append([row["epoch"], round(row["train_mse"], 6), round(row["dev_mse"], 6)])
            trial.report(row["dev_mse"], row["epoch"])
            if trial.should_prune():
                self._record(trial, history, row["best_epoch"], t0)
                raise optuna.TrialPruned(f"dev MSE {row['dev_mse']:.5f} at epoch {row['epoch']}")

        try:
            model, info = train(self.train_scenes, self.dev_scenes, mc, tc, self.log, on_epoch)
        except (RuntimeError, ValueError) as exc:  # e.g. out of memory: record, go on
            trial.set_user_attr("error", str(exc)[:300])
            trial.set_user_attr("seconds", time.monotonic() - t0)
            raise
        trial.set_user_attr("params", sum(p.numel() for p in model.parameters()))
        self._record(trial, history, info["best_epoch"], t0)
        return float(info["best_dev_mse"])

    @staticmethod
    def _record(trial: optuna.Trial, history: list[list[float]], best_epoch: int,
                t0: float) -> None:
        trial.set_user_attr("history", history)
        trial.set_user_attr("best_epoch", best_epoch)
        trial.set_user_attr("epochs_run", len(history))
        trial.set_user_attr("seconds", time.monotonic() - t0)
        trial.set_user_attr("finished", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
