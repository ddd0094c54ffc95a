"""Scoring the maps of a bag: in this process, or in a pool of worker processes (``--jobs``).

Tracking and the inputs are sequential (each message changes the state the next one
meets), but once `Estimation.prepare_map` has made a map's `MapJob` from a snapshot,
scoring it depends on nothing else. `MapPool.submit` scores a job and returns a
future: with one job at once in this process (`LocalScorer`), with more in worker
processes that each load the model once, when the pool starts (``spawn``; they
ignore Ctrl-C, which the parent handles). Every worker scores with the same number
of threads, so a map is the same, byte for byte, whichever process made it.

`PoolScorer` is the pool as the `Scorer` an `Estimation` holds.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable, Hashable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...core.nearest import Nearest
from ...core.scene import Scene
from ...estimator.scorer import LocalScorer, MapJob, MapResult

__all__ = ["MapPool", "PoolScorer"]

_WORKER: LocalScorer | None = None  # the model of a worker process
WARM_HOLD_S = 0.3  # a start-up task holds its worker this long [s], so each worker gets one


def _start_worker(model_path: str, chunk: int, threads: int, nearest: Nearest) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool
    _WORKER = LocalScorer(model_path, chunk, threads, nearest)


def _ready(hold_s: float) -> int:
    """A worker that has loaded its model (held a moment so that each worker gets one)."""
    time.sleep(hold_s)
    return os.getpid()


def _score(job: MapJob) -> MapResult:
    assert _WORKER is not None
    return _WORKER.costmap(job)


class MapPool:
    """Scores `MapJob`s (module doc).

    Args:
        jobs: maps scored at once (1: in this process).
        threads: threads each map is scored with (the node's ``threads``; 1 by default).
    """

    def __init__(self, model_path: str, chunk: int, nearest: Nearest, jobs: int = 1,
                 threads: int = 1) -> None:
        self.jobs = max(1, int(jobs))
        self._local: LocalScorer | None = None
        self._pool: ProcessPoolExecutor | None = None
        self._info: dict[str, Any] = {"model": model_path, "jobs": self.jobs,
                                      "threads": threads}
        if self.jobs == 1:
            self._local = LocalScorer(model_path, chunk, threads, nearest)
            self._info |= self._local.describe()
        else:
            self._pool = ProcessPoolExecutor(
                self.jobs, mp_context=mp.get_context("spawn"), initializer=_start_worker,
                initargs=(model_path, chunk, threads, nearest))
            self._info |= {"process": f"{self.jobs} worker processes"}
            self._start()

    def _start(self) -> None:
        """Start every worker and load its model now (not during the first maps)."""
        assert self._pool is not None
        pids = {f.result() for f in [self._pool.submit(_ready, WARM_HOLD_S)
                                     for _ in range(self.jobs)]}
        self._info["pids"] = ",".join(map(str, sorted(pids)))

    def submit(self, job: MapJob) -> Future[MapResult]:
        """The map of `job`, being scored (done at once with one job)."""
        if self._pool is not None:
            return self._pool.submit(_score, job)
        assert self._local is not None
        done: Future[MapResult] = Future()
        try:
            done.set_result(self._local.costmap(job))
        except Exception as exc:  # noqa: BLE001 - handed to whoever waits for it
            done.set_exception(exc)
        return done

    def describe(self) -> dict[str, Any]:
        return dict(self._info)

    def close(self, cancel: bool = False) -> None:
        """Stop the workers (`cancel`: drop the maps not started yet)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None


class PoolScorer:
    """A `MapPool` as an `Estimation`'s `Scorer` (``costmap`` waits for its map)."""

    def __init__(self, pool: MapPool) -> None:
        self._pool = pool

    def costmap(self, job: MapJob, should_stop: Callable[[], bool] | None = None) -> MapResult:
        return self._pool.submit(job).result()

    def score(self, key: Hashable, scene: Scene,
              poses: NDArray[np.float64]) -> NDArray[np.float32]:
        raise NotImplementedError("sngnn bag scores maps only")

    def set_chunk(self, chunk: int) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return self._pool.describe()

    def close(self) -> None:
        pass
