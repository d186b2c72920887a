"""Benchmark: exact k-NN by multi-index hashing against flat scans and FAISS's hash indexes.

10**7 codes of 64 bits from a real encoder (RandomHyperplaneLSH, and ITQ, of a clustered
data set: a 10,000-centre Gaussian mixture in 32-D, held-out queries from the same
mixture), k = 10.  npml HammingMultiIndex (exact) against npml HammingIndex and FAISS
IndexBinaryFlat (exact scans), and FAISS IndexBinaryMultiHash / IndexBinaryHash at several
nflip (approximate: their tie-aware recall@10 is reported beside their speed).  Batch of
--queries and --single single queries, 1 and 2 threads, interleaved rounds, medians and
quartiles, machine load recorded.  Goal (issue 14): >= 10x both scans at 10**7 codes.

Run:  python bench/bench_mih.py [--n 10000000] [--encoders lsh itq] [--queries 1000]
      [--single 50] [--threads 1 2] [--repeats 5]
Writes bench/results/mih.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from bench_hamming import machine
from npml.experiments.hashing_search import mih_speed, mixture_codes

OUT = Path(__file__).parent / "results"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=float, default=1e7)
    parser.add_argument("--bits", type=int, default=64)
    parser.add_argument("--encoders", nargs="+", default=["lsh", "itq"])
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--single", type=int, default=50)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=str(OUT / "mih.json"))
    args = parser.parse_args()
    info = machine()
    runs = {}
    n = int(args.n)
    for enc in args.encoders:
        t0 = time.perf_counter()
        codes, queries = mixture_codes(n, args.bits, args.queries, encoder=enc)
        gen = time.perf_counter() - t0
        res = mih_speed(
            codes,
            queries,
            args.bits,
            threads=args.threads,
            repeats=args.repeats,
            n_single=args.single,
            faiss_hash=((4, 16, (0, 1, 2)), (3, 21, (0, 1))),
            faiss_single_hash=((24, (1, 2, 3)),),
        )
        res["generation_seconds"] = gen
        runs[enc] = res
        print(
            f"\n{enc.upper()} {args.bits}-bit codes of a clustered set, {n:,} codes; 10-NN "
            f"distance p10/p50/p90 {res['kth_distance']}; {res['n_tables']} tables, "
            f"{res['fallback_queries']} fallback queries; load average "
            f"{res['load']['loadavg']:.1f}, others kept {res['load']['other_cores_busy'] or 0:.2f}"
            " cores busy"
        )
        print(
            f" {'method':52s} thr mode    ms/query [q1-q3]           x npml scan  x FAISS  recall"
        )
        for r in res["rows"]:
            print(
                f" {r['method']:52s} {r['threads']:3d} {r['mode']:6s}"
                f" {r['ms_per_query']:9.4f} [{r['q1_ms']:.4f}-{r['q3_ms']:.4f}]"
                f" {r['speedup_vs_npml_scan']:9.1f} {r['speedup_vs_faiss_scan']:8.1f}"
                f" {r['recall']:7.3f}"
            )
        print(
            " build seconds:",
            {k: round(v, 2) for k, v in res["builds"].items()},
            " MIH memory MB:",
            round(res["memory_mb"]["npml HammingMultiIndex"]),
        )
    out = Path(args.out)
    out.parent.mkdir(exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "mih",
                "n": n,
                "bits": args.bits,
                "k": 10,
                "queries": args.queries,
                "single_queries": args.single,
                "threads": args.threads,
                "repeats": args.repeats,
                "machine": info,
                "runs": runs,
            },
            indent=1,
        )
    )
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
