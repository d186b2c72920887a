"""Benchmark: approximate k-NN on dense vectors, recall@10 against queries per second.

npml HashingNearestNeighbors (ITQ 64 bits, LSH 128 bits; exact re-ranking of 10/100/1000
Hamming candidates found by a scan or by multi-index hashing) against FAISS IndexLSH,
FAISS IndexHNSWFlat and exact brute force, on a 128-D Gaussian mixture of --n points with
200 queries.

Run:  python bench/bench_ann.py [--n 100000] [--threads 2]
Writes bench/results/ann.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from npml.experiments.hashing_search import ann_curves

OUT = Path(__file__).parent / "results"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    rows = ann_curves(args.n, n_jobs=args.threads)
    for r in rows:
        print(f"{r[0]:44s} {r[1]!s:12s} recall@10 {r[2]:.3f}  {r[3]:9.0f} q/s")
    OUT.mkdir(exist_ok=True)
    (OUT / "ann.json").write_text(
        json.dumps(
            {
                "benchmark": "ann",
                "n": args.n,
                "queries": 200,
                "threads": args.threads,
                "rows": [
                    dict(zip(["method", "setting", "recall_at_10", "qps"], r, strict=True))
                    for r in rows
                ],
            },
            indent=1,
            default=str,
        )
    )


if __name__ == "__main__":
    main()
