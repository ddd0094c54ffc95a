"""Where the network runs: in a worker process of its own (the default), or in this one.

The estimator node handles hundreds of messages a second in Python. In one
interpreter that work and the inference threads take turns holding the GIL,
and inference, which gives the GIL up and takes it back hundreds of times per
map (every matmul, every kernel pass), waits behind the message callbacks
each time: a 40 ms map took over a second at 100 Hz input (issue #10).
`ProcessScorer` therefore runs the model in a child process, so message
handling can never starve it; `LocalScorer` runs it in the caller's process
(tests, tools, and ``inference_process: false``). Both have the same API:

- ``costmap(job, should_stop)`` makes the costmap of a `MapJob`, plus the
  score at the robot's pose. ``should_stop()`` is polled while it runs; once
  it returns True the map is abandoned between two slices of poses and
  `Cancelled` is raised (how the node drops a map its inputs have overtaken).
- ``score(key, scene, poses)`` scores arbitrary poses (the service). It runs
  beside ``costmap`` (own thread, own pipe), so it never waits for a map.

Plans (`ComplianceEstimator.plan`) are cached per scene ``key``: a map and the
service calls made on the same inputs plan the scene once per thread.

The worker process is started with the ``spawn`` method (never fork a process
that has started DDS threads). It ignores SIGINT and SIGTERM from the start:
it is spawned through a small ``/bin/sh`` script that ignores both and then
executes this Python (an ignored signal stays ignored across ``exec``, and
Python then installs no KeyboardInterrupt handler), so a Ctrl-C that reaches
the whole process group during start-up cannot interrupt its imports with a
traceback (a signal mask would not do: the spawn resets it in the child).
The parent stops it. It exits when its parent's end of the pipes closes, or when the
parent is gone (a watchdog thread), with ``os._exit``: no interpreter
finalisation, whose C++ destructors could run while a daemon thread is inside
torch ("terminate called without an active exception", SIGABRT, issue #25).
`ProcessScorer.close` closes the pipes, waits `CLOSE_GRACE_S` and kills it.
"""

from __future__ import annotations

import _thread
import atexit
import multiprocessing as mp
import os
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..core.adaptive import AdaptiveSettings, EvaluationCancelled
from ..core.costmap import Costmap, GridGeometry, HeadingPolicy, compute_costmap
from ..core.nearest import Nearest
from ..core.scene import Scene

if TYPE_CHECKING:  # torch is imported only where the model is loaded: with the worker
    from ..core.engine import ComplianceEstimator, ScenePlan  # process, not in the node

__all__ = [
    "Cancelled",
    "close_all",
    "LocalScorer",
    "MapJob",
    "MapResult",
    "ProcessScorer",
    "Scorer",
    "ScorerError",
    "make_scorer",
]

SLICE_POSES = 4096  # a map is scored in slices of this many poses; cancellation point
POLL_S = 0.005  # how often a waiting ProcessScorer call looks at should_stop [s]
CLOSE_GRACE_S = 0.5  # close(): how long the worker may take to exit by itself [s]
PARENT_CHECK_S = 0.5  # how often the worker checks that its parent is alive [s]
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_LIVE: set[ProcessScorer] = set()  # not closed yet: killed at exit (see close_all)
_SPAWN_LOCK = threading.Lock()  # the spawn's executable is a module global of multiprocessing
_EXITING = threading.Event()  # set by close_all: no new worker starts
_SCRIPTS: set[str] = set()  # folders of `_shield_script` not removed yet (close_all does)


class ScorerError(RuntimeError):
    """The model could not be loaded, or the worker process died; the message says why."""


class Cancelled(Exception):  # noqa: N818 - a control-flow signal, not an error
    """A map was abandoned because ``should_stop()`` returned True."""


@dataclass(frozen=True)
class MapJob:
    """Everything one costmap needs (picklable: it crosses to the worker process).

    Attributes:
        key: identifies the scene (the same key means the same scene: plans are reused).
        robot: the robot's pose (x [m], y [m], yaw [rad]) to score as well, or None.
    """

    key: Hashable
    scene: Scene
    grid: GridGeometry
    headings: HeadingPolicy
    outside: int
    robot: tuple[float, float, float] | None = None
    evaluation: str = "exact"  # or "adaptive" (sngnn_ros.core.adaptive)
    adaptive: AdaptiveSettings | None = None
    outline: Any = None  # the room as given, when the scene's is it as learned (compute_costmap)


