"""`sngnn navigate --jobs N`: the benchmark's episodes (or room tasks) on a pool of processes.

Each item (an episode, a task) is driven with every layer at every factor by one call of
a work function that depends on nothing but the item and what the worker was set up with
(the layers' maps, the data), so a run on N processes gives the records of a run in one
process, item for item (`test_navigate.py` checks it). The pool is the standard
library's (`multiprocessing`, spawned processes: each loads the model once, in its
initializer); results come back as items finish and are kept in the items' order.

Ctrl-C (SIGINT) stops the run: the workers ignore it (so none dies in the middle of an
item) and are terminated by the parent, which returns what finished (`Interrupted`
carries it) so that ``--out`` keeps it. A progress bar with an ETA goes to stderr (tqdm,
of the ``bench`` extra; a line per item without it).
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["Interrupted", "run_items"]

_STATE: dict[str, Any] = {}  # a worker's: what its initializer set up, and the work function


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during `run_items`: ``done`` holds the results of the items that finished, by
    item index."""

    def __init__(self, done: dict[int, Any]) -> None:
        super().__init__("interrupted")
        self.done = done


def _init(setup: Callable[..., Any], args: tuple[Any, ...],
          work: Callable[[Any, Any], Any]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool
    _STATE["context"], _STATE["work"] = setup(*args), work


def _call(job: tuple[int, Any]) -> tuple[int, Any]:
    index, item = job
    return index, _STATE["work"](_STATE["context"], item)


def _bar(total: int, quiet: bool) -> Any:
    """A tqdm bar on stderr, or None (not installed, or `quiet`)."""
    if quiet:
        return None
    try:
        from tqdm import tqdm
    except ModuleNotFoundError:
        return None
    return tqdm(total=total, unit="item", file=sys.stderr, dynamic_ncols=True)


def run_items(items: Sequence[Any], setup: Callable[..., Any], args: tuple[Any, ...],
              work: Callable[[Any, Any], Any], jobs: int = 1,
              progress: Callable[[dict[int, Any]], None] | None = None,
              quiet: bool = False) -> list[Any]:
    """``work(setup(*args), item)`` of every item, in the items' order.

    `setup`, `args` and `work` must be picklable (module-level functions) when ``jobs > 1``:
    each of the `jobs` processes calls `setup` once. `progress(done)` after each item, with
    the results so far by item index (for a partial ``--out``).

    Raises:
        Interrupted: Ctrl-C; what finished is in its ``done``.
    """
    done: dict[int, Any] = {}
    bar = _bar(len(items), quiet)

    def finished(index: int, result: Any) -> None:
        done[index] = result
        if bar is not None:
            bar.update(1)
        elif not quiet:
            print(f"item {len(done)}/{len(items)}", file=sys.stderr, flush=True)
        if progress is not None:
            progress(done)

    try:
        if jobs <= 1 or len(items) <= 1:
            context = setup(*args)
            try:
                for index, item in enumerate(items):
                    finished(index, work(context, item))
            except KeyboardInterrupt:
                raise Interrupted(done) from None
            finally:
                close = getattr(context, "close", None)
                if close is not None:
                    close()
        else:
            _pooled(items, setup, args, work, min(jobs, len(items)), finished, done)
    finally:
        if bar is not None:
            bar.close()
    return [done[i] for i in range(len(items))]


def _pooled(items: Sequence[Any], setup: Callable[..., Any], args: tuple[Any, ...],
            work: Callable[[Any, Any], Any], jobs: int,
            finished: Callable[[int, Any], None], done: dict[int, Any]) -> None:
    pool = multiprocessing.get_context("spawn").Pool(jobs, _init, (setup, args, work))
    try:
        for index, result in pool.imap_unordered(_call, list(enumerate(items))):
            finished(index, result)
    except KeyboardInterrupt:
        pool.terminate()
        pool.join()
        raise Interrupted(done) from None
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()
