"""Where a result was computed: CPU model, cores, torch build and thread count.

Trained weights are bit-identical only for the same CPU type, torch build and
thread count (BLAS kernels round differently on other instruction sets), so
every record of a training result carries this.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

import torch


def cpu_model(cpuinfo: str | Path = "/proc/cpuinfo") -> str:
    """The CPU's model name ('model name' in /proc/cpuinfo on Linux, else what platform says)."""
    try:
        for line in Path(cpuinfo).read_text(errors="replace").splitlines():
            key, sep, value = line.partition(":")
            if sep and key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def host_info(threads: int) -> dict[str, Any]:
    """CPU model, architecture, logical CPUs, torch version and the torch threads used.

    Plain types only (torch.__version__ as str: a TorchVersion would not load back
    from a checkpoint read with weights_only=True).
    """
    return {"cpu": cpu_model(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "torch": str(torch.__version__), "threads": int(threads)}


def describe_host(host: dict[str, Any]) -> str:
    """One line: 'Intel(R) Xeon(R) Processor (x86_64, 2 CPUs), torch 2.13.0+cpu, 1 thread(s)'."""
    cpu = host.get("cpu", "CPU model not recorded")
    return (f"{cpu} ({host.get('machine', '?')}, {host.get('cpus', '?')} CPUs), "
            f"torch {host.get('torch', '?')}, {host.get('threads', '?')} torch thread(s)")
