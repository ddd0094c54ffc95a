"""`sngnn bench`: costmap-engine speed against baselines measured in the same run.

For a typical and the largest scene of a SocNav1 file and each pose count P,
it times (median of `repeats`; the engine and its baselines take turns, one
run each per round, so that this machine's drifting speed affects them alike
and the ratios stay meaningful):

- the engine: featurisation + batched forward of P poses (`ComplianceEstimator.score`);
- a per-pose loop: one graph per forward pass (`score_reference`), timed on a
  subset of poses and scaled, since it is linear in P;
- PyTorch Geometric `GATConv` layers with the same weights on a disjoint
  union of the P graphs (featurisation included, as a user of PyG would need);
- a large fp32 matmul, as the machine's arithmetic ceiling.

`sngnn bench --adaptive` (`run_adaptive_bench`) instead times whole costmaps,
exact against adaptive (`sngnn_ros.core.adaptive`), for the maps of issue 12, with
its targets and those of issue 45 (on AVX2 CPUs; `--kernel-level avx2` runs that
build here).

GFLOP/s counts the multiply-adds of the pruned forward the engine actually
runs (weight matmuls + attention-weighted sums), so it is an efficiency
figure against `matmul_gflops`.
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import torch

from ..core.costmap import AdaptiveSettings, GridGeometry, HeadingPolicy, compute_costmap
from ..core.engine import ComplianceEstimator, ScenePlan, union_edges, union_features
from ..core.graph import TYPE_COLUMNS
from ..core.motion import Motion, with_predictions
from ..core.nearest import Nearest
from ..core.resources import default_scene_path
from ..core.scene import Entity, LabelledScene, Scene, read_socnav1


def backend_name(est: ComplianceEstimator) -> str:
    """'c kernel (avx512 forward)' or 'torch ops': what runs the forward pass."""
    if est.backend == "c":
        from ..core.engine import _gat_kernel

        return f"c kernel ({_gat_kernel.forward_level()} forward)"
    return "torch ops"


def _interleaved_medians(fns: dict[str, Any], repeats: int) -> dict[str, float]:
    """Median seconds of each function, run in turns (one warm-up round first)."""
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    return {k: statistics.median(v) for k, v in times.items()}


def matmul_gflops(n: int = 2048, repeats: int = 5) -> float:
    a = torch.randn(n, n)
    b = torch.randn(n, n)
    t = _interleaved_medians({"matmul": lambda: a @ b}, repeats)["matmul"]
    return 2 * n**3 / t / 1e9


def plan_flops(est: ComplianceEstimator, plan: ScenePlan) -> int:
    """Floating-point operations per pose of the pruned forward (2 per multiply-add)."""
    first = est._layers[0]
    flops = 0
    for t, r0, r1 in plan.type_spans:
        flops += 2 * (r1 - r0) * len(TYPE_COLUMNS[t]) * first.weight.shape[1]
    for li, (fl, lp) in enumerate(zip(est._layers, plan.layers, strict=True)):
        if li > 0:
            flops += 2 * lp.n_in * fl.weight.shape[0] * fl.weight.shape[1]
        indptr, indices = lp.indptr.numpy(), lp.indices.numpy()
        for r in range(lp.n_out):  # attention: every row but those with only their self-loop
            k = int(indptr[r + 1] - indptr[r])
            if not (k == 1 and indices[indptr[r]] == r):
                flops += 2 * k * fl.heads * fl.units
    return flops


def _pyg_runner(est: ComplianceEstimator, scene: LabelledScene, n_poses: int):
    """A closure running the same GAT as PyG GATConv layers on a disjoint union batch."""
    from torch_geometric.nn import GATConv

    model = est.model
    convs = []
    for layer in model.layers:
        conv = GATConv(layer.weight.shape[0], layer.units, heads=layer.heads, concat=True,
                       negative_slope=layer.alpha, add_self_loops=False, bias=True)
        with torch.no_grad():
            conv.lin.weight.copy_(layer.weight.T)
            conv.att_src.copy_(layer.att_src[None])
            conv.att_dst.copy_(layer.att_dst[None])
            conv.bias.copy_(layer.bias)
        convs.append(conv.eval())
    act = torch.nn.functional.elu if model.config.activation == "elu" else torch.nn.functional.relu
    plan = est.plan(scene.scene)
    topo = plan.topology
    offsets, src, dst, _ = union_edges(topo, n_poses)
    edge_index = torch.stack([src, dst])
    rng = np.random.default_rng(0)
    poses = _poses_in_room(scene, n_poses, rng)

    def run() -> torch.Tensor:
        h = model.normalise(union_features(topo, poses))
        with torch.inference_mode():
            for i, conv in enumerate(convs):
                h = conv(h, edge_index)
                if i < len(convs) - 1:
                    h = act(h)
        return h[offsets, 0].clamp(0, 1)

    return run, poses


def _poses_in_room(scene: LabelledScene, n: int, rng: np.random.Generator) -> np.ndarray:
    """n poses on a grid over the room's bounding box, heading 0 (as a costmap uses)."""
    room = scene.scene.room
    lo, hi = room.min(0), room.max(0)
    side = int(np.ceil(np.sqrt(n)))
    xs = np.linspace(lo[0], hi[0], side)
    ys = np.linspace(lo[1], hi[1], side)
    xx, yy = np.meshgrid(xs, ys)
    pts = np.column_stack([xx.ravel(), yy.ravel()])[:n]
    return np.column_stack([pts, np.zeros(len(pts))])


