"""The machine a benchmark ran on, as a markdown line (CPU model, cores, Python/numpy/scipy versions).

    from machine import machine_info      # bench/ scripts run as `python bench/<script>.py`
    print(machine_info())
"""
from __future__ import annotations

import os
import pathlib
import platform

import numpy as np
import scipy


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
            f"{platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}")
