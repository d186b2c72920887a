"""Benchmark: the sparse on-line GP on long, time-correlated streams (a robot's data).

For each stream kind (random walks in 1, 3 and 7 dimensions, a dense time series, a periodic
3-D trajectory, a 4-joint Barrett WAM trajectory; :func:`npml.datasets.make_stream`) and
each capacity, the stream is fed in batches of 10,000 rows through ``partial_fit`` with the
default settings (compiled loop, KL deletion with forgetting).  Reported:

* updates per second (whole stream, one thread);
* health: refused batches, whether every prediction is finite, the smallest eigenvalue of
  the whitened posterior covariance ``R R^T`` (positive by construction) and of the
  posterior covariance at the basis points relative to its largest, the smallest
  predictive std on the last 2,000 inputs;
* accuracy on the recent region (the last 2,000 inputs, against the noise-free target):
  RMSE of the model, of the same model with ``deletion="oldest"``, and of the same-budget
  sliding-window exact GP (scikit-learn, ``capacity`` points spread evenly over the last
  10,000 rows), and the ratio model / window.

Speed (``--speed``, also part of the default run): updates per second at capacity 200 in 5-D
with one thread, for the compiled and the numpy loop, on an i.i.d. stream (a full basis: a
deletion at nearly every update) and on a 5-D random walk; the models are first filled to
capacity, then a fresh slice is streamed and timed; medians of 5 repeats.

Run:  python bench/bench_sogp_streams.py [--n 1000000] [--capacities 20 200] [--quick]
      python bench/bench_sogp_streams.py --speed        (the speed table only)
      options: --no-speed, --streams random_walk circle ... (stream kinds), --out FILE
Writes bench/results/sogp_streams.json (or --out).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF
from threadpoolctl import threadpool_limits

from npml.datasets import make_stream
from npml.gaussian_process import SparseOnlineGPRegressor

OUT = Path(__file__).parent / "results"

STREAMS = [
    # (label, kind, n_features, noise std)
    ("random walk 1-D", "random_walk", 1, 0.05),
    ("random walk 3-D", "random_walk", 3, 0.05),
    ("random walk 7-D", "random_walk", 7, 0.05),
    ("time series", "time_series", 1, 0.05),
    ("circle 3-D (periodic)", "circle", 3, 0.01),
    ("WAM joints 4-D", "wam", 4, 0.005),
]


def window_rmse(X, y, recent, truth, kernel, noise, k, span=10_000):
    idx = np.linspace(max(0, len(X) - span), len(X) - 1, k).astype(int)
    gp = GaussianProcessRegressor(kernel, alpha=noise, optimizer=None).fit(X[idx], y[idx])
    return float(np.sqrt(np.mean((gp.predict(recent) - truth) ** 2)))


def run(label, kind, d, noise_std, capacity, n, batch=10_000, seed=0) -> dict:
    s = make_stream(kind, n, n_features=d, noise=noise_std, random_state=seed)
    X, y = s.data, s.target
    kernel = RBF(s.length_scale)
    noise = noise_std**2
    recent, truth = X[-2000:], s.truth[-2000:]
    out = {"stream": label, "kind": kind, "n_features": X.shape[1], "capacity": capacity, "n": n}
    for rule in ("kl", "oldest"):
        gp = SparseOnlineGPRegressor(kernel, alpha=noise, capacity=capacity, deletion=rule)
        gp.partial_fit(X[:1], y[:1])  # compile / warm up outside the timing
        refused = 0
        t0 = time.perf_counter()
        with threadpool_limits(1):
            for start in range(1, n, batch):
                try:
                    gp.partial_fit(X[start : start + batch], y[start : start + batch])
                except ValueError:
                    refused += 1
        seconds = time.perf_counter() - t0
        mean, std = gp.predict(recent, return_std=True)
        rmse = float(np.sqrt(np.mean((mean - truth) ** 2)))
        if rule == "oldest":
            out["rmse_oldest"] = rmse
            continue
        L, R = gp.gram_cholesky_, gp.whitened_cov_sqrt_
        LR = L @ R
        cov_basis = np.linalg.eigvalsh(LR @ LR.T)
        out.update(
            updates_per_s=(n - 1) / seconds,
            refused_batches=refused,
            finite=bool(np.all(np.isfinite(mean)) and np.all(np.isfinite(std))),
            min_eig_whitened_cov=float(np.linalg.eigvalsh(R @ R.T).min()),
            min_eig_basis_cov_rel=float(cov_basis.min() / cov_basis.max()),
            min_std_recent=float(std.min()),
            n_basis=gp.n_basis_,
            rmse=rmse,
        )
    out["rmse_window"] = window_rmse(X, y, recent, truth, kernel, noise, capacity)
    out["ratio_to_window"] = out["rmse"] / out["rmse_window"]
    print(
        f"{label:24s} k={capacity:4d}: {out['updates_per_s']:9,.0f} upd/s  refused "
        f"{out['refused_batches']}  min eig {out['min_eig_whitened_cov']:.1e}  min std "
        f"{out['min_std_recent']:.1e}  RMSE {out['rmse']:.4f} (oldest {out['rmse_oldest']:.4f}, "
        f"window {out['rmse_window']:.4f}, ratio {out['ratio_to_window']:.2f})",
        flush=True,
    )
    return out


def speed(repeats: int = 5) -> list[dict]:
    """Updates/s at k = 200, 5-D, one thread: compiled and numpy loops, two kinds of data."""
    rng = np.random.default_rng(0)
    Xi = rng.uniform(-3, 3, (60_000, 5))
    yi = np.sin(Xi).sum(1) + 0.1 * rng.standard_normal(len(Xi))
    walk = make_stream("random_walk", 60_000, n_features=5, noise=0.1, random_state=0)
    data = {
        "i.i.d. uniform 5-D": (Xi, yi, RBF(1.0)),
        "random walk 5-D": (walk.data, walk.target, RBF(walk.length_scale)),
    }
    rows = []
    with threadpool_limits(1):
        for label, (X, y, kernel) in data.items():
            warm = SparseOnlineGPRegressor(kernel, alpha=0.01, capacity=200).fit(
                X[:20_000], y[:20_000]
            )
            for loop, n in (("compiled", 20_000), ("numpy", 3_000)):
                rates = []
                for _ in range(repeats):
                    gp = copy.deepcopy(warm).set_params(loop=loop)
                    t0 = time.perf_counter()
                    gp.partial_fit(X[20_000 : 20_000 + n], y[20_000 : 20_000 + n])
                    rates.append(n / (time.perf_counter() - t0))
                row = {
                    "data": label,
                    "loop": loop,
                    "capacity": 200,
                    "n_basis": gp.n_basis_,
                    "updates_per_s_median": float(np.median(rates)),
                    "updates_per_s_all": rates,
                }
                print(
                    f"{label:20s} {loop:8s}: {row['updates_per_s_median']:9,.0f} upd/s", flush=True
                )
                rows.append(row)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="updates per stream")
    parser.add_argument("--capacities", type=int, nargs="+", default=[20, 200])
    parser.add_argument("--quick", action="store_true", help="50,000 updates, capacity 30")
    parser.add_argument("--speed", action="store_true", help="only the speed table")
    parser.add_argument("--no-speed", action="store_true", help="skip the speed table")
    parser.add_argument(
        "--streams", nargs="+", default=None, help="stream kinds to run (default: all)"
    )
    parser.add_argument("--out", default="sogp_streams.json", help="file in bench/results/")
    args = parser.parse_args()
    n, caps = (50_000, [30]) if args.quick else (args.n, args.capacities)
    streams = [s for s in STREAMS if args.streams is None or s[1] in args.streams]
    speed_rows = [] if args.no_speed else speed()
    OUT.mkdir(exist_ok=True)
    meta = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "n": n,
        "cpu_count": os.cpu_count(),
        "note": "development run on a shared 2-core machine; re-measure on a quiet one",
    }
    path = OUT / args.out
    rows: list[dict] = []
    if args.speed and path.exists():  # keep the stream rows of the last full run
        old = json.loads(path.read_text())
        rows, meta = old.get("rows", []), {**old.get("meta", {}), "speed_rerun": True}
    path.write_text(json.dumps({"meta": meta, "speed": speed_rows, "rows": rows}, indent=1))
    if args.speed:
        return
    for k in caps:  # the small capacities first: a long run that is stopped has them all
        for stream in streams:
            rows.append(run(*stream, k, n))
            # Written after every row: a long run that is stopped keeps what it measured.
            out = {"meta": meta, "speed": speed_rows, "rows": rows}
            path.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
