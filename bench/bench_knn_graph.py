"""Benchmark: k-NN graph searches of npml against pynndescent and the exact searches.

For each kind of ``npml.semi_supervised.make_propagation_workload`` data and size: npml's
random-projection forest (``knn_algorithm="rp_forest"``, ``forest_knn`` defaults),
pynndescent's NN-descent (``"nn_descent"``) and the exact search npml would use (scipy's
cKDTree for dense rows, the compiled inverted-index scan for sparse ones), each on one
thread, k = 10.  Reported: median CPU seconds over ``--repeats`` alternating runs, the
recall of the exact neighbours (a found neighbour counts if it is within the k-th exact
distance, so ties count) and the share of neighbours of the row's own class (what label
propagation needs), for the exact search too.

Run:  python bench/bench_knn_graph.py [--kinds text moons-10d ...] [--sizes 20000 100000]
          [--repeats 3] [--out PATH]
Writes bench/results/knn_graph.json (rows of other kinds/sizes are kept).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

OUT = Path(__file__).parent / "results" / "knn_graph.json"
KINDS = ("blobs", "mixture", "moons-10d", "text")


def _cpu(fn):
    c = time.process_time()
    out = fn()
    return out, time.process_time() - c


def run(kind: str, n: int, repeats: int, k: int = 10) -> dict:
    from pynndescent import NNDescent
    from scipy.spatial import cKDTree

    from npml.semi_supervised import make_propagation_workload
    from npml.semi_supervised._graphs import _sparse_exact_knn
    from npml.semi_supervised._knn_forest import forest_knn

    X, y, _ = make_propagation_workload(kind, n, random_state=0)
    Xw, _, _ = make_propagation_workload(kind, 2000, random_state=1)
    sparse = sp.issparse(X)
    forest_knn(Xw, k, random_state=0)  # numba: load or compile outside the timings
    _ = NNDescent(Xw, n_neighbors=k + 1, random_state=0, n_jobs=1).neighbor_graph

    def exact():
        if sparse:
            ind, d2 = _sparse_exact_knn(X, k + 1, 1)
            return ind[:, 1:], d2[:, 1:]
        d, ind = cKDTree(X).query(X, k=k + 1, workers=1)
        return ind[:, 1:], d[:, 1:] ** 2

    def forest():
        ind, d2, _ = forest_knn(X, k, random_state=0)
        return ind, d2

    def nndescent():
        ind, _ = NNDescent(X, n_neighbors=k + 1, random_state=0, n_jobs=1).neighbor_graph
        return ind[:, 1:], None

    (ex_ind, ex_d2), ex_cpu = _cpu(exact)
    kth = ex_d2[:, -1]
    sq = np.asarray(X.multiply(X).sum(1)).ravel() if sparse else (X**2).sum(1)

    def quality(ind):
        if sparse:
            dot = np.asarray(X[np.repeat(np.arange(n), k)].multiply(X[ind.ravel()]).sum(1))
            d2 = np.maximum(sq[:, None] + sq[ind] - 2.0 * dot.reshape(n, k), 0.0)
        else:
            d2 = ((X[:, None, :] - X[ind]) ** 2).sum(-1)
        recall = float(np.mean(d2 <= kth[:, None] * (1 + 1e-9) + 1e-12))
        return recall, float(np.mean(y[ind] == y[:, None]))

    times = {"rp_forest": [], "nn_descent": []}
    found = {}
    for _ in range(repeats):
        for name, fn in (("rp_forest", forest), ("nn_descent", nndescent)):
            (ind, _), cpu = _cpu(fn)
            times[name].append(cpu)
            found[name] = ind
    row = {
        "kind": kind,
        "n": n,
        "k": k,
        "sparse": sparse,
        "repeats": repeats,
        "exact_cpu_s": ex_cpu,
        "exact_same_class": float(np.mean(y[ex_ind] == y[:, None])),
    }
    for name in times:
        recall, same = quality(found[name])
        row[f"{name}_cpu_s"] = float(np.median(times[name]))
        row[f"{name}_cpu_s_runs"] = times[name]
        row[f"{name}_recall"] = recall
        row[f"{name}_same_class"] = same
    row["nn_descent_over_rp_forest"] = row["nn_descent_cpu_s"] / row["rp_forest_cpu_s"]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument("--sizes", nargs="+", type=int, default=[20_000, 100_000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    old = json.loads(args.out.read_text())["rows"] if args.out.exists() else []
    rows = []
    for n in args.sizes:
        for kind in args.kinds:
            row = run(kind, n, args.repeats)
            rows.append(row)
            print(
                f"{kind:>10} n={n:>7}: rp_forest {row['rp_forest_cpu_s']:.2f} s "
                f"(recall {row['rp_forest_recall']:.3f}, same class "
                f"{row['rp_forest_same_class']:.3f})  nn_descent {row['nn_descent_cpu_s']:.2f} s "
                f"(recall {row['nn_descent_recall']:.3f}, same class "
                f"{row['nn_descent_same_class']:.3f})  exact {row['exact_cpu_s']:.2f} s "
                f"(same class {row['exact_same_class']:.3f})",
                flush=True,
            )
            done = {(r["kind"], r["n"]) for r in rows}
            merged = [r for r in old if (r["kind"], r["n"]) not in done] + rows
            merged.sort(key=lambda r: (r["n"], r["kind"]))
            args.out.parent.mkdir(exist_ok=True)
            args.out.write_text(
                json.dumps(
                    {
                        "benchmark": "knn_graph",
                        "machine": platform.platform(),
                        "cpus": os.cpu_count(),
                        "load_average_at_end": os.getloadavg(),
                        "note": "CPU seconds, one thread, medians of alternating runs",
                        "rows": merged,
                    },
                    indent=1,
                )
            )


if __name__ == "__main__":
    main()
