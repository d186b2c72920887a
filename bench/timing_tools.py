"""Shared helpers of the benchmark scripts: medians (this machine is noisy), resumable runs."""

from __future__ import annotations

import argparse
import shlex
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


def same_setting(
    ap: argparse.ArgumentParser,
    old_command: str,
    args: argparse.Namespace,
    free: tuple[str, ...] = ("seeds", "out"),
) -> bool:
    """Whether ``old_command`` (a results file's ``command``) ran the setting of ``args``.

    The arguments named in ``free`` may differ: more seeds extend a results file and its
    finished runs are kept, whatever the output path.
    """
    try:
        old = ap.parse_args(shlex.split(old_command)[2:])
    except SystemExit:
        return False
    return all(getattr(old, k) == getattr(args, k) for k in vars(args) if k not in free)
