"""Shared timing helper of the benchmark scripts (medians: this machine is noisy)."""

from __future__ import annotations

import time

import numpy as np


def median_time(fn, repeats: int):
    """Run ``fn`` ``repeats`` times; return its last result and the median seconds."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))
