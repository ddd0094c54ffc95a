"""Trials per hour of `sngnn search` on this machine: W workers of T torch threads each,
sharing one study on a throwaway PostgreSQL server (tools/pg_scratch.py). The figures
of docs/architectures.md, "Many machines"; a heavy job, so under the shared lock:

    flock /tmp/sngnn-heavy.lock .venv/bin/python tools/search_rate.py --layouts 1x1 2x1 1x2 \\
        -- --arch gat,gcn --transform 1 --trials 4 --epochs 4 --pruner none

Everything after `--` goes to every `sngnn search` (the data: $SNGNN_DATA or
../shared/socnav1, else --train/--dev). Each layout WxT runs in a study of its own
(`rate-WxT`) the same paired trials; its figure is the trials completed per hour of
wall-clock time from the workers' start to the last one's exit (start-up included,
as a user sees it). Prints a markdown table and the machine's load.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pg_scratch  # noqa: E402  (tools/pg_scratch.py, beside this file)


def run_layout(url: str, workers: int, threads: int, search_args: list[str]) -> dict:
    """Run `workers` sngnn search processes of `threads` threads to the end of the study."""
    import optuna

    from sngnn_ros.offline.search.study import open_storage, quiet_optuna

    exe = shutil.which("sngnn") or str(Path(sys.executable).with_name("sngnn"))
    study = f"rate-{workers}x{threads}"
    cmd = [exe, "search", "--storage", url, "--study", study, "--threads", str(threads),
           *search_args]
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for _ in range(workers)]
    outs = [p.communicate()[0] for p in procs]
    wall = time.monotonic() - t0
    for p, out in zip(procs, outs, strict=True):
        if p.returncode != 0:
            raise SystemExit(f"search_rate: a worker failed ({p.returncode}):\n{out}")
    quiet_optuna()
    storage = open_storage(url, create=False)
    done = [t for s in optuna.get_all_study_summaries(storage) if s.study_name.startswith(
        f"{study}:") for t in optuna.load_study(study_name=s.study_name, storage=storage)
        .get_trials(states=(optuna.trial.TrialState.COMPLETE,))]
    return {"layout": f"{workers}x{threads}", "trials": len(done), "wall": wall,
            "per_hour": len(done) / wall * 3600,
            "trial_s": sum(t.user_attrs["seconds"] for t in done) / max(1, len(done)),
            "load": (load0, os.getloadavg()[0])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--layouts", nargs="+", default=["1x1", "2x1"],
                    help="WxT: W workers of T torch threads each (default: 1x1 2x1)")
    ap.add_argument("search_args", nargs=argparse.REMAINDER,
                    help="-- then the arguments of every sngnn search")
    args = ap.parse_args()
    search_args = args.search_args[1:] if args.search_args[:1] == ["--"] else args.search_args
    if any(a in ("--storage", "--study", "--threads") for a in search_args):
        ap.error("--storage, --study and --threads are set per layout")
    layouts = [tuple(int(x) for x in lay.split("x")) for lay in args.layouts]
    from sngnn_ros.offline.host import cpu_model

    with pg_scratch.ScratchServer() as pg:
        rows = [run_layout(pg.url, w, t, search_args) for w, t in layouts]
    print(f"sngnn search {' '.join(search_args)}")
    print(f"host: {cpu_model()}, {os.cpu_count()} CPUs; PostgreSQL {pg.bin.parent.name} on "
          "localhost (tools/pg_scratch.py)\n")
    print("| workers × threads | trials | wall-clock [s] | trials / hour | s / trial "
          "(in the worker) | load average at start → end |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['layout'].replace('x', ' × ')} | {r['trials']} | {r['wall']:.0f} | "
              f"{r['per_hour']:.0f} | {r['trial_s']:.1f} | {r['load'][0]:.1f} → "
              f"{r['load'][1]:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
