"""Compare two checkpoints: identical bytes? largest weight difference? dev MSE of each?

    .venv/bin/python tools/compare_checkpoints.py A.pt B.pt [--data socnav_dev.json]

Prints one JSON object: sha256 of each file, whether every tensor is bit-identical,
the largest absolute difference over all tensors (and which tensor), and with
--data the MSE of each model on that file at full precision. Used to measure what
retraining reproduces on another CPU (docs/model.md).
"""

from __future__ import annotations

import argparse
import json

import torch

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.model import file_sha256, load_checkpoint
from sngnn_ros.offline.evaluate import evaluate_file


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--data", help="SocNav1 JSON-lines file to evaluate both on")
    args = p.parse_args()
    (ma, _), (mb, _) = load_checkpoint(args.a), load_checkpoint(args.b)
    sa, sb = ma.state_dict(), mb.state_dict()
    if set(sa) != set(sb):
        raise SystemExit(f"different parameters: {sorted(set(sa) ^ set(sb))}")
    diffs = {k: float((sa[k].double() - sb[k].double()).abs().max()) if sa[k].numel() else 0.0
             for k in sa}
    worst = max(diffs, key=diffs.get)
    out = {
        "a": args.a, "b": args.b, "sha256_a": file_sha256(args.a), "sha256_b": file_sha256(args.b),
        "tensors": len(sa), "identical_tensors": [k for k in sa if torch.equal(sa[k], sb[k])],
        "max_abs_diff": diffs[worst], "max_abs_diff_tensor": worst,
    }
    if args.data:
        out["mse_a"] = evaluate_file(ComplianceEstimator.load(args.a), args.data)["mse"]
        out["mse_b"] = evaluate_file(ComplianceEstimator.load(args.b), args.data)["mse"]
        out["mse_diff"] = out["mse_b"] - out["mse_a"]
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