@dataclass(frozen=True)
class MapResult:
    """A finished map: the costmap, the score at the robot pose, the compute time."""

    costmap: Costmap
    robot_score: float | None
    compute_s: float  # wall time the scorer spent on it [s]


class Scorer(Protocol):
    def costmap(self, job: MapJob, should_stop: Callable[[], bool] | None = None) -> MapResult: ...

    def score(self, key: Hashable, scene: Scene,
              poses: NDArray[np.float64]) -> NDArray[np.float32]: ...

    def set_chunk(self, chunk: int) -> None: ...

    def describe(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class _SlicedEstimator:
    """`ComplianceEstimator` that scores in slices and stops when asked (duck-typed for
    `compute_costmap`, which only calls ``plan`` and ``score_plan``)."""

    def __init__(self, estimator: ComplianceEstimator, should_stop: Callable[[], bool]) -> None:
        self._est = estimator
        self._should_stop = should_stop

    def plan(self, scene: Scene) -> ScenePlan:
        return self._est.plan(scene)

    def score_plan(self, plan: ScenePlan, poses: NDArray[np.float64]) -> NDArray[np.float32]:
        poses = np.asarray(poses, dtype=np.float64)
        out = np.empty(len(poses), dtype=np.float32)
        for i in range(0, len(poses), SLICE_POSES):
            if self._should_stop():
                raise Cancelled()
            out[i:i + SLICE_POSES] = self._est.score_plan(plan, poses[i:i + SLICE_POSES])
        return out


class _PlanCache:
    """The plan of the last scene seen, per thread."""

    def __init__(self, estimator: ComplianceEstimator) -> None:
        self._est = estimator
        self._local = threading.local()

    def get(self, key: Hashable, scene: Scene) -> ScenePlan:
        cached = getattr(self._local, "entry", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        plan = self._est.plan(scene)
        self._local.entry = (key, plan)
        return plan


def _make_map(est: ComplianceEstimator, plans: _PlanCache, job: MapJob,
              should_stop: Callable[[], bool] | None) -> MapResult:
    t0 = time.perf_counter()
    plan = plans.get(job.key, job.scene)
    scorer: Any = est if should_stop is None else _SlicedEstimator(est, should_stop)
    try:
        cm = compute_costmap(scorer, job.scene, job.grid, job.headings, outside=job.outside,
                             plan=plan, evaluation=job.evaluation,  # type: ignore[arg-type]
                             adaptive=job.adaptive, should_stop=should_stop,
                             outline=job.outline)
    except EvaluationCancelled as exc:
        raise Cancelled() from exc
    robot_score = None
    if job.robot is not None:
        robot_score = float(est.score_plan(plan, np.asarray([job.robot]))[0])
    return MapResult(cm, robot_score, time.perf_counter() - t0)


def _describe(est: ComplianceEstimator, model_path: str) -> dict[str, Any]:
    return {"model": model_path, "backend": est.backend, "workers": est.workers,
            "nearest_people": est.nearest.people, "nearest_objects": est.nearest.objects,
            "pid": os.getpid()}


class LocalScorer:
    """The model in this process (the caller's threads run it)."""

    def __init__(self, model_path: str, chunk: int, workers: int | None,
                 nearest: Nearest | None = None) -> None:
        try:
            from ..core.engine import ComplianceEstimator

            self._est = ComplianceEstimator.load(model_path, chunk=chunk, workers=workers,
                                                 nearest=nearest)
        except Exception as exc:  # noqa: BLE001 - any load failure is a clear start-up error
            raise ScorerError(f"cannot load the model '{model_path}': {exc}") from exc
        self._plans = _PlanCache(self._est)
        self._info = _describe(self._est, model_path) | {"process": "in-process"}

    def costmap(self, job: MapJob, should_stop: Callable[[], bool] | None = None) -> MapResult:
        return _make_map(self._est, self._plans, job, should_stop)

    def score(self, key: Hashable, scene: Scene,
              poses: NDArray[np.float64]) -> NDArray[np.float32]:
        return self._est.score_plan(self._plans.get(key, scene), poses)

    def set_chunk(self, chunk: int) -> None:
        self._est.chunk = chunk

    def describe(self) -> dict[str, Any]:
        return dict(self._info)

    def close(self) -> None:
        pass


# ------------------------------------------------------------- the worker process
def _watch_parent(parent_pid: int) -> None:
    """The worker's watchdog: exit when the parent is gone (killed: no EOF may come)."""
    while os.getppid() == parent_pid:
        time.sleep(PARENT_CHECK_S)
    os._exit(0)


def _worker_main(model_path: str, chunk: int, workers: int | None, map_conn: Any,
                 score_conn: Any, cancel: Any, parent_pid: int = 0,
                 nearest: Nearest | None = None) -> None:
    """Entry point of the worker process: load, say ready, serve both pipes until EOF.

    Never returns: the process ends with ``os._exit`` (module docstring).
    """
    for sig in _STOP_SIGNALS:  # ignored since the spawn (_shield_script); and where it
        signal.signal(sig, signal.SIG_IGN)  # could not be made, from here on
    if parent_pid:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    try:
        _serve(model_path, chunk, workers, map_conn, score_conn, cancel, nearest)
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(0)


def _serve(model_path: str, chunk: int, workers: int | None, map_conn: Any,
           score_conn: Any, cancel: Any, nearest: Nearest | None = None) -> None:
    try:
        from ..core.engine import ComplianceEstimator

        est = ComplianceEstimator.load(model_path, chunk=chunk, workers=workers,
                                       nearest=nearest)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which fails to start
        map_conn.send(("error", f"cannot load the model '{model_path}': "
                                f"{type(exc).__name__}: {exc}"))
        return
    plans = _PlanCache(est)
    map_conn.send(("ready", _describe(est, model_path) | {"process": "worker process"}))
    t = threading.Thread(target=_serve_scores, args=(est, plans, score_conn), daemon=True)
    t.start()
    while True:
        try:
            msg = map_conn.recv()
        except (EOFError, OSError):
            return  # the parent went away
        if msg[0] == "chunk":
            est.chunk = msg[1]
            continue
        _, job_id, job = msg
        try:
            result = _make_map(est, plans, job, lambda jid=job_id: cancel.value == jid)
            map_conn.send(("ok", job_id, result))
        except Cancelled:
            map_conn.send(("cancelled", job_id, None))
        except Exception as exc:  # noqa: BLE001 - the parent re-raises it
            map_conn.send(("raised", job_id, _portable(exc)))


def _serve_scores(est: ComplianceEstimator, plans: _PlanCache, conn: Any) -> None:
    while True:
        try:
            key, scene, poses = conn.recv()
        except (EOFError, OSError):
            return
        try:
            conn.send(("ok", est.score_plan(plans.get(key, scene), poses)))
        except Exception as exc:  # noqa: BLE001 - the parent re-raises it
            conn.send(("raised", _portable(exc)))


def _portable(exc: Exception) -> Exception:
    """`exc` if it survives pickling, else a RuntimeError with its text."""
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:  # noqa: BLE001
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def close_all() -> None:
    """Kill the worker of every scorer not closed yet (a start-up or a close cut short);
    no new one starts from now on (a process exiting must not leave a child half
    spawned, reading an empty pipe, `_start_shielded`).

    Runs at exit too: registered after multiprocessing's own exit hook, so it
    runs first (that one would terminate() and then wait for a worker that
    ignores SIGTERM).
    """
    with _SPAWN_LOCK:  # a start in progress completes first
        _EXITING.set()
    for scorer in list(_LIVE):
        scorer.close(grace_s=0.0)
    for folder in list(_SCRIPTS):  # one whose removal an interrupt cut short
        _drop_script(folder)


atexit.register(close_all)


def _shield_script() -> tuple[str | None, str | None]:
    """A ``/bin/sh`` script that runs this Python with SIGINT and SIGTERM ignored, and its
    temporary folder (the caller removes it once the child runs Python); (None, folder or
    None) where none can run (no /bin/sh, a temporary folder mounted noexec): the worker
    then ignores them from its first line."""
    if not os.access("/bin/sh", os.X_OK):
        return None, None
    folder = tempfile.mkdtemp(prefix="sngnn-spawn-")
    _SCRIPTS.add(folder)
    if os.statvfs(folder).f_flag & os.ST_NOEXEC:
        return None, folder
    path = os.path.join(folder, "python")
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"#!/bin/sh\ntrap '' INT TERM\nexec {shlex.quote(sys.executable)} \"$@\"\n")
    os.chmod(path, 0o700)
    return path, folder


def _drop_script(folder: str | None) -> None:
    """Remove a folder of `_shield_script` (None: nothing)."""
    if folder:
        shutil.rmtree(folder, ignore_errors=True)
        _SCRIPTS.discard(folder)


def _start_shielded(proc: Any) -> str | None:
    """Start a spawn-context process through `_shield_script` (see the module docstring);
    returns the script's folder, for the caller to remove once the child runs Python
    (None: there is none).

    The start runs in a thread of its own and always completes: a signal
    handler raises in the main thread only, and a KeyboardInterrupt there
    between the child's spawn and the write of its start-up data would leave
    the child reading an empty pipe ("EOFError: Ran out of input", with a
    traceback, issue #25). An interrupt of the wait is re-raised once the
    start is done, so the caller then stops a child that started properly.
    Starts are serialised (`_SPAWN_LOCK`), and `close_all` takes the same lock:
    the process never exits between a child's spawn and its start-up data.
    """
    from multiprocessing import spawn

    failure: list[BaseException] = []
    folder: list[str | None] = [None]
    done = threading.Event()  # not Thread.join: Python 3.11's join, interrupted, can
                              # mark a thread still running as stopped

    def start() -> None:
        try:
            with _SPAWN_LOCK:
                if _EXITING.is_set():
                    raise ScorerError("the process is exiting: no new inference process")
                shield, folder[0] = _shield_script()
                before = spawn.get_executable()
                if shield:
                    spawn.set_executable(shield)
                try:
                    proc.start()
                finally:
                    spawn.set_executable(before)
        except BaseException as exc:  # handed to the caller
            failure.append(exc)
        finally:
            done.set()

    # one C call, not threading.Thread.start, whose own wait for the thread an interrupt
    # can cut short after the thread began: here the start has either not begun or runs
    _thread.start_new_thread(start, ())
    interrupt: KeyboardInterrupt | None = None
    while True:
        try:  # the loop's test inside the try too: a signal's handler runs at any Python
            while not done.is_set():  # call, done.is_set() included
                done.wait(0.05)
            break
        except KeyboardInterrupt as exc:  # a stop: finish the start first
            interrupt = exc
    if failure:
        _drop_script(folder[0])
        raise failure[0]
    if interrupt is not None:
        _drop_script(folder[0])  # the caller kills the child
        raise interrupt
    return folder[0]


class ProcessScorer:
    """The model in a worker process of its own (see the module docstring).

    Args:
        abort: polled while the worker loads the model and while a call waits
            for it; True (the node is shutting down) ends the wait with
            `ScorerError` (the worker is killed when it was starting).

    Raises:
        ScorerError: the worker did not start or could not load the model, or
            `abort` turned True meanwhile.
    """

    def __init__(self, model_path: str, chunk: int, workers: int | None,
                 start_timeout_s: float = 120.0,
                 abort: Callable[[], bool] | None = None,
                 nearest: Nearest | None = None) -> None:
        ctx = mp.get_context("spawn")
        self._abort = abort or (lambda: False)
        self._map, map_child = ctx.Pipe()
        self._score, score_child = ctx.Pipe()
        self._cancel = ctx.Value("q", -1, lock=False)
        self._proc = ctx.Process(target=_worker_main, name="sngnn-inference", daemon=True,
                                 args=(model_path, chunk, workers, map_child, score_child,
                                       self._cancel, os.getpid(), nearest))
        self._map_lock = threading.Lock()
        self._score_lock = threading.Lock()
        self._next_id = 0
        self._dead = False
        self._closed = False
        self._killed = False
        self.exitcode: int | None = None  # the worker's, once closed
        _LIVE.add(self)
        try:
            folder = _start_shielded(self._proc)
            try:
                map_child.close()
                score_child.close()
                self._await_ready(model_path, start_timeout_s)
            finally:  # ready (it runs Python) or stopped: the script is not needed any more
                _drop_script(folder)
        except BaseException:  # KeyboardInterrupt included: never leave the worker behind
            self.close(grace_s=0.0)
            raise

    def _await_ready(self, model_path: str, start_timeout_s: float) -> None:
        deadline = time.monotonic() + start_timeout_s
        while not self._map.poll(0.05):
            if not self._proc.is_alive():
                raise ScorerError(f"the inference process exited with code "
                                  f"{self._proc.exitcode} before loading the model")
            if self._abort():
                raise ScorerError("start-up interrupted (shutting down) while the inference "
                                  "process loaded the model")
            if time.monotonic() > deadline:
                raise ScorerError(f"the inference process did not load the model within "
                                  f"{start_timeout_s:g} s")
        kind, payload = self._map.recv()
        if kind != "ready":
            raise ScorerError(payload)
        self._info = dict(payload)

    def _send(self, conn: Any, message: Any) -> None:
        """`conn.send(message)`; a closed pipe (the process died) is a ScorerError."""
        try:
            conn.send(message)
        except (OSError, ValueError) as exc:  # BrokenPipeError; ValueError: closed here
            self._dead = True
            raise ScorerError(f"the inference process went away: {exc!r}") from exc

    def _recv(self, conn: Any, poll: Callable[[], None] | None = None) -> Any:
        try:
            while not conn.poll(POLL_S):
                if not self._proc.is_alive():
                    raise ScorerError(f"the inference process died (exit code "
                                      f"{self._proc.exitcode})")
                if poll is not None:
                    poll()
                if self._abort():  # shutting down: the worker is about to be stopped
                    raise ScorerError("shutting down")
            return conn.recv()
        except (EOFError, OSError) as exc:
            self._dead = True
            raise ScorerError(f"the inference process went away: {exc!r}") from exc
        except ScorerError:
            if not self._abort():
                self._dead = True
            raise

    def costmap(self, job: MapJob, should_stop: Callable[[], bool] | None = None) -> MapResult:
        with self._map_lock:
            self._next_id += 1
            job_id = self._next_id
            self._send(self._map, ("map", job_id, job))

            def poll() -> None:
                if should_stop is not None and self._cancel.value != job_id and should_stop():
                    self._cancel.value = job_id

            while True:
                kind, rid, payload = self._recv(self._map, poll)
                if rid == job_id:
                    break
        if kind == "cancelled":
            raise Cancelled()
        if kind == "raised":
            raise payload
        return payload

    def score(self, key: Hashable, scene: Scene,
              poses: NDArray[np.float64]) -> NDArray[np.float32]:
        with self._score_lock:
            self._send(self._score, (key, scene, np.asarray(poses, dtype=np.float64)))
            kind, payload = self._recv(self._score)
        if kind == "raised":
            raise payload
        return payload

    def set_chunk(self, chunk: int) -> None:
        with self._map_lock:
            self._send(self._map, ("chunk", chunk))

    def describe(self) -> dict[str, Any]:
        return dict(self._info) | {"alive": self.alive}

    @property
    def alive(self) -> bool:
        return not self._dead and self._proc.is_alive()

    @property
    def killed(self) -> bool:
        """close() had to kill the worker (it did not exit within its grace time)."""
        return self._killed

    def close(self, grace_s: float = CLOSE_GRACE_S) -> None:
        """Stop the worker: close the pipes (it exits at EOF), kill it after `grace_s` [s].

        Bounded (about `grace_s` + a kill), whatever the worker is doing: one busy
        with a large request or a map does not read its pipe until it is done,
        and it ignores SIGTERM. Idempotent; `exitcode` is the worker's.
        """
        if self._closed:
            return
        for conn in (self._map, self._score):
            conn.close()
        if self._proc.pid is not None:  # started
            self._proc.join(timeout=grace_s)
            if self._proc.is_alive():
                self._killed = True
                self._proc.kill()
                self._proc.join(timeout=5)
            self.exitcode = self._proc.exitcode
        self._closed = True  # only now: a close cut short is done again at exit
        _LIVE.discard(self)


def make_scorer(model_path: str, chunk: int, workers: int | None,
                in_process: bool = False, abort: Callable[[], bool] | None = None,
                nearest: Nearest | None = None) -> Scorer:
    """The node's scorer: a worker process unless `in_process` (`abort`: `ProcessScorer`);
    `nearest`: how many people and objects the network sees at a pose (default SocNav1's)."""
    if in_process:
        return LocalScorer(model_path, chunk, workers, nearest)
    return ProcessScorer(model_path, chunk, workers, abort=abort, nearest=nearest)
