"""What every benchmark shares: the machine description, timers and table printing.

Benchmarks print tables; nothing here asserts a time (docs/architecture.md, "Tests").
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch


def cpu_model() -> str:
    """The CPU's name from /proc/cpuinfo (``model name``), else ``platform.processor()``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cpu_flags() -> str:
    """The vector extensions the CPU reports (avx2, avx512f, neon …), space separated."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("flags", "features")):
                flags = set(line.split(":", 1)[1].split())
                wanted = ("avx2", "fma", "avx512f", "avx512_bf16", "amx_tile", "neon", "asimd")
                return " ".join(f for f in wanted if f in flags)
    except OSError:
        pass
    return ""


def machine_line(device: str = "cpu") -> str:
    """One line: CPU model, cores, vector extensions, torch version, threads, GPU if any."""
    line = (f"CPU {cpu_model()} ({os.cpu_count()} cores; {cpu_flags() or 'flags unknown'}), "
            f"torch {torch.__version__}, {torch.get_num_threads()} torch thread(s)")
    if device.startswith("cuda") and torch.cuda.is_available():
        line += f", GPU {torch.cuda.get_device_name(0)}"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{line}, load average {load:.2f} at start"


def set_threads(threads: int | None) -> None:
    """``torch.set_num_threads`` (None: leave torch's default)."""
    if threads is not None:
        if threads < 1:
            raise ValueError(f"--threads must be >= 1, got {threads}")
        torch.set_num_threads(threads)


class Timer:
    """Wall and thread-CPU time of one call, synchronising CUDA when ``device`` is a GPU, so
    a GPU's queued work is counted where it is done."""

    def __init__(self, device: str | torch.device = "cpu") -> None:
        self.cuda = torch.device(device).type == "cuda"

    def __call__(self, fn: Callable[[], object]) -> tuple[float, float]:
        """(wall s, thread CPU s) of ``fn()``."""
        if self.cuda:
            torch.cuda.synchronize()
        cpu0, wall0 = time.thread_time(), time.perf_counter()
        fn()
        if self.cuda:
            torch.cuda.synchronize()
        return time.perf_counter() - wall0, time.thread_time() - cpu0


def median(xs: Sequence[float]) -> float:
    return float(np.median(np.asarray(xs, dtype=float))) if len(xs) else float("nan")


def p99(xs: Sequence[float]) -> float:
    return float(np.percentile(np.asarray(xs, dtype=float), 99)) if len(xs) else float("nan")


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-markdown table (pipes), numbers formatted by the caller."""
    cells = [list(map(str, header))] + [list(map(str, r)) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    def fmt(row: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |"

    lines = [fmt(cells[0]), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    return "\n".join(lines + [fmt(r) for r in cells[1:]])
