"""Benchmark: exact Hamming k-NN by flat scan, npml HammingIndex against faiss.IndexBinaryFlat.

Random codes (64, 128, 256 bits), k = 10, at 10**6 and 10**7 codes; a batch of 1000
queries and single queries (one call each); 1 thread and 2 threads.  Both libraries run in
the same process, *interleaved*: each round calls every (library, threads, mode) once, in
a rotated order, and the figures are medians over --repeats rounds with quartiles, so a
burst of load from other processes hits both alike.  The machine load of each run (load
average, cores kept busy by other processes) is recorded beside the numbers, with this
machine's popcount limit (codes compared per second per core by a minimal
XOR + popcount + compare kernel) and each library's per-core throughput against it.
Goal (issue 14): >= 1.2x FAISS at every code length, size, mode and thread count.

Run:  python bench/bench_hamming.py [--n 1000000 10000000] [--bits 64 128 256]
      [--queries 1000] [--single 50] [--threads 1 2] [--repeats 5]
Writes bench/results/hamming.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from npml.experiments.hashing_search import flat_speed

OUT = Path(__file__).parent / "results"


def machine() -> dict:
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if "model name" in ln), "")
    except OSError:
        pass
    import faiss
    import numba
    import numpy

    return {
        "cpu": model,
        "cores": len(os.sched_getaffinity(0)),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "faiss": faiss.__version__,
        "loadavg_at_start": os.getloadavg()[0],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=float, nargs="+", default=[1e6, 1e7])
    parser.add_argument("--bits", type=int, nargs="+", default=[64, 128, 256])
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--single", type=int, default=50)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=str(OUT / "hamming.json"))
    args = parser.parse_args()
    info = machine()
    runs = []
    t_start = time.perf_counter()
    for n in (int(x) for x in args.n):
        res = flat_speed(
            n,
            args.bits,
            n_queries=args.queries,
            n_single=args.single,
            threads=args.threads,
            repeats=args.repeats,
        )
        runs.append(res)
        print(
            f"\n{n:,} codes; load average {res['load']['loadavg']:.1f}, other processes kept "
            f"{res['load']['other_cores_busy'] or 0:.2f} cores busy"
        )
        print(
            " bits thr mode      npml ms [q1-q3]          FAISS ms [q1-q3]        FAISS/npml"
            "  npml/limit FAISS/limit"
        )
        for r in res["rows"]:
            lim = res["limit"][r["bits"]]
            print(
                f" {r['bits']:4d} {r['threads']:3d} {r['mode']:6s}"
                f" {r['npml_ms']:9.4f} [{r['npml_q1_ms']:.4f}-{r['npml_q3_ms']:.4f}]"
                f" {r['faiss_ms']:9.4f} [{r['faiss_q1_ms']:.4f}-{r['faiss_q3_ms']:.4f}]"
                f" {r['ratio']:7.2f}x {r['npml_codes_per_s_core'] / lim:9.0%}"
                f" {r['faiss_codes_per_s_core'] / lim:9.0%}"
                f"   | {r['npml_codes_per_cpu_s'] / lim:5.0%}"
                f" {r['faiss_codes_per_cpu_s'] / lim:5.0%}"
                f"{'' if r['same_distances'] else '  DISTANCES DIFFER'}"
            )
        print(
            " popcount limit (Gcodes/s/core):",
            {b: round(v / 1e9, 2) for b, v in res["limit"].items()},
        )
    out = Path(args.out)
    out.parent.mkdir(exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "hamming",
                "k": 10,
                "queries": args.queries,
                "single_queries": args.single,
                "threads": args.threads,
                "repeats": args.repeats,
                "machine": info,
                "seconds": time.perf_counter() - t_start,
                "runs": runs,
            },
            indent=1,
        )
    )
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
