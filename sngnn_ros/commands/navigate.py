"""`sngnn navigate`: a robot driven through real crowds on each social layer, closed loop
(issue 34; docs/navigation.md)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

HELP = ("closed-loop benchmarks: a robot replaces a real walker in a crowd (--data, "
        "obsmat.txt) or crosses SocNav1 rooms through interactions (--scenes), planning on "
        "each social layer's map at several cost factors; success, clearance, crossings "
        "(issues 34, 44); --ros: the same through the installed estimator over DDS")


ROOM_LAYERS = ("none", "gaussian", "proxemics", "gat", "gat{links=inferred}", "gat{links=none}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..offline.navigate.layers import DEFAULT_LAYERS
    from ..offline.navigate.run import DEFAULT_FACTORS

    data = p.add_mutually_exclusive_group()
    data.add_argument("--data", help="crowds: a sequence folder with obsmat.txt (and "
                      "groups.txt), or a folder of them")
    data.add_argument("--scenes", help="rooms: a SocNav1-format file (JSON lines); the robot "
                      "crosses each scene through an interaction (docs/navigation.md, Rooms)")
    p.add_argument("--layer", nargs="+", default=None,
                   help="layers side by side: none, proxemics, gaussian (personal spaces "
                   "without interaction terms), gat or a checkpoint .pt, each with or "
                   "without +motion, ^K for the node's cost_exponent K (e.g. gat+motion^2), "
                   "and last {NAME=VALUE,...} for other node parameters (e.g. "
                   "'gat+motion{nearest_people=4}') or links=given|inferred|none (what the "
                   "layer is told of who interacts); default: " + " ".join(DEFAULT_LAYERS)
                   + "; with --scenes: " + " ".join(ROOM_LAYERS))
    p.add_argument("--jobs", type=int, default=None, help="processes to run the episodes on "
                   "(default: the CPUs this process may use; the same records as 1)")
    p.add_argument("--factors", type=float, nargs="+", default=list(DEFAULT_FACTORS),
                   help="the planner's social cost factors W: cell cost 1 + W * cost / 252 "
                   "(default " + " ".join(f"{f:g}" for f in DEFAULT_FACTORS) + ")")
    p.add_argument("--episodes", type=int, default=0,
                   help="at most this many episodes (room tasks), spread over the sequences "
                   "(the scenes file) (default 0: all)")
    p.add_argument("--kinds", nargs="+", choices=("people", "object", "control"),
                   help="with --scenes: only the room tasks of these kinds (default: all; "
                   "'people object' for the tasks through an interaction)")
    p.add_argument("--rest", action="store_true",
                   help="run the episodes that --episodes N leaves out instead (to choose "
                   "settings on episodes a run of N does not report)")
    p.add_argument("--shard", default="0/1", metavar="K/N",
                   help="run only the K-th of N interleaved parts of the episodes (0-based; "
                   "default 0/1: all), to split a run over processes; join the parts' --out "
                   "files with --from A.json B.json ...")
    p.add_argument("--figure", help="draw one episode (the crowd or the room, each layer's "
                   "path at the first factor) to this PNG")
    p.add_argument("--figure-episode", type=int, default=0,
                   help="which of the run's episodes --figure draws (default 0: the first)")
    p.add_argument("--out", help="write the JSON result (every episode's record) to this "
                   "file, after every episode (partial: true until the run ends)")
    p.add_argument("--curves", help="draw the trade-off curves (SPL against the time near "
                   "people, each layer through its factors) to this PNG")
    p.add_argument("--from", dest="from_file", nargs="+", help="report results saved by --out "
                   "(partial or whole; several: the shards of one run, and runs of other "
                   "layers on the same episodes, joined) instead of running: tables, "
                   "--curves, --figure, --compare")
    p.add_argument("--compare", nargs=2, action="append", metavar=("A", "B"),
                   help="layer A's curve minus layer B's at equal SPL (the time within 0.5 m "
                   "and 1.2 m of anyone; for rooms also the crossings and their ratio A / B), "
                   "paired over the episodes both ran; may repeat")
    p.add_argument("--by-sequence", action="store_true", help="with --compare: also each "
                   "sequence's episodes (each kind of room task) on their own")
    p.add_argument("--spl-between", nargs=2, type=float, metavar=("W1", "W2"),
                   help="with --compare: only the SPL levels layer B's curve covers between "
                   "its cost factors W1 and W2 (e.g. 3 8)")
    p.add_argument("--timings", action="store_true", help="also print where the run's time "
                   "went, per layer: ms per period in the map (of it the scorer), the "
                   "planner's cell costs and search, and the rest (docs/speed.md)")
    p.add_argument("--search", choices=("dijkstra", "astar"), default="dijkstra",
                   help="the planner's least-cost search: dijkstra (default: scikit-image's "
                   "MCP_Geometric, every record's) or astar (1.6-1.8x faster crowd runs; "
                   "equally cheap paths go along the straight line, so the figures move "
                   "somewhat: docs/speed.md)")
    p.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    p.add_argument("--ros", action="store_true", help="replay the episodes through the "
                   "installed estimator over DDS in real time (people as people_msgs/People, "
                   "the robot's pose; the robot plans on the latest costmap received) for the "
                   "one --layer (gat or a .pt, with or without +motion), then run them in "
                   "process at the same rate (--rate-hz); both side by side, whether they "
                   "agree, and the map's latency")
    p.add_argument("--rate-hz", type=float, default=None, help="the map, plan and control "
                   "rate (default: 5, the node's; 10 with --ros)")
    p.add_argument("--people-msgs", metavar="PREFIX", help="--ros: an install prefix holding "
                   "people_msgs (bash tools/build_people_msgs prints one), put on the replay's "
                   "and the estimator's paths; default: people_msgs importable as it is")


def is_rooms(result: dict) -> bool:
    """Whether a result (run now or read by --from) is of the room benchmark."""
    return "scenes" in result


def run(args: argparse.Namespace) -> int:
    from ..offline.navigate.pool import Interrupted
    from ..offline.navigate.run import format_table, summarise

    try:
        if args.from_file:
            result = _load(args.from_file)
        else:
            if args.rest and not args.episodes:
                raise ValueError("--rest needs --episodes N: it runs the episodes N leaves out")
            result = _through_ros(args) if args.ros else _simulate(args)
        if result is None:
            return 2
        rooms = is_rooms(result)
        summary = summarise(result["records"], _metrics(rooms))
        if args.figure:
            _draw(args, result)
        if args.curves:
            from ..offline.navigate.figure import draw_curves

            metrics = ("crosses", "within_1.2") if rooms else ("within_1.2", "within_0.5")
            print(f"wrote {draw_curves(summary, args.curves, metrics=metrics)}")
    except Interrupted as exc:
        print(f"sngnn navigate: interrupted; {len(exc.done)} finished" +
              (f", kept in {args.out}" if args.out else ""), file=sys.stderr)
        return 130
    except (OSError, ValueError, RuntimeError, KeyError) as exc:
        print(f"sngnn navigate: {exc}", file=sys.stderr)
        return 2
    result["summary"] = summary
    done = "partial: " if result.get("partial") else ""
    what = "room tasks of" if rooms else "episodes of"
    print(f"{done}{result['episodes']} {what} {result.get('scenes', result.get('data', '?'))} "
          f"in {result.get('seconds', math.nan):.0f} s; mean [bootstrap 95 % interval] over "
          "episodes:")
    for folder in dict.fromkeys(row["folder"] for row in summary):
        print(f"\n{folder}:\n" + _table(summary, folder, rooms, format_table))
    if args.compare:
        result["compare"] = _compare(result["records"], args.compare, args.by_sequence, rooms,
                                     args.spl_between)
    if args.timings:
        _print_timings(result)
    if "ros" in result:
        from .navigate_ros import report

        print(report(result))
    text = json.dumps(result)
    if args.out and not args.from_file:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    if args.json:
        print(text)
    return 0


def _print_timings(result: dict) -> None:
    from ..offline.navigate.timing import format_timings

    if not result.get("timings"):
        print("\n--timings: this result holds no timings (saved before they were kept, or "
              "through ROS)")
        return
    print("\nwhere the time went:\n" + format_timings(result["timings"],
                                                     result.get("seconds", math.nan),
                                                     int(result.get("jobs", 1))))


def _metrics(rooms: bool) -> tuple[str, ...]:
    from ..offline.navigate.metrics import METRICS
    from ..offline.navigate.room_metrics import ROOM_METRICS

    return ROOM_METRICS if rooms else METRICS


def _table(summary: list, folder: str, rooms: bool, format_table) -> str:  # noqa: ANN001
    if not rooms:
        return format_table(summary, folder)
    from ..offline.navigate.room_run import format_room_table

    return format_room_table(summary, folder)


#: --compare's metrics: the differences, and (rooms) the crossings' ratios A / B
CROWD_COMPARED = ("within_0.5", "within_1.2")
ROOM_COMPARED = ("crosses", "crosses_people", "crosses_object", "crosses_pair", "o_space",
                 "within_0.5", "within_1.2")
ROOM_RATIOS = ("crosses", "crosses_people", "crosses_object")


def _compare(records: list, pairs: list[list[str]], by_sequence: bool = False,
             rooms: bool = False, between: list[float] | None = None) -> list[dict]:
    """--compare: print each pair's differences at equal SPL, over all episodes and (with
    `by_sequence`) each sequence's (each task kind's); their rows for --json (``folder``: the
    sequence or ``all``; ``ratio``: whether the row is A / B instead of A - B). `between`:
    only the levels B covers between those two factors (`curves.levels_between`)."""
    from dataclasses import asdict

    from ..offline.navigate.curves import compare_curves, format_differences, levels_between

    groups = [("all", records)]
    if rooms:  # the tasks through an interaction (not the controls): the targets' tasks
        groups.append(("interactions", [r for r in records if r["folder"] != "control"]))
    if by_sequence:
        groups += [(folder, [r for r in records if r["folder"] == folder])
                   for folder in dict.fromkeys(r["folder"] for r in records)]
    rows = []
    for a, b in pairs:
        for folder, mine in groups:
            where = "" if folder == "all" else f", {folder} only"
            if not mine:
                print(f"\n{a} minus {b}: no {folder} tasks in this run")
                continue
            levels = levels_between(mine, b, *between) if between else None
            diffs = [d for metric in (ROOM_COMPARED if rooms else CROWD_COMPARED)
                     for d in compare_curves(mine, a, b, metric, levels)]
            print(f"\n{a} minus {b} at equal SPL{where}, percentage points [paired bootstrap "
                  "95 % interval]:\n" + format_differences(diffs))
            rows.extend(asdict(d) | {"folder": folder, "ratio": False} for d in diffs)
            if rooms and folder in ("interactions", "people", "object"):
                ratios = [d for metric in ROOM_RATIOS
                          for d in compare_curves(mine, a, b, metric, levels, ratio=True)]
                print(f"\n{a} / {b} at equal SPL{where} [paired bootstrap 95 % interval]:\n"
                      + format_differences(ratios, ratio=True))
                rows.extend(asdict(d) | {"folder": folder, "ratio": True} for d in ratios)
    return rows


def _simulate(args: argparse.Namespace) -> dict | None:
    """Run the benchmark the flags ask for (None: scikit-image, which --search dijkstra
    needs, is missing, said why)."""
    from ..offline.navigate.planner import NEEDS_SKIMAGE

    if args.search == "dijkstra":
        try:
            import skimage.graph  # noqa: F401 - that search's; a clear message when missing
        except ModuleNotFoundError:
            print(f"sngnn navigate: {NEEDS_SKIMAGE}", file=sys.stderr)
            return None
    from ..offline.navigate.layers import DEFAULT_LAYERS, Layer

    if not (args.data or args.scenes):
        raise ValueError("--data (crowds) or --scenes (rooms) is needed (or --from a saved "
                         "result)")
    specs = args.layer or list(ROOM_LAYERS if args.scenes else DEFAULT_LAYERS)
    layers = [Layer.parse(s) for s in specs]
    if args.kinds and not args.scenes:
        raise ValueError("--kinds is for room tasks (--scenes)")
    if args.episodes < 0 or not args.factors or min(args.factors) < 0:
        raise ValueError("--episodes must be >= 0 and --factors >= 0")
    shard = parse_shard(args.shard)
    jobs = args.jobs if args.jobs is not None else len(os.sched_getaffinity(0))
    if jobs < 1:
        raise ValueError("--jobs must be at least 1")
    names = [layer.name for layer in layers]
    if args.scenes:
        result = _rooms(args, layers, shard, jobs, names)
    else:
        result = _crowds(args, layers, shard, jobs, names)
    result["partial"] = False
    return result


def _crowds(args: argparse.Namespace, layers: list, shard: tuple[int, int], jobs: int,
            names: list[str]) -> dict:
    from ..offline.navigate.planner import PlannerSettings
    from ..offline.navigate.run import BenchSettings, run_benchmark
    from ..offline.navigate.simulate import SimSettings

    sim = SimSettings(rate_hz=args.rate_hz or SimSettings.rate_hz)
    return run_benchmark(args.data, layers, args.factors,
                         BenchSettings(sim=sim, episodes=args.episodes, shard=shard,
                                       rest=args.rest,
                                       planner=PlannerSettings(search=args.search)),
                         lambda done, total, records: _progress(args, names, shard, done,
                                                                records),
                         keep=args.figure_episode, jobs=jobs)


def _rooms(args: argparse.Namespace, layers: list, shard: tuple[int, int], jobs: int,
           names: list[str]) -> dict:
    from ..offline.navigate.planner import PlannerSettings
    from ..offline.navigate.room_run import RoomBench, TaskSettings, run_rooms

    sim = TaskSettings(rate_hz=args.rate_hz or TaskSettings.rate_hz)
    return run_rooms(args.scenes, layers, args.factors,
                     RoomBench(sim=sim, tasks=args.episodes, shard=shard, rest=args.rest,
                               kinds=tuple(args.kinds or ()),
                               planner=PlannerSettings(search=args.search)),
                     jobs, lambda records, done, total: _progress(args, names, shard, done,
                                                                  records),
                     keep=args.figure_episode)


def _through_ros(args: argparse.Namespace) -> dict | None:
    """--ros: the replay through ROS, then the in-process run of the same episodes."""
    from .navigate_ros import replay

    if not args.layer or len(args.layer) != 1 or args.layer == ["none"]:
        raise ValueError("--ros: name one --layer: gat or a checkpoint .pt, with or "
                         "without +motion")
    from ..offline.navigate.layers import Layer
    from ..ros.navigate_replay import node_params

    args.rate_hz = args.rate_hz or 10.0
    node_params(Layer.parse(args.layer[0]), args.rate_hz, 1.0)  # a layer the node has
    ros = replay(args)
    if ros is None:
        return None
    out = args.out
    args.out = None  # the in-process run's partial files would overwrite the whole
    try:
        result = _simulate(args)
    finally:
        args.out = out
    if result is None:
        return None
    result["records"] += ros["records"]
    result["layers"] += ros["layers"]
    result["ros"] = {k: ros[k] for k in ("node_params", "replay", "seconds")}
    return result


def parse_shard(text: str) -> tuple[int, int]:
    """'K/N' as (K, N), 0 <= K < N."""
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard {text!r}: expected K/N, e.g. 0/2") from None
    if not 0 <= k < n:
        raise ValueError(f"--shard {text!r}: needs 0 <= K < N")
    return k, n


def _load(paths: list[str]) -> dict:
    """One saved result, or several joined: the shards of one run, and runs of other layers
    on the same episodes (`run.join_runs`)."""
    parts = []
    for path in paths:
        with open(path, encoding="utf-8") as f:
            part = json.load(f)
        if not isinstance(part, dict) or not isinstance(part.get("records"), list):
            raise ValueError(f"{path}: not a result of sngnn navigate --out")
        parts.append(part)
    if len(parts) == 1:
        return parts[0]
    from ..offline.navigate.run import join_runs

    return join_runs(parts)


def _progress(args: argparse.Namespace, names: list[str], shard: tuple[int, int], done: int,
              records: list) -> None:
    """After each episode: the partial --out (what has finished)."""
    if args.out:
        source = {"scenes": args.scenes} if args.scenes else {"data": args.data}
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(json.dumps({"partial": True, **source, "episodes": done, "layers": names,
                                "factors": args.factors, "shard": list(shard),
                                "records": records}) + "\n")


def _draw(args: argparse.Namespace, result: dict) -> None:
    kept = result.get("kept")
    if not kept:
        raise ValueError("--figure: the result keeps no episode's paths (a partial one, or "
                         f"--figure-episode past its {result['episodes']} episodes)")
    if is_rooms(result):
        from ..core.scene import read_socnav1
        from ..offline.navigate.figure import draw_room_task

        ident = kept["task"]["task"].split("/")[0]
        scene = next(ls.scene for ls in read_socnav1(args.scenes or result["scenes"])
                     if ls.identifier == ident)
        draw_room_task(kept, scene, result["factors"][0], args.figure)
    else:
        from ..offline.navigate.episodes import EpisodeRule
        from ..offline.navigate.figure import draw_episode
        from ..offline.navigate.run import load

        rule = EpisodeRule(**result["settings"]["rule"])
        crowds, _ = load(args.data or result["data"], rule)
        draw_episode(kept, crowds[kept["episode"]["folder"]], result["factors"][0],
                     args.figure)
    print(f"wrote {args.figure}")
