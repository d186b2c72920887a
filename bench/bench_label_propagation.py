"""Benchmark: npml's LabelPropagation (default settings) against scikit-learn's, end to end.

Several kinds of data (``npml.semi_supervised.make_propagation_workload``): overlapping
10-D blobs, a well-separated 10-D mixture, two moons rotated into 10-D, a 3-D swiss roll
and text-like sparse tf-idf rows; 1% of the points labelled, 10-NN graphs for both
libraries:

* npml: ``LabelPropagation(n_neighbors=10)``, every other setting at its default (so
  ``knn_algorithm="auto"``: exact search below 30k points or 6 features, npml's
  random-projection forest above (and for sparse rows whose exact search costs too much);
  closed form by sparse LU or block CG; one thread, ``n_jobs=None``);
* scikit-learn: ``LabelPropagation(kernel="knn", n_neighbors=10)`` (defaults otherwise:
  ``max_iter=1000``, one thread).

Each (kind, n) runs in its own subprocess, which first fits both on 2,000 points so that
one-time JIT compilation (numba code, cached on disk) is not timed, then
alternates the two libraries ``--repeats`` times (sizes above ``--repeat-max`` run once).
Reported: median wall-clock and CPU seconds of each, the ratio of the medians
(scikit-learn / npml), the accuracy on the unlabelled points of each, and, for npml, the
graph time alone and the propagation's iteration count.  The machine the numbers come from
is recorded in the JSON.

Run:  python bench/bench_label_propagation.py [--kinds blobs text ...] [--sizes 2000 100000]
          [--repeats 5] [--repeat-max 100000] [--update] [--out PATH]
Writes bench/results/label_propagation.json (``--update`` keeps the rows not re-run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "results"
KINDS = ("blobs", "mixture", "moons-10d", "swiss-roll", "text")


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def _warm_solvers() -> None:
    """Load (or compile) both CG preconditioners' numba code outside the timings.

    The 2,000-point warm-up fit is solved by sparse LU, so it does not reach them."""
    from npml.semi_supervised import knn_graph
    from npml.semi_supervised._solvers import block_pcg

    W = knn_graph(np.random.default_rng(0).normal(size=(300, 3)), 5)
    d = np.asarray(W.sum(1)).ravel() + 1.0
    for m, pre in ((1, "ssor"), (3, "ssor"), (9, "jacobi")):
        block_pcg(W, np.ones((300, m)), d, 1e-6, 100, off_diagonal=True, preconditioner=pre)


def run_one(kind: str, n: int, repeats: int) -> dict:
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.semi_supervised import LabelPropagation as SkLabelPropagation

    from npml.semi_supervised import (
        LabelPropagation,
        knn_graph,
        make_propagation_workload,
        resolve_knn_algorithm,
        sparse_exact_cost,
    )

    warnings.simplefilter("ignore", ConvergenceWarning)  # scikit-learn stops at max_iter
    X, y, y_part = make_propagation_workload(kind, n, random_state=0)
    unl = y_part == -1
    Xw, _, yw = make_propagation_workload(kind, 2000, random_state=1)
    LabelPropagation(n_neighbors=10).fit(Xw, yw)  # warm-up: caches, imports
    sparse = not isinstance(X, np.ndarray)
    cost = sparse_exact_cost(X) if sparse else None
    search = resolve_knn_algorithm("auto", n, X.shape[1], sparse=sparse, exact_cost=cost)
    if search != "exact":
        knn_graph(Xw, 10, algorithm=search)  # the search's numba compilation
    _warm_solvers()
    SkLabelPropagation(kernel="knn", n_neighbors=10).fit(Xw, yw)

    def ours():
        return LabelPropagation(n_neighbors=10).fit(X, y_part)

    def theirs():
        return SkLabelPropagation(kernel="knn", n_neighbors=10).fit(X, y_part)

    rec = {"npml": [], "sklearn": []}
    acc = {}
    n_iter = {}
    for _ in range(repeats):
        for lib, fn in (("sklearn", theirs), ("npml", ours)):
            model, wall, cpu = _timed(fn)
            rec[lib].append((wall, cpu))
            acc[lib] = float(np.mean(model.transduction_[unl] == y[unl]))
            n_iter[lib] = int(model.n_iter_)
    _, g_wall, g_cpu = _timed(lambda: knn_graph(X, 10, random_state=None))
    row = {
        "kind": kind,
        "n": n,
        "n_features": int(X.shape[1]),
        "sparse": sparse,
        "n_labelled": int((~unl).sum()),
        "repeats": repeats,
        "npml_search": search,
        "npml_graph_s": g_wall,
        "npml_graph_cpu_s": g_cpu,
        "npml_n_iter": n_iter["npml"],
        "sklearn_n_iter": n_iter["sklearn"],
    }
    for lib in ("npml", "sklearn"):
        walls = [w for w, _ in rec[lib]]
        cpus = [c for _, c in rec[lib]]
        row[f"{lib}_s"] = float(np.median(walls))
        row[f"{lib}_cpu_s"] = float(np.median(cpus))
        row[f"{lib}_s_runs"] = walls
        row[f"{lib}_accuracy"] = acc[lib]
    row["speedup"] = row["sklearn_s"] / row["npml_s"]
    row["speedup_cpu"] = row["sklearn_cpu_s"] / row["npml_cpu_s"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000, 100_000])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each library")
    parser.add_argument("--repeat-max", type=int, default=100_000, help="larger sizes run once")
    parser.add_argument("--update", action="store_true", help="keep the other rows")
    parser.add_argument("--out", type=Path, default=OUT / "label_propagation.json")
    parser.add_argument("--one", nargs=3, metavar=("KIND", "N", "R"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one[0], int(args.one[1]), int(args.one[2]))))
        return
    path = args.out
    old = []
    if args.update and path.exists():
        old = [r for r in json.loads(path.read_text()).get("rows", []) if "kind" in r]
    rows: list[dict] = []
    for n in args.sizes:
        for kind in args.kinds:
            repeats = args.repeats if n <= args.repeat_max else 1
            res = subprocess.run(
                [sys.executable, __file__, "--one", kind, str(n), str(repeats)],
                capture_output=True,
                text=True,
                timeout=6000,
            )
            if res.returncode != 0:
                row = {"kind": kind, "n": n, "error": res.stderr.strip().splitlines()[-1]}
            else:
                row = json.loads(res.stdout.strip().splitlines()[-1])
                print(
                    f"{kind:>10} n={n:>7}: npml {row['npml_s']:.2f} s "
                    f"(graph {row['npml_graph_s']:.2f} s, {row['npml_search']}, "
                    f"{row['npml_n_iter']} it, acc {row['npml_accuracy']:.3f})  "
                    f"scikit-learn {row['sklearn_s']:.2f} s (acc {row['sklearn_accuracy']:.3f})"
                    f"  ratio {row['speedup']:.1f}x (CPU {row['speedup_cpu']:.1f}x)",
                    flush=True,
                )
            rows.append(row)
            _write(path, old, rows)  # after every row: a long run keeps what it measured


def _write(path: Path, old: list[dict], rows: list[dict]) -> None:
    done = {(r["kind"], r["n"]) for r in rows}
    merged = [r for r in old if (r["kind"], r["n"]) not in done] + rows
    merged.sort(key=lambda r: (r["n"], r["kind"]))
    meta = {
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
        "load_average_at_end": os.getloadavg(),
        "note": "medians of alternating runs in one process per (kind, n); ratio = sklearn / npml",
    }
    path.parent.mkdir(exist_ok=True)
    path.write_text(
        json.dumps({"benchmark": "label_propagation", **meta, "rows": merged}, indent=1)
    )


if __name__ == "__main__":
    main()
