"""Benchmark: kernel LSH with and without pre-images (report §5.1) against linear LSH peers.

For each data set and seed: 200 held-out queries, KLSH (p = 300, t = 30), its two pre-image
variants (``literal``: the report's formula as printed; ``anchored``: the working variant,
npml's default for ``preimage=True``), the probe of issue 10 (uncentred K, z normalised by
1'w; written here from KLSH's public attributes, and encoding through ``RBF.__call__``, so
its timings are not comparable), npml's RandomHyperplaneLSH (centred) and FAISS IndexLSH.
Quality: recall of each query's 10 true kernel neighbours (the KLSH kernel: RBF with the
median length scale, or RBF(4) on the clustered set) among its 100 nearest codes,
mAP with those 10 neighbours as the relevant items, and mAP with same-label relevance where
labels exist.  Speed: encoding time of the database, every method interleaved in the same
process on one thread, median of --repeats runs, and the same on a large 128-D mixture.

Targets (issue 10): the anchored pre-images >= 3x faster than KLSH (CPU time, median over
seeds) and >= 0.8x KLSH's quality (recall and kernel-neighbour mAP, worst seed) on at least
three data sets.  On the small sets (about 1,300 points) fixed per-call costs weigh on the
speed-up; the 100,000-point mixture measures the encoding cost itself.

Run:  python bench/bench_klsh.py [--seeds 5] [--bits 32 64] [--repeats 5] [--sets ...]
Writes bench/results/klsh.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.datasets import load_digits
from sklearn.gaussian_process.kernels import RBF
from threadpoolctl import threadpool_limits

from npml.experiments.hashing import (
    kernel_neighbour_relevance,
    load_sslbook,
    load_text_terms,
    make_clustered,
    make_mixture,
    retrieval_scores,
)
from npml.hashing import KernelLSH, RandomHyperplaneLSH

OUT = Path(__file__).parent / "results"
KLSH_VARIANTS = {"KLSH": False, "pre-image literal": "literal", "pre-image anchored": "anchored"}
PEERS = ["LSH (npml, centred)", "FAISS IndexLSH"]


def data_sets() -> dict:
    """name -> (X, labels or None, kernel or None); None: KLSH's median-distance RBF."""
    sets = {}
    X, y = load_digits(return_X_y=True)
    sets["load_digits"] = (X, y, None)
    for name in ("USPS", "COIL"):  # 1500 x 241: digits (2 classes), objects (6 classes)
        X, y = load_sslbook(name)
        sets[f"SSL-book {name}"] = (X, y, None)
    X, y = load_text_terms()
    sets["SSL-book Text (1000 terms)"] = (X, y, None)
    X, y = make_clustered(20_200)
    sets["clustered 20k x 16, RBF(4)"] = (X, y, RBF(4.0))
    return sets


def faiss_encoder(X_db: np.ndarray, n_bits: int):
    import faiss

    index = faiss.IndexLSH(X_db.shape[1], n_bits)
    index.train(np.ascontiguousarray(X_db, dtype=np.float32))
    return lambda X: index.sa_encode(np.ascontiguousarray(X, dtype=np.float32))


def issue_probe(klsh: KernelLSH):
    """The probe of issue 10 (not an npml variant): weights K^{-1/2} e_S from the *uncentred*
    kernel matrix and pre-images z = X^T w / 1^T w, on KLSH's own sample, kernel and subsets.
    """
    S, kern = klsh.sample_, klsh.kernel_
    ev, V = np.linalg.eigh(kern(S))
    keep = ev > 1e-10 * ev.max()
    inv_sqrt = (V[:, keep] / np.sqrt(ev[keep])) @ V[:, keep].T
    E = np.zeros((len(S), klsh.n_bits))
    E[klsh.subsets_, np.arange(klsh.n_bits)[:, None]] = 1.0
    W = inv_sqrt @ E
    Z = (W / W.sum(0)).T @ S
    thresholds = np.median(kern(S, Z), axis=0)
    return lambda X: np.packbits(kern(X, Z) >= thresholds, axis=1, bitorder="little")


