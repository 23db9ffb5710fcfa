"""The machine a benchmark ran on, as a markdown line (CPU model, cores, BLAS threads, versions).

    from machine import machine_info      # first, before numpy: it fixes the BLAS thread count
    print(machine_info())

Importing it sets ``OPENBLAS_NUM_THREADS`` and ``OMP_NUM_THREADS`` to 1 unless already set: on a
shared machine, threaded OpenBLAS inside small-matrix loops (``scipy.linalg.expm`` on 12 x 12)
spin-waits for busy cores and runs more than ten times slower, erratically
(``OPENBLAS_NUM_THREADS=2 python bench/bench_floquet_grid.py``). Benchmarks compare one core.
"""
from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import pathlib  # noqa: E402
import platform  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402


def cpu_model() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine_info() -> str:
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"Machine: {cpu_model()}, {usable} usable cores ({os.cpu_count()} online); Python "
            f"{platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}; "
            f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
