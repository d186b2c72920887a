"""Numerical soak: one million on-line updates at capacity 50.

Checks after the stream: no NaN/inf in alpha, C, Q; C exactly symmetric; Q still the
inverse of the basis Gram matrix; the posterior covariance of the basis K + K C K positive
semi-definite; predictive variances positive; and the time taken.

Run:  python bench/bench_sogp_million.py [--n 1000000] [--numpy]
Writes bench/results/sogp_million.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF
from threadpoolctl import threadpool_limits

import npml.gaussian_process._sparse_online as sogp_module
from npml.gaussian_process import SparseOnlineGPRegressor

OUT = Path(__file__).parent / "results"


def soak(n: int, compiled: bool, seed: int = 0) -> dict:
    sogp_module._USE_COMPILED = compiled
    rng = np.random.default_rng(seed)
    kernel = RBF(1.5)
    gp = SparseOnlineGPRegressor(kernel, alpha=0.01, capacity=50, tol=1e-6)
    chunk = 100_000
    t0 = time.perf_counter()
    with threadpool_limits(1):
        for start in range(0, n, chunk):
            m = min(chunk, n - start)
            X = rng.uniform(-4, 4, size=(m, 2))
            y = np.sin(X[:, 0]) + np.cos(X[:, 1]) + 0.1 * rng.standard_normal(m)
            gp.partial_fit(X, y)
    seconds = time.perf_counter() - t0
    C, Q, B = gp.C_, gp.Q_, gp.basis_vectors_
    Kb = kernel(B)
    Xt = rng.uniform(-5, 5, size=(2000, 2))
    mean, std = gp.predict(Xt, return_std=True)
    truth = np.sin(Xt[:, 0]) + np.cos(Xt[:, 1])
    inside = np.all(np.abs(Xt) <= 4, axis=1)
    out = {
        "path": "compiled" if compiled else "numpy",
        "n_updates": n,
        "seconds": seconds,
        "updates_per_s": n / seconds,
        "n_basis": gp.n_basis_,
        "finite": bool(
            np.all(np.isfinite(C)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(gp.alpha_))
        ),
        "C_symmetric": bool(np.array_equal(C, C.T)),
        "max_abs_QK_minus_I": float(np.max(np.abs(Q @ Kb - np.eye(len(B))))),
        "min_eig_posterior_cov_basis": float(np.linalg.eigvalsh(Kb + Kb @ C @ Kb).min()),
        "min_predictive_std": float(std.min()),
        "rmse_inside_domain": float(np.sqrt(np.mean((mean[inside] - truth[inside]) ** 2))),
    }
    sogp_module._USE_COMPILED = True
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--numpy", action="store_true", help="also soak the numpy loop")
    args = parser.parse_args()
    runs = [soak(args.n, True)]
    if args.numpy:
        runs.append(soak(args.n, False))
    for r in runs:
        print(json.dumps(r, indent=1))
    OUT.mkdir(exist_ok=True)
    (OUT / "sogp_million.json").write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
    main()