def encoders(X_db, n_bits: int, kernel, seed: int) -> dict:
    """name -> encode function (fitted on X_db), plus the KLSH kernel."""
    out = {}
    fitted = {}
    for name, pre in KLSH_VARIANTS.items():
        enc = KernelLSH(n_bits, kernel=kernel, preimage=pre, random_state=seed).fit(X_db)
        fitted[name] = enc
        out[name] = enc.encode
    out["probe of issue 10"] = issue_probe(fitted["KLSH"])
    lsh = RandomHyperplaneLSH(n_bits, center=True, random_state=seed).fit(X_db)
    out["LSH (npml, centred)"] = lsh.encode
    try:
        out["FAISS IndexLSH"] = faiss_encoder(X_db, n_bits)
    except ImportError:  # pragma: no cover - faiss is a benchmark extra
        pass
    return out, fitted["KLSH"].kernel_


def timed_encodes(fns: dict, X: np.ndarray, repeats: int) -> dict:
    """Median wall and CPU seconds of fn(X) for every fn, interleaved round by round.

    Every method runs on one thread, so CPU time is the work done; on a shared machine it is
    the steadier of the two (wall time also counts waiting for a core and page faults).
    """
    wall = {name: [] for name in fns}
    cpu = {name: [] for name in fns}
    for fn in fns.values():  # warm-up (allocations, first-call costs)
        fn(X[:50])
    for _ in range(repeats):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn(X)
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - t0)
    return {name: (float(np.median(wall[name])), float(np.median(cpu[name]))) for name in fns}


def run_set(name, X, y, kernel, bits, seeds, repeats) -> dict:
    res = {}
    for n_bits in bits:
        per_seed = []
        for seed in seeds:
            rng = np.random.default_rng(1000 + seed)
            q = rng.choice(len(X), size=200, replace=False)
            mask = np.ones(len(X), bool)
            mask[q] = False
            X_db, X_q = X[mask], X[q]
            fns, kern = encoders(X_db, n_bits, kernel, seed)
            rel = kernel_neighbour_relevance(kern, X_q, X_db, 10)
            lab = y[q][:, None] == y[mask][None, :]
            row = {}
            for method, fn in fns.items():
                c_db, c_q = fn(X_db), fn(X_q)
                knn = retrieval_scores(c_db, c_q, n_bits, rel)
                row[method] = {
                    "recall": knn["recall@100"],
                    "map_knn": knn["mAP"],
                    "map_label": retrieval_scores(c_db, c_q, n_bits, lab)["mAP"],
                }
            row["_encode_s"] = timed_encodes(fns, X_db, repeats)
            per_seed.append(row)
        methods = [m for m in per_seed[0] if not m.startswith("_")]
        summary = {}
        for method in methods:
            entry = {}
            for metric in ("recall", "map_knn", "map_label"):
                vals = np.array([r[method][metric] for r in per_seed])
                base = np.array([r["KLSH"][metric] for r in per_seed])
                entry[metric] = float(vals.mean())
                entry[f"{metric}_per_seed"] = vals.tolist()
                entry[f"{metric}_ratio_min"] = float(np.min(vals / np.maximum(base, 1e-12)))
            for i, clock in enumerate(("wall", "cpu")):
                enc = np.array([r["_encode_s"][method][i] for r in per_seed])
                base = np.array([r["_encode_s"]["KLSH"][i] for r in per_seed])
                ratio = base / np.maximum(enc, 1e-9)
                entry[f"encode_ms_{clock}"] = float(np.median(enc) * 1e3)
                entry[f"speedup_{clock}_median"] = float(np.median(ratio))
                entry[f"speedup_{clock}_per_seed"] = ratio.tolist()
            summary[method] = entry
        res[str(n_bits)] = summary
        print(f"\n{name} ({len(X) - 200} database points, {X.shape[1]} features), {n_bits} bits:")
        print(
            f"  {'method':22s} {'recall':>7s} {'(min x)':>8s} {'mAP-kNN':>8s} {'(min x)':>8s} "
            f"{'mAP-lab':>8s} {'cpu ms':>8s} {'speed-up':>9s} {'wall ms':>8s} {'speed-up':>9s}"
        )
        for method, e in summary.items():
            print(
                f"  {method:22s} {e['recall']:7.3f} {e['recall_ratio_min']:8.2f} "
                f"{e['map_knn']:8.3f} {e['map_knn_ratio_min']:8.2f} {e['map_label']:8.3f} "
                f"{e['encode_ms_cpu']:8.2f} {e['speedup_cpu_median']:9.1f} "
                f"{e['encode_ms_wall']:8.2f} {e['speedup_wall_median']:9.1f}",
                flush=True,
            )
    return res


