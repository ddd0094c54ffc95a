"""`sngnn navigate`: a robot driven through real crowds on each social layer, closed loop
(issue 34; docs/navigation.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys

HELP = ("closed-loop crowd benchmark: a robot replaces a real walker (obsmat.txt), plans on "
        "each social layer's map at several cost factors; success, clearance, group passes "
        "(issue 34); --ros: the same through the installed estimator over DDS")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..offline.navigate.layers import DEFAULT_LAYERS
    from ..offline.navigate.run import DEFAULT_FACTORS

    p.add_argument("--data", help="a sequence folder with obsmat.txt (and groups.txt), or a "
                   "folder of them")
    p.add_argument("--layer", nargs="+", default=list(DEFAULT_LAYERS),
                   help="layers side by side: none, proxemics, gat or a checkpoint .pt, each "
                   "with or without +motion, ^K for the node's cost_exponent K (e.g. "
                   "gat+motion^2), and last {NAME=VALUE,...} for other node parameters (e.g. "
                   "'gat+motion{nearest_people=4}'; default: " + " ".join(DEFAULT_LAYERS) + ")")
    p.add_argument("--factors", type=float, nargs="+", default=list(DEFAULT_FACTORS),
                   help="the planner's social cost factors W: cell cost 1 + W * cost / 252 "
                   "(default " + " ".join(f"{f:g}" for f in DEFAULT_FACTORS) + ")")
    p.add_argument("--episodes", type=int, default=0,
                   help="at most this many episodes, spread over the sequences (default 0: all)")
    p.add_argument("--rest", action="store_true",
                   help="run the episodes that --episodes N leaves out instead (to choose "
                   "settings on episodes a run of N does not report)")
    p.add_argument("--shard", default="0/1", metavar="K/N",
                   help="run only the K-th of N interleaved parts of the episodes (0-based; "
                   "default 0/1: all), to split a run over processes; join the parts' --out "
                   "files with --from A.json B.json ...")
    p.add_argument("--figure", help="draw one episode (the crowd, each layer's path at the "
                   "first factor) to this PNG")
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
                   "and 1.2 m of anyone), paired over the episodes both ran; may repeat")
    p.add_argument("--by-sequence", action="store_true", help="with --compare: also each "
                   "sequence's episodes on their own")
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


def run(args: argparse.Namespace) -> int:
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
        summary = summarise(result["records"])
        if args.figure:
            _draw(args, result)
        if args.curves:
            from ..offline.navigate.figure import draw_curves

            print(f"wrote {draw_curves(summary, args.curves)}")
    except (OSError, ValueError, RuntimeError, KeyError) as exc:
        print(f"sngnn navigate: {exc}", file=sys.stderr)
        return 2
    result["summary"] = summary
    done = "partial: " if result.get("partial") else ""
    print(f"{done}{result['episodes']} episodes of {result.get('data', '?')} in "
          f"{result.get('seconds', math.nan):.0f} s; mean [bootstrap 95 % interval] over "
          "episodes:")
    for folder in dict.fromkeys(row["folder"] for row in summary):
        print(f"\n{folder}:\n" + format_table(summary, folder))
    if args.compare:
        result["compare"] = _compare(result["records"], args.compare, args.by_sequence)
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


def _compare(records: list, pairs: list[list[str]], by_sequence: bool = False) -> list[dict]:
    """--compare: print each pair's differences at equal SPL, over all episodes and (with
    `by_sequence`) each sequence's; their rows for --json (``folder``: the sequence or
    ``all``)."""
    from dataclasses import asdict

    from ..offline.navigate.curves import compare_curves, format_differences

    groups = [("all", records)]
    if by_sequence:
        groups += [(folder, [r for r in records if r["folder"] == folder])
                   for folder in dict.fromkeys(r["folder"] for r in records)]
    rows = []
    for a, b in pairs:
        for folder, mine in groups:
            diffs = [d for metric in ("within_0.5", "within_1.2")
                     for d in compare_curves(mine, a, b, metric)]
            where = "" if folder == "all" else f", {folder} only"
            print(f"\n{a} minus {b} at equal SPL{where}, percentage points [paired bootstrap "
                  "95 % interval]:\n" + format_differences(diffs))
            rows.extend(asdict(d) | {"folder": folder} for d in diffs)
    return rows


def _simulate(args: argparse.Namespace) -> dict | None:
    """Run the benchmark the flags ask for (None: scikit-image is missing, said why)."""
    from ..offline.navigate.planner import NEEDS_SKIMAGE

    try:
        import skimage.graph  # noqa: F401 - the planner's; a clear message when missing
    except ModuleNotFoundError:
        print(f"sngnn navigate: {NEEDS_SKIMAGE}", file=sys.stderr)
        return None
    from ..offline.navigate.layers import Layer
    from ..offline.navigate.run import BenchSettings, run_benchmark

    if not args.data:
        raise ValueError("--data is needed (or --from a saved result)")
    from ..offline.navigate.simulate import SimSettings

    layers = [Layer.parse(s) for s in args.layer]
    if args.episodes < 0 or not args.factors or min(args.factors) < 0:
        raise ValueError("--episodes must be >= 0 and --factors >= 0")
    shard = parse_shard(args.shard)
    names = [layer.name for layer in layers]
    sim = SimSettings(rate_hz=args.rate_hz or SimSettings.rate_hz)
    result = run_benchmark(args.data, layers, args.factors,
                           BenchSettings(sim=sim, episodes=args.episodes, shard=shard,
                                         rest=args.rest),
                           lambda done, total, records: _progress(args, names, shard, done,
                                                                  total, records),
                           keep=args.figure_episode)
    result["partial"] = False
    return result


def _through_ros(args: argparse.Namespace) -> dict | None:
    """--ros: the replay through ROS, then the in-process run of the same episodes."""
    from .navigate_ros import replay

    if len(args.layer) != 1 or args.layer == ["none"]:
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
              total: int, records: list) -> None:
    print(f"episode {done}/{total}", file=sys.stderr, flush=True)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(json.dumps({"partial": True, "data": args.data, "episodes": done,
                                "layers": names, "factors": args.factors,
                                "shard": list(shard), "records": records}) + "\n")


def _draw(args: argparse.Namespace, result: dict) -> None:
    from ..offline.navigate.episodes import EpisodeRule
    from ..offline.navigate.figure import draw_episode
    from ..offline.navigate.run import load

    kept = result.get("kept")
    if not kept:
        raise ValueError("--figure: the result keeps no episode's paths (a partial one, or "
                         f"--figure-episode past its {result['episodes']} episodes)")
    rule = EpisodeRule(**result["settings"]["rule"])
    crowds, _ = load(args.data or result["data"], rule)
    draw_episode(kept, crowds[kept["episode"]["folder"]], result["factors"][0], args.figure)
    print(f"wrote {args.figure}")
