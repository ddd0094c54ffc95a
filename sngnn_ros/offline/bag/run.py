"""`sngnn bag` from start to end: set up, replay the bag, report (docs/bags.md).

`prepare` opens the bag, reads the configuration and checks every topic it
needs before anything is computed; `replay_into` runs the replay and writes
OUT, scoring maps ahead in the pool while the writing keeps the bag's order;
`Outcome` is what is reported (printed, ``--json``, ``--summary``).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...core.resources import default_model_path
from ...estimator.node_config import EstimatorConfig
from ...estimator.pipeline import PEOPLE
from .maps import MapPool
from .options import bag_config, remap, resolve
from .output import OUTPUTS, BagOutput
from .replay import Copy, MapItem, Message, Replay, Report
from .source import BagError, BagSource, TopicPlan
from .types import RosbagsClasses

__all__ = ["BagJob", "Outcome", "prepare", "replay_into", "start_replay", "warnings"]

COPY_CHOICES = ("all", "inputs", "none")


@dataclass
class BagJob:
    """An opened bag, the configuration, and what is read from it."""

    source: BagSource
    cfg: EstimatorConfig
    remaps: dict[str, str]
    model_path: str
    report: Report
    replay: Replay | None = None
    plan: TopicPlan | None = None


@dataclass
class Outcome:
    """What a run did (`replay_into`)."""

    duration_s: float = 0.0
    wall_s: float = 0.0  # the replay's, the model loaded [s]
    startup_s: float = 0.0  # opening the bag, loading the model, starting the workers [s]
    maps: int = 0
    messages: int = 0
    most_people: int = 0
    compliance: list[tuple[float, float]] = field(default_factory=list)  # (t [s], score)
    rejected: dict[str, int] = field(default_factory=dict)  # 'kind/reason' -> count
    late: int = 0
    not_copied: dict[str, str] = field(default_factory=dict)  # bag topic -> why

    @property
    def realtime_factor(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("nan")

    def as_json(self, jobs: int) -> dict[str, Any]:
        return {"duration_s": round(self.duration_s, 3), "wall_s": round(self.wall_s, 3),
                "startup_s": round(self.startup_s, 3),
                "realtime_factor": round(self.realtime_factor, 2), "maps": self.maps,
                "messages": self.messages, "jobs": jobs, "most_people": self.most_people,
                "rejected": self.rejected}


def prepare(bag: Path, params: list[str], files: list[Path], rules: list[str],
            show: Callable[[str], None]) -> BagJob:
    """Open and check everything before any map (module doc).

    Raises:
        OptionError, BagError: a bad parameter or remapping, an unreadable bag, a missing
            or misnamed topic (the message lists the bag's topics).
    """
    notes: list[str] = []
    cfg = bag_config(params, files, notes)
    for note in notes:
        show(note)
    remaps = remap(rules)
    model_path = str(cfg.model_path or default_model_path())
    source = BagSource(bag)
    if not source.connections:
        source.close()
        raise BagError(f"{bag}: the bag has no topics")
    return BagJob(source, cfg, remaps, model_path, Report(show))


def start_replay(job: BagJob, pool: MapPool) -> None:
    """The replay of `job` on `pool`, its topics checked against the bag."""
    job.replay = Replay(job.cfg, pool, RosbagsClasses(job.source.store), job.report,
                        job.model_path)
    job.plan = job.replay.plan(job.remaps)
    job.source.check(job.plan)


def output_names(remaps: dict[str, str]) -> dict[str, str]:
    """The node's output names -> the topics written (its remappings applied)."""
    return {name: remaps.get(resolve(name), resolve(name)) for name in OUTPUTS}


def replay_into(job: BagJob, out: Path, copy: str = "all",
                progress: Callable[[float], None] | None = None) -> Outcome:
    """Replay `job` into `out` (`BagOutput`: complete or not there); the outcome.

    Raises:
        BagError: the bag turned out truncated or corrupt, or no map could be made.
    """
    replay, plan = job.replay, job.plan
    assert replay is not None and plan is not None
    outcome, t0 = Outcome(), time.perf_counter()
    start = job.source.start_ns
    read = set(plan.reads)
    ahead = 2 * replay.pool.jobs  # maps scored ahead of the writing
    with BagOutput(out, job.source.store, output_names(job.remaps)) as bag_out:
        queue: deque[Any] = deque()
        for item in replay.run(job.source.messages(read)):
            queue.append(item)
            if isinstance(item, Copy):
                outcome.messages += 1
                if progress is not None:
                    progress((item.log_ns - start) * 1e-9)
            _drain(queue, bag_out, replay, outcome, copy, read, ahead, start)
        _drain(queue, bag_out, replay, outcome, copy, read, 0, start)
        outcome.rejected = {f"{k}/{r}": n
                            for (k, r), n in sorted(replay.intake.rejected.items())}
        error = no_map_error(outcome, job)
        if error:
            raise BagError(error)  # OUT is not written
        outcome.not_copied = dict(bag_out.not_copied)
    outcome.wall_s = time.perf_counter() - t0
    outcome.duration_s = max(0.0, (job.source.end_ns - start) * 1e-9)
    outcome.late = replay.late
    return outcome


def _drain(queue: deque[Any], out: BagOutput, replay: Replay, outcome: Outcome, copy: str,
           read: set[str], ahead: int, start: int) -> None:
    """Write the queue's head while it is ready; wait for maps past `ahead` pending ones."""
    while queue:
        head = queue[0]
        if isinstance(head, MapItem) and not head.future.done() \
                and sum(isinstance(i, MapItem) for i in queue) <= ahead:
            return
        queue.popleft()
        _write(head, out, replay, outcome, copy, read, start)


def _write(item: Any, out: BagOutput, replay: Replay, outcome: Outcome, copy: str,
           read: set[str], start: int) -> None:
    if isinstance(item, Copy):
        if copy == "all" or (copy == "inputs" and item.conn.topic in read):
            out.copy(item.conn, item.log_ns, item.raw)
        return
    messages = [item] if isinstance(item, Message) \
        else replay.map_messages(item, item.future.result())
    if isinstance(item, MapItem):
        outcome.maps += 1
        outcome.most_people = max(outcome.most_people, len(item.ready.scene.humans))
    for m in messages:
        out.publish(m.topic, m.log_ns, m.msg)
        if m.topic == "compliance":
            outcome.compliance.append(((m.log_ns - start) * 1e-9, float(m.msg.data)))


def _people_topic(job: BagJob) -> str:
    return next((r.topic for r in job.plan.reads.values() if r.kind == PEOPLE), "?") \
        if job.plan else "?"


def no_map_error(outcome: Outcome, job: BagJob) -> str | None:
    """Why not a single map could be made from the bag, or None."""
    if outcome.maps:
        return None
    why = job.report.first.get("map/missing") or job.report.first.get("map/stale") \
        or job.report.first.get("map/room") or "no input ever made a usable scene"
    refused = ", ".join(f"{k}: {n}" for k, n in outcome.rejected.items()) or "none"
    return (f"no costmap could be made from the bag: {why} (people from "
            f"{_people_topic(job)}; messages refused: {refused})")


def warnings(outcome: Outcome, job: BagJob) -> list[str]:
    """What a finished run should say (docs/bags.md, "Bad input")."""
    notes = [f"{n} message(s) of {key} refused (the first: {job.report.first.get(key, '?')})"
             for key, n in outcome.rejected.items()]
    notes += [f"{topic} of the bag is not in the output: {why}"
              for topic, why in outcome.not_copied.items()]
    if outcome.late:
        notes.append(f"{outcome.late} message(s) out of receive-time order: read at the "
                     "clock of the message before")
    if outcome.most_people == 0:
        notes.append(f"no person in any message of {_people_topic(job)}: every map is the "
                     "empty room's (no social cost)")
    return notes
