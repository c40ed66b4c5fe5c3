"""Machine description shared by the benchmark scripts (recorded with every JSON)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def loadavg() -> float:
    """1-minute load average (the machine may be shared)."""
    return round(os.getloadavg()[0], 2)


def machine_info(versions: dict, threads_vars=("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "XLA_FLAGS")) -> dict:
    """CPU, cores, memory, platform and the given package versions."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        mem_gb = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (ValueError, OSError):
        mem_gb = None
    return {
        "nproc": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu": cpu,
        "memory_gib": mem_gb,
        "platform": platform.platform(),
        "python": platform.python_version(),
        **versions,
        "threads_env": {k: os.environ.get(k) for k in threads_vars if os.environ.get(k)},
        "shared_machine_note": "other users may share the CPU; load averages are recorded with the timings",
    }


def code_info(root=None) -> dict:
    """The library's git commit and whether fpvjax/ had uncommitted changes when the run started."""
    import subprocess

    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]

    def git(*a):
        try:
            return subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return None

    dirty = git("status", "--porcelain", "--", "fpvjax")
    return {"git_head": git("rev-parse", "HEAD"), "fpvjax_dirty": bool(dirty),
            "fpvjax_changes": dirty.splitlines() if dirty else []}