def large_timing(n: int, n_bits: int, repeats: int) -> dict:
    """Encoding time on the 128-D mixture (n points), KLSH kernel = median RBF."""
    X = make_mixture(n, seed=0)
    fns, _ = encoders(X, n_bits, None, 0)
    med = timed_encodes(fns, X, repeats)
    return {
        m: {
            "us_per_point_wall": w / n * 1e6,
            "us_per_point_cpu": c / n * 1e6,
            "speedup_wall": med["KLSH"][0] / w,
            "speedup_cpu": med["KLSH"][1] / c,
        }
        for m, (w, c) in med.items()
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--bits", type=int, nargs="+", default=[32, 64])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sets", nargs="*", default=None, help="subset of data-set names")
    parser.add_argument("--large", type=int, default=100_000, help="mixture size for timing")
    args = parser.parse_args()
    try:
        import faiss

        faiss.omp_set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    seeds = list(range(args.seeds))
    results = {}
    with threadpool_limits(1):  # one thread for every method: a like-for-like comparison
        for name, (X, y, kernel) in data_sets().items():
            if args.sets and not any(s in name for s in args.sets):
                continue
            results[name] = run_set(name, X, y, kernel, args.bits, seeds, args.repeats)
        large = {str(b): large_timing(args.large, b, args.repeats) for b in args.bits}
    print(f"\nencoding {args.large:,} x 128 mixture points (us per point, speed-up over KLSH):")
    for b, rows in large.items():
        for m, r in rows.items():
            print(
                f"  {b:>3s} bits {m:22s} cpu {r['us_per_point_cpu']:8.2f} "
                f"({r['speedup_cpu']:5.1f}x)  wall {r['us_per_point_wall']:8.2f} "
                f"({r['speedup_wall']:5.1f}x)"
            )
    verdict = {}
    for variant in ("pre-image anchored", "pre-image literal"):
        quality = [
            name
            for name, by_bits in results.items()
            if all(
                e[variant]["recall_ratio_min"] >= 0.8 and e[variant]["map_knn_ratio_min"] >= 0.8
                for e in by_bits.values()
            )
        ]
        speed = [
            name
            for name, by_bits in results.items()
            if all(e[variant]["speedup_cpu_median"] >= 3.0 for e in by_bits.values())
        ]
        large_ok = all(rows[variant]["speedup_cpu"] >= 3.0 for rows in large.values())
        verdict[variant] = {"quality": quality, "speed": speed, "speed_large_mixture": large_ok}
        print(
            f"\n{variant}: >= 0.8x KLSH's recall and kernel-neighbour mAP on every seed and code "
            f"length on {len(quality)} of {len(results)} data sets {quality}; >= 3x faster "
            f"(median CPU time over seeds) on {speed}; on the {args.large:,}-point mixture: "
            f"{large_ok}"
        )
    OUT.mkdir(exist_ok=True)
    (OUT / "klsh.json").write_text(
        json.dumps(
            {
                "benchmark": "klsh",
                "seeds": seeds,
                "bits": args.bits,
                "repeats": args.repeats,
                "threads": 1,
                "queries": 200,
                "neighbours": 10,
                "depth": 100,
                "klsh": {"n_samples": 300, "subset_size": 30},
                "data_sets": results,
                "large_timing": {"n": args.large, "d": 128, "rows": large},
                "passes_targets": verdict,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
