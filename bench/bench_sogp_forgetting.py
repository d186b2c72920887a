"""Benchmark: the sparse on-line GP's recent accuracy along long streams, per ``forgetting``.

The measurement behind the default ``forgetting`` of ``SparseOnlineGPRegressor``: each stream
of ``bench_sogp_streams.py`` is fed in batches of 25,000 rows; after every batch the RMSE on
the last 2,000 inputs (against the noise-free target) is divided by that of the same-budget
sliding-window exact GP (``capacity`` points spread evenly over the last 10,000 rows).  The
worst ratio over the checkpoints is what a default must keep below 1.25.

Run:  python bench/bench_sogp_forgetting.py [--n 200000] [--capacities 20 200]
                                            [--forgetting 0.998 0.9985 0.999]
Writes bench/results/sogp_forgetting.json (or --out).
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF

from bench_sogp_streams import STREAMS, window_rmse
from npml.datasets import make_stream
from npml.gaussian_process import SparseOnlineGPRegressor

OUT = Path(__file__).parent / "results"


def checkpoints(kind, d, noise_std, capacity, n, forgetting, every=25_000) -> list[float]:
    s = make_stream(kind, n, n_features=d, noise=noise_std, random_state=0)
    X, y = s.data, s.target
    kernel = RBF(s.length_scale)
    gp = SparseOnlineGPRegressor(
        kernel, alpha=noise_std**2, capacity=capacity, forgetting=forgetting
    )
    ratios, prev = [], 0
    for c in range(every, n + 1, every):
        gp.partial_fit(X[prev:c], y[prev:c])
        prev = c
        recent, truth = X[c - 2000 : c], s.truth[c - 2000 : c]
        window = window_rmse(X[:c], y[:c], recent, truth, kernel, noise_std**2, capacity)
        ratios.append(float(np.sqrt(np.mean((gp.predict(recent) - truth) ** 2)) / window))
    return ratios


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200_000)
    parser.add_argument("--capacities", type=int, nargs="+", default=[20, 200])
    parser.add_argument("--forgetting", type=float, nargs="+", default=[0.998, 0.9985, 0.999])
    parser.add_argument("--out", default="sogp_forgetting.json", help="file in bench/results/")
    args = parser.parse_args()
    rows = []
    for k in args.capacities:
        for label, kind, d, noise in STREAMS:
            for f in args.forgetting:
                r = checkpoints(kind, d, noise, k, args.n, f)
                rows.append(
                    {"stream": label, "capacity": k, "forgetting": f, "ratios": r, "max": max(r)}
                )
                print(f"{label:24s} k={k:4d} forgetting {f}: max {max(r):.2f}", flush=True)
    OUT.mkdir(exist_ok=True)
    meta = {"n": args.n, "python": platform.python_version(), "every": 25_000}
    path = OUT / args.out
    path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
