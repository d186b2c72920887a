"""Numerical soak: one million on-line updates of an i.i.d. 2-D stream at capacity 50.

Checks after the stream: no NaN/inf; the Cholesky factor reproduces the Gram matrix of the
basis; the whitened posterior covariance ``R R^T`` and the posterior covariance at the basis
``K + K C K = (L R)(L R)^T`` are positive (semi-)definite; predictive stds are positive; and
the time taken.  ``--numpy`` also soaks the numpy loop (``loop="numpy"``, the public switch).
The correlated streams a robot produces are in ``bench_sogp_streams.py``.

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

from npml.gaussian_process import SparseOnlineGPRegressor

OUT = Path(__file__).parent / "results"


def soak(n: int, loop: str, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    kernel = RBF(1.5)
    gp = SparseOnlineGPRegressor(kernel, alpha=0.01, capacity=50, tol=1e-6, loop=loop)
    chunk = 100_000
    t0 = time.perf_counter()
    with threadpool_limits(1):
        for start in range(0, n, chunk):
            m = min(chunk, n - start)
            X = rng.uniform(-4, 4, size=(m, 2))
            y = np.sin(X[:, 0]) + np.cos(X[:, 1]) + 0.1 * rng.standard_normal(m)
            gp.partial_fit(X, y)
    seconds = time.perf_counter() - t0
    L, R, B = gp.gram_cholesky_, gp.whitened_cov_sqrt_, gp.basis_vectors_
    Kb = kernel(B)
    LR = L @ R
    Xt = rng.uniform(-5, 5, size=(2000, 2))
    mean, std = gp.predict(Xt, return_std=True)
    truth = np.sin(Xt[:, 0]) + np.cos(Xt[:, 1])
    inside = np.all(np.abs(Xt) <= 4, axis=1)
    C = gp.C_
    out = {
        "loop": loop,
        "n_updates": n,
        "seconds": seconds,
        "updates_per_s": n / seconds,
        "n_basis": gp.n_basis_,
        "finite": bool(
            np.all(np.isfinite(R)) and np.all(np.isfinite(gp.alpha_)) and np.all(np.isfinite(C))
        ),
        "C_symmetric": bool(np.array_equal(C, C.T)),
        "max_abs_LLt_minus_K": float(np.max(np.abs(L @ L.T - Kb))),
        "min_eig_whitened_cov": float(np.linalg.eigvalsh(R @ R.T).min()),
        "min_eig_posterior_cov_basis": float(np.linalg.eigvalsh(LR @ LR.T).min()),
        "min_predictive_std": float(std.min()),
        "rmse_inside_domain": float(np.sqrt(np.mean((mean[inside] - truth[inside]) ** 2))),
    }
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--numpy", action="store_true", help="also soak the numpy loop")
    args = parser.parse_args()
    runs = [soak(args.n, "compiled")]
    if args.numpy:
        runs.append(soak(args.n, "numpy"))
    for r in runs:
        print(json.dumps(r, indent=1))
    OUT.mkdir(exist_ok=True)
    (OUT / "sogp_million.json").write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
    main()