_MEMORY_PROBE = """
import sys, numpy as np, torch

def hwm():  # peak resident set of this process [KiB] (VmHWM: not inherited across exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return float(line.split()[1])

torch.set_num_threads(int(sys.argv[4]))
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.scene import read_socnav1
from sngnn_ros.offline.bench import _poses_in_room
est = ComplianceEstimator.load(sys.argv[1] or None)
ls = read_socnav1(sys.argv[2])[int(sys.argv[3])]
poses = _poses_in_room(ls, int(sys.argv[5]), np.random.default_rng(0))
before = hwm()
out = est.score(ls.scene, poses)
after = hwm()
print(before / 1024, after / 1024, len(out))
"""


def peak_memory_mb(model_path: str | None, data: str, index: int, threads: int,
                   n_poses: int = 40000) -> dict:
    """Peak resident memory of a fresh process scoring `n_poses` poses of one scene [MiB]."""
    import subprocess

    res = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, model_path or "", data,
                          str(index), str(threads), str(n_poses)],
                         capture_output=True, text=True, check=True)
    before, after, _n = res.stdout.split()[-3:]
    return {"poses": n_poses, "peak_rss_mb": float(after), "rss_before_mb": float(before)}


def pick_scenes(scenes: list[LabelledScene]) -> list[tuple[str, LabelledScene]]:
    """The median-sized ('typical') and the largest scene by node count."""
    sizes = np.array([len(s.scene.humans) + len(s.scene.objects) + len(s.scene.room)
                      + len(s.scene.unique_interactions()) for s in scenes])
    order = np.argsort(sizes, kind="stable")
    typical = scenes[int(order[len(order) // 2])]
    largest = scenes[int(order[-1])]
    return [("typical " + typical.identifier, typical), ("largest " + largest.identifier, largest)]


def run_bench(
    model_path: str | None = None,
    data: str | None = None,
    poses: list[int] | None = None,
    repeats: int = 5,
    pyg: bool = True,
    threads: int = 2,
    memory_poses: int = 40000,
    workers: int | None = None,
    backend: str = "auto",
    log: TextIO | None = None,
) -> dict[str, Any]:
    log = log or sys.stdout  # looked up per call: a caller may have replaced sys.stdout
    torch.set_num_threads(threads)
    est = ComplianceEstimator.load(model_path, workers=workers, backend=backend)
    if data is None:
        dev = Path.cwd().parent / "shared" / "socnav1" / "socnav_dev.json"
        data = str(dev) if dev.is_file() else str(default_scene_path())
    scenes = read_socnav1(data)
    poses = poses or [1, 100, 1000, 6400, 10000]
    if pyg:
        try:
            import torch_geometric  # noqa: F401
        except ImportError:
            print("torch_geometric not installed: PyG baseline skipped", file=log)
            pyg = False
    peak = matmul_gflops()
    cfg = est.config
    print(f"model: GAT {cfg.layers} layers, {cfg.heads} heads x {cfg.hidden} units, "
          f"{cfg.activation}; engine {backend_name(est)}, workers {est.workers}, torch threads "
          f"{torch.get_num_threads()} (baselines); "
          f"matmul peak {peak:.1f} GFLOP/s", file=log)
    print(f"{'scene':<24}{'nodes':>6}{'poses':>7}{'ms':>10}{'us/pose':>10}{'x loop':>9}"
          f"{'x PyG':>8}{'GFLOP/s':>9}", file=log)
    results = []
    rng = np.random.default_rng(0)
    for name, ls in pick_scenes(scenes):
        plan = est.plan(ls.scene)
        flops = plan_flops(est, plan)
        # the per-pose loop is linear in P: timed on a subset of poses and scaled
        ref_poses = _poses_in_room(ls, 100, rng)
        for n in poses:
            pts = _poses_in_room(ls, n, rng)
            fns = {
                "engine": lambda p=pts, s=ls.scene: est.score(s, p),
                "loop": lambda p=ref_poses, s=ls.scene: est.score_reference(s, p),
            }
            if pyg:
                fns["pyg"] = _pyg_runner(est, ls, n)[0]
            med = _interleaved_medians(fns, repeats)
            t = med["engine"]
            loop_per_pose = med["loop"] / len(ref_poses)
            row: dict[str, Any] = {
                "scene": name, "nodes": plan.topology.n_nodes, "poses": n, "ms": t * 1e3,
                "us_per_pose": t * 1e6 / n, "speedup_vs_loop": loop_per_pose * n / t,
                "speedup_vs_pyg": med["pyg"] / t if pyg else float("nan"),
                "gflops": flops * n / t / 1e9,
            }
            results.append(row)
            print(f"{name[:23]:<24}{row['nodes']:>6}{n:>7}{row['ms']:>10.2f}"
                  f"{row['us_per_pose']:>10.2f}{row['speedup_vs_loop']:>9.1f}"
                  f"{row['speedup_vs_pyg']:>8.1f}{row['gflops']:>9.2f}", file=log, flush=True)
    largest = pick_scenes(scenes)[1][1]
    mem = peak_memory_mb(model_path, data,
                         next(i for i, s in enumerate(scenes) if s is largest), threads,
                         memory_poses)
    print(f"peak memory scoring {mem['poses']} poses of the largest scene in a fresh process: "
          f"{mem['peak_rss_mb']:.0f} MiB (of which {mem['rss_before_mb']:.0f} MiB before "
          f"scoring)", file=log)
    return {"matmul_gflops": peak, "results": results, "memory": mem,
            "engine_backend": backend_name(est)}


# ------------------------------------------------------------ adaptive maps
def crowd_scene(n: int = 100, side_m: float = 10.0, seed: int = 0) -> Scene:
    """A random crowd: n people uniformly in a side_m × side_m room centred on the robot,
    random facings, no interactions (reproducible from `seed`)."""
    rng = np.random.default_rng(seed)
    half = 0.5 * side_m
    people = tuple(Entity(i + 1, float(x), float(y), float(yaw)) for i, (x, y, yaw) in
                   enumerate(zip(rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                                 rng.uniform(-np.pi, np.pi, n), strict=True)))
    return Scene(people, (), (), [(-half, -half), (half, -half), (half, half), (-half, half)])


def walking_crowd(n: int = 8, side_m: float = 12.0, seed: int = 0) -> Scene:
    """n people walking (0.8..1.4 m/s along their facing) in a side_m room, as the soak's
    walkers (issue 24); `Scene` velocities set, no interactions (reproducible from `seed`)."""
    rng = np.random.default_rng(seed)
    half = 0.5 * side_m - 1.0
    xy = rng.uniform(-half, half, (n, 2))
    yaw = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0.8, 1.4, n)
    people = tuple(Entity(i + 1, float(xy[i, 0]), float(xy[i, 1]), float(yaw[i]),
                          float(speed[i] * np.cos(yaw[i])), float(speed[i] * np.sin(yaw[i])))
                   for i in range(n))
    h = 0.5 * side_m
    return Scene(people, (), (), [(-h, -h), (h, -h), (h, h), (-h, h)])


# (scene, map size [m], resolution [m/cell], headings (1 = fixed), target [ms] of the
# adaptive map from issue 12, and from issue 45 (AVX2 CPUs; the crowd's adaptive map also
# no slower than its exact one))
ADAPTIVE_ROWS = (
    ("typical", 8.0, 0.1, 1, None, None),
    ("typical", 8.0, 0.05, 1, 40.0, 8.0),
    ("largest", 8.0, 0.05, 1, 100.0, 25.0),
    ("typical", 13.0, 0.05, 1, 100.0, None),
    ("typical", 8.0, 0.1, 8, 60.0, 25.0),
    ("crowd", 8.0, 0.1, 1, 60.0, 30.0),
    ("standing", 8.0, 0.05, 1, None, None),  # issue 24: the same 8 people standing and walking
    ("walking", 8.0, 0.05, 1, None, 15.0),
)


def run_adaptive_bench(
    model_path: str | None = None,
    data: str | None = None,
    repeats: int = 5,
    threads: int = 2,
    workers: int | None = None,
    settings: AdaptiveSettings | None = None,
    log: TextIO | None = None,
    nearest: Nearest | None = None,
) -> dict[str, Any]:
    """Time exact and adaptive costmaps (`compute_costmap`, planning and featurisation
    included) of the issue-12 maps, in turns, on the typical and largest scenes of
    `data` and a 100-person crowd; medians of `repeats` runs [ms]. `nearest`: the
    engine's (default: SocNav1's most, 20 people and 9 objects per pose)."""
    log = log or sys.stdout
    torch.set_num_threads(threads)
    settings = settings or AdaptiveSettings()
    est = ComplianceEstimator.load(model_path, workers=workers, nearest=nearest)
    if data is None:
        dev = Path.cwd().parent / "shared" / "socnav1" / "socnav_dev.json"
        data = str(dev) if dev.is_file() else str(default_scene_path())
    (tname, typical), (lname, largest) = pick_scenes(read_socnav1(data))
    scenes = {"typical": (tname, typical.scene), "largest": (lname, largest.scene),
              "crowd": ("crowd of 100 (seed 0)", crowd_scene())}
    walking = walking_crowd()
    standing = Scene(tuple(replace(e, vx=0.0, vy=0.0) for e in walking.humans), (), (),
                     walking.room)
    scenes["standing"] = ("8 standing (seed 0)", standing)
    scenes["walking"] = ("8 walking, motion on", with_predictions(walking, Motion()))
    print(f"engine {backend_name(est)}, workers {est.workers}, nearest {est.nearest.people} "
          f"people / {est.nearest.objects} objects; adaptive {settings}", file=log)
    print(f"{'scene':<22}{'map':>16}{'cells':>7}{'exact ms':>10}{'adapt ms':>10}{'x':>6}"
          f"{'poses %':>9}{'max d':>6}{'#12':>6}{'#45':>5}", file=log)
    rows = []
    for key, size, res, n_head, target, target_45 in ADAPTIVE_ROWS:
        name, sc = scenes[key]
        grid = GridGeometry.centred(0.0, 0.0, size, size, res)
        pol = HeadingPolicy.fixed(0.0) if n_head == 1 else HeadingPolicy.around(n_head, "min")
        fns = {m: (lambda m=m, sc=sc, grid=grid, pol=pol: compute_costmap(
            est, sc, grid, pol, evaluation=m, adaptive=settings)) for m in ("exact", "adaptive")}
        med = _interleaved_medians(fns, repeats)
        ex, ad = fns["exact"](), fns["adaptive"]()
        d = np.abs(ex.cost[ex.inside].astype(int) - ad.cost[ex.inside].astype(int))
        row = {"scene": name, "size_m": size, "resolution": res, "headings": n_head,
               "cells": grid.n_cells, "cells_inside": int(ex.inside.sum()),
               "exact_ms": med["exact"] * 1e3, "adaptive_ms": med["adaptive"] * 1e3,
               "speedup": med["exact"] / med["adaptive"],
               "poses_exact": ex.n_poses, "poses_adaptive": ad.n_poses,
               "max_abs_dcost": int(d.max(initial=0)), "target_ms": target,
               "target_45_ms": target_45}
        rows.append(row)
        head = "" if n_head == 1 else f" x{n_head}h"
        print(f"{name[:21]:<22}{f'{size:g} m @ {res:g}{head}':>16}{grid.n_cells:>7}"
              f"{row['exact_ms']:>10.1f}{row['adaptive_ms']:>10.1f}{row['speedup']:>6.1f}"
              f"{100 * ad.n_poses / max(ex.n_poses, 1):>9.1f}{row['max_abs_dcost']:>6}"
              f"{'' if target is None else f'{target:g}':>6}"
              f"{'' if target_45 is None else f'{target_45:g}':>5}", file=log, flush=True)
    return {"engine_backend": backend_name(est), "settings": asdict(settings),
            "nearest": asdict(est.nearest), "rows": rows}
