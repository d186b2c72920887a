"""Benchmark: Hamming k-NN search, npml HammingIndex against faiss.IndexBinaryFlat.

1M random codes, 1000 queries, k = 10, both libraries on all cores of this machine, in the
same process: queries per second (median of --repeats runs), their ratio, single-query
latency, and a check that the distances agree.  Targets: >= 1.0x FAISS at 64 bits and
>= 0.8x at 128 and 256 bits.

Run:  python bench/bench_hamming.py [--n 1000000] [--queries 1000] [--repeats 5]
Writes bench/results/hamming.json.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from npml.experiments.hashing import search_speed

OUT = Path(__file__).parent / "results"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    import faiss

    faiss.omp_set_num_threads(len(os.sched_getaffinity(0)))
    rows = search_speed(args.n, args.queries, [64, 128, 256], repeats=args.repeats)
    keys = [
        "bits",
        "codes",
        "npml_qps",
        "faiss_qps",
        "ratio",
        "npml_single_query_ms",
        "same_distances",
    ]
    out = [dict(zip(keys, r, strict=True)) for r in rows]
    for r in out:
        print(
            f"{r['bits']:4d} bits: npml {r['npml_qps']:9.0f} q/s  FAISS {r['faiss_qps']:9.0f} "
            f"q/s  ratio {r['ratio']:.2f}  single {r['npml_single_query_ms']:.2f} ms  "
            f"same distances: {r['same_distances']}"
        )
    OUT.mkdir(exist_ok=True)
    (OUT / "hamming.json").write_text(
        json.dumps(
            {
                "benchmark": "hamming",
                "n": args.n,
                "queries": args.queries,
                "k": 10,
                "threads": len(os.sched_getaffinity(0)),
                "repeats": args.repeats,
                "rows": out,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
