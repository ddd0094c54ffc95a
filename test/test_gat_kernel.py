"""The fused C step of the engine (sngnn_ros._gat_kernel) against plain PyTorch.

The engine tests compare whole networks with the per-pose loop on realistic
inputs; these drive one layer's kernel directly with the inputs that a
trained network rarely produces but a scene can: logits far apart (softmax
weights that underflow), very negative pre-activations (ELU saturating at -1),
values around zero, single neighbours that are not the node itself, many
in-neighbours, and pose counts on either side of the kernel's pose blocks.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from sngnn_ros.core import engine

kernel = engine._gat_kernel
pytestmark = pytest.mark.skipif(kernel is None, reason="sngnn_ros._gat_kernel not built")

ACT = {"none": 0, "elu": 1, "relu": 2}


def reference(
    zc: torch.Tensor, heads: int, units: int, nbrs: list[list[int]], alpha: float, act: str
) -> torch.Tensor:
    """out[r] = act(Σ_j softmax_j(LeakyReLU(a_src[j] + a_dst[r])) z[j]), row by row.

    In float64, but for the logit sum a_src + a_dst, which is rounded to float32
    as in any float32 forward (with logits of ~100 that rounding alone moves
    the weights by ~1e-5, far more than the kernel's own error).
    """
    hc = heads * units
    n_p = zc.shape[1]
    z = zc[..., :hc].reshape(zc.shape[0], n_p, heads, units).double()
    a_src = zc[..., hc : hc + heads]
    a_dst = zc[..., hc + heads : hc + 2 * heads]
    out = []
    for r, nb in enumerate(nbrs):
        e = F.leaky_relu((a_src[nb] + a_dst[r][None]).double(), alpha)  # (k, P, H)
        att = torch.softmax(e, dim=0)
        row = (att[..., None] * z[nb]).sum(0).reshape(n_p, hc)
        out.append({"none": row, "elu": F.elu(row), "relu": F.relu(row)}[act])
    return torch.stack(out).float()


def run_kernel(
    zc: torch.Tensor, heads: int, units: int, nbrs: list[list[int]], alpha: float, act: str
) -> torch.Tensor:
    zc = zc.contiguous()
    n_p, stride = zc.shape[1], zc.shape[2]
    indptr = torch.tensor(np.cumsum([0] + [len(nb) for nb in nbrs]), dtype=torch.int64)
    indices = torch.tensor([j for nb in nbrs for j in nb], dtype=torch.int64)
    out = torch.full((len(nbrs), n_p, heads * units), float("nan"))
    kernel.gat_layer(
        zc.data_ptr(),
        n_p,
        stride,
        heads,
        units,
        out.data_ptr(),
        len(nbrs),
        indptr.data_ptr(),
        indices.data_ptr(),
        max(len(nb) for nb in nbrs),
        alpha,
        ACT[act],
    )
    return out


@pytest.mark.parametrize("act", ["none", "elu", "relu"])
@pytest.mark.parametrize("n_poses", [1, 31, 32, 33, 100])
def test_layer_matches_reference(act, n_poses):
    heads, units, n_in = 2, 8, 70
    rng = torch.Generator().manual_seed(n_poses)
    stride = heads * units + 2 * heads + 3  # the kernel must honour a wider row stride
    zc = torch.randn(n_in, n_poses, stride, generator=rng) * 3
    zc[5, :, : heads * units] *= 40  # pre-activations far below zero: ELU -> -1
    zc[6, :, : heads * units] *= 1e-6  # around zero, where exp(x) - 1 cancels
    zc[:, :, heads * units :] *= 30  # logits tens apart: most weights underflow
    nbrs = [
        [0],  # self only: weight 1, no softmax
        [1, 2],
        [7],  # one neighbour that is not the node itself
        list(range(7, 67)),  # many in-neighbours
        [4, 5, 6],
        [5],
        [6],
    ]
    got = run_kernel(zc, heads, units, nbrs, 0.2, act)
    want = reference(zc, heads, units, nbrs, 0.2, act)
    assert torch.isfinite(got).all()
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-6)


def test_elu_accuracy_over_its_range():
    """Self-only rows are act(z): ELU's negative branch to ~1 ulp from -100 to 0."""
    x = torch.cat(
        [
            -torch.logspace(-9, 2, 4000),
            torch.zeros(1),
            torch.logspace(-9, 2, 100),
            torch.tensor([-1e30, -88.0, -87.0, -86.9]),
        ]
    )
    zc = torch.zeros(1, len(x), 4)
    zc[0, :, 0] = x
    got = run_kernel(zc, 1, 1, [[0]], 0.2, "elu")[0, :, 0]
    want = F.elu(x.double()).float()
    torch.testing.assert_close(got, want, atol=1e-7, rtol=3e-7)


def test_inconsistent_sizes_are_refused():
    zc = torch.zeros(2, 4, 5)
    out = torch.zeros(2, 4, 2)
    ptr = torch.tensor([0, 1, 2])
    idx = torch.tensor([0, 1])
    args = [zc.data_ptr(), 4, 5, 1, 2, out.data_ptr(), 2, ptr.data_ptr(), idx.data_ptr(), 1, 0.2, 1]
    kernel.gat_layer(*args)  # consistent: runs
    bad_stride = list(args)
    bad_stride[2] = 3  # narrower than H*C + 2H
    bad_act = list(args)
    bad_act[-1] = 7
    for bad in (bad_stride, bad_act):
        with pytest.raises(ValueError, match="inconsistent"):
            kernel.gat_layer(*bad)


def test_reports_its_instruction_set():
    assert kernel.isa() in {"x86-64-v4", "x86-64-v3", "avx512f", "avx2", "baseline"}
    levels = kernel.forward_levels()
    assert levels[-1] == "base" and kernel.forward_level() == levels[0]  # the widest runs
    assert set(levels) <= {"avx512", "avx2", "base"}
    with pytest.raises(ValueError, match="not available"):
        kernel.set_forward_level("avx1024")
    assert kernel.forward_level() == levels[0]
