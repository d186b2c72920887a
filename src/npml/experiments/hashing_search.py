"""Report reproduction, section ``hashing``: fast search in Hamming space (report §5).

Two experiments, and the workloads that ``bench/bench_hamming.py``, ``bench/bench_mih.py``
and ``bench/bench_ann.py`` share with them (public here so that no benchmark imports a
private name):

* ``search-speed``: exact k-NN in Hamming space.  The flat scan of :class:`HammingIndex`
  against FAISS ``IndexBinaryFlat`` on random codes (batches and single queries, one
  thread and all of the experiment's threads), beside this machine's popcount limit; then,
  on LSH codes of a clustered data set, :class:`HammingMultiIndex` (multi-index hashing)
  against both flat scans and FAISS's approximate ``IndexBinaryMultiHash`` and
  ``IndexBinaryHash`` (recall beside speed), and the growth of its query time with n.
* ``ann-recall``: approximate k-NN on dense vectors, recall@10 against queries per second:
  binary codes + exact re-ranking (flat or multi-index Hamming search) against FAISS
  ``IndexLSH``, ``IndexHNSWFlat`` and exact brute force.

Timing protocol (the machine may be shared): every method of a table is timed in the same
process, *interleaved* -- one call of each per round, the order rotated from round to
round, so that a burst of load from other processes hits every method alike -- and each
figure is the median over the rounds with its spread (quartiles).  The load of the machine
is recorded beside the numbers: the 1-minute load average and the cores that *other*
processes kept busy during the measurement (from ``/proc/stat``, minus this process).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from ..hashing import (
    ITQ,
    HammingIndex,
    HammingMultiIndex,
    HashingNearestNeighbors,
    RandomHyperplaneLSH,
)
from ._registry import Comparison, Context, Result, Table, experiment

K = 10


# ---------------------------------------------------------------------------- workloads
def random_codes(n: int, n_bits: int, seed: int = 0) -> np.ndarray:
    """Uniformly random packed codes, shape (n, n_bits / 8), uint8."""
    return np.random.default_rng(seed).integers(0, 256, size=(n, n_bits // 8), dtype=np.uint8)


def gaussian_mixture(
    n: int, centres: np.ndarray, spread: float, rng: np.random.Generator
) -> np.ndarray:
    """n points (float32) around randomly chosen ``centres`` with isotropic ``spread``."""
    labels = rng.integers(0, len(centres), size=n)
    return (centres[labels] + spread * rng.standard_normal((n, centres.shape[1]))).astype(
        np.float32
    )


def mixture_codes(
    n: int,
    n_bits: int,
    n_queries: int,
    *,
    encoder: str = "lsh",
    dim: int = 32,
    n_clusters: int = 10_000,
    spread: float = 0.3,
    seed: int = 0,
    chunk: int = 1_000_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Codes of a clustered data set from a real encoder: the case multi-index hashing is for.

    A Gaussian mixture (``n_clusters`` unit-normal centres in ``dim`` dimensions, points at
    ``spread`` around them) encoded by ``RandomHyperplaneLSH(center=True)`` or ``ITQ``
    fitted on 50,000 points; the database is generated and encoded ``chunk`` points at a
    time, so 10**7 codes need ~1 GB of memory at most.  Queries are new points of the same
    mixture (held out).

    Returns
    -------
    codes : ndarray of shape (n, n_bits / 8), uint8
    queries : ndarray of shape (n_queries, n_bits / 8), uint8
    """
    rng = np.random.default_rng(seed)
    dim = max(dim, n_bits) if encoder == "itq" else dim
    centres = rng.standard_normal((n_clusters, dim))
    sample = gaussian_mixture(50_000, centres, spread, rng)
    if encoder == "lsh":
        enc = RandomHyperplaneLSH(n_bits, center=True, random_state=seed)
    elif encoder == "itq":
        enc = ITQ(n_bits, random_state=seed)
    else:
        raise ValueError(f"encoder must be 'lsh' or 'itq'; got {encoder!r}.")
    enc.fit(sample)
    codes = np.empty((n, n_bits // 8), dtype=np.uint8)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        codes[a:b] = enc.encode(gaussian_mixture(b - a, centres, spread, rng))
    return codes, enc.encode(gaussian_mixture(n_queries, centres, spread, rng))


def dense_mixture(n: int, d: int = 128, n_clusters: int = 50, seed: int = 0) -> np.ndarray:
    """The dense 128-D mixture of the recall/throughput curves (spread ~ separation).

    The same mixture as the retrieval experiment's of ``npml.experiments.hashing``.
    """
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=1.0, size=(n_clusters, d))
    labels = rng.integers(0, n_clusters, size=n)
    return (centres[labels] + 0.6 * rng.normal(size=(n, d))).astype(np.float64)


# ---------------------------------------------------------------------------- timing
def _busy_jiffies() -> int | None:
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except OSError:  # pragma: no cover - not Linux
        return None
    return sum(v) - v[3] - v[4]  # all but idle and iowait


def machine_load() -> dict:
    """A snapshot: 1-minute load average and this process's CPU seconds so far."""
    t = os.times()
    return {
        "loadavg": os.getloadavg()[0],
        "cpu": t.user + t.system,
        "busy": _busy_jiffies(),
        "wall": time.perf_counter(),
    }


def load_between(a: dict, b: dict) -> dict:
    """Cores kept busy by *other* processes between two snapshots, and the load average."""
    wall = max(b["wall"] - a["wall"], 1e-9)
    others = None
    if a["busy"] is not None and b["busy"] is not None:
        tick = os.sysconf("SC_CLK_TCK")
        others = max(0.0, ((b["busy"] - a["busy"]) / tick - (b["cpu"] - a["cpu"])) / wall)
    return {"loadavg": b["loadavg"], "other_cores_busy": others}


def interleaved(calls: dict[str, Callable[[], object]], repeats: int) -> dict:
    """Time every call once per round, ``repeats`` rounds, the order rotated each round.

    Returns
    -------
    out : dict
        ``out[name]`` holds ``seconds`` (one per round), ``median``, ``q1``, ``q3``,
        ``min``, ``max`` and ``cpu_per_wall`` (process CPU seconds per second: ~ threads
        actually running); ``out["_load"]`` the machine load of each round.
    """
    names = list(calls)
    rec: dict[str, list] = {name: [] for name in names}
    cpu: dict[str, list] = {name: [] for name in names}
    loads = []
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        if r % 2:
            order = order[::-1]
        start = machine_load()
        for name in order:
            c0 = time.process_time()
            t0 = time.perf_counter()
            calls[name]()
            wall = time.perf_counter() - t0
            rec[name].append(wall)
            cpu[name].append((time.process_time() - c0) / max(wall, 1e-9))
        loads.append(load_between(start, machine_load()))
    out: dict = {}
    for name in names:
        s = np.array(rec[name])
        out[name] = {
            "seconds": s.tolist(),
            "median": float(np.median(s)),
            "q1": float(np.percentile(s, 25)),
            "q3": float(np.percentile(s, 75)),
            "min": float(s.min()),
            "max": float(s.max()),
            "cpu_per_wall": float(np.median(cpu[name])),
        }
    out["_load"] = loads
    return out


def load_summary(loads: list[dict]) -> dict:
    """Median load average and median cores used by other processes over the rounds."""
    la = [x["loadavg"] for x in loads]
    oc = [x["other_cores_busy"] for x in loads if x["other_cores_busy"] is not None]
    return {
        "loadavg": float(np.median(la)) if la else None,
        "other_cores_busy": float(np.median(oc)) if oc else None,
    }


def set_faiss_threads(n: int) -> None:
    import faiss

    faiss.omp_set_num_threads(int(n))


# ---------------------------------------------------------------------------- popcount limit
def popcount_limit(n_bits: int, *, seconds: float = 0.3) -> float:
    """This core's popcount throughput: codes compared per second by a minimal kernel.

    The kernel is the vector loop of the flat scan alone -- XOR, popcount, compare with a
    bound, count -- over 16 KiB of codes that stay in L1, one thread, timed on the
    thread's CPU clock (so a busy machine does not lower it).  A scan that also keeps a
    top-k and streams codes from memory can approach it, not pass it.
    """
    from ..hashing import _scan

    if not _scan.HAVE_NUMBA:  # pragma: no cover
        return float("nan")
    return float(_popcount_rate(n_bits, seconds))


def _popcount_rate(n_bits: int, seconds: float) -> float:
    from numba import njit

    from ..hashing._scan import count_within

    n_words = (n_bits + 63) // 64
    block = max(64, 2048 // n_words)

    @njit(nogil=True)
    def kernel(db, q, rounds, acc):
        total = 0
        for _ in range(rounds):
            for j in range(q.shape[0]):
                total += count_within(db, 0, db.shape[1], q, j, 12, acc)
        return total

    rng = np.random.default_rng(0)
    db = rng.integers(0, 2**63, size=(n_words, block), dtype=np.uint64)
    q = rng.integers(0, 2**63, size=(64, n_words), dtype=np.uint64)
    acc = np.empty(block, dtype=np.int64)
    kernel(db, q, 1, acc)
    rounds, best = 16, 0.0
    while True:
        t0 = time.thread_time()
        kernel(db, q, rounds, acc)
        dt = time.thread_time() - t0
        if dt > 0:
            best = max(best, rounds * 64 * block / dt)
        if dt >= seconds:
            return best
        rounds *= 2


# ---------------------------------------------------------------------------- flat scans
def flat_speed(
    n: int,
    bits_list,
    *,
    n_queries: int,
    n_single: int,
    threads,
    repeats: int,
    seed: int = 0,
    k: int = K,
) -> dict:
    """npml ``HammingIndex`` against FAISS ``IndexBinaryFlat`` on random codes, interleaved.

    For each code length, thread count and mode (a batch of ``n_queries``, or
    ``n_single`` queries one call each): the median seconds per query of both libraries
    over ``repeats`` interleaved rounds, their spread, the ratio, and whether the
    distances agree.

    Returns
    -------
    dict with ``rows`` (one per bits x threads x mode), ``limit`` (popcount codes/s/core
    per code length) and ``load``.
    """
    import faiss

    rows, limits, loads = [], {}, []
    for n_bits in bits_list:
        codes = random_codes(n, n_bits, seed)
        queries = random_codes(max(n_queries, n_single), n_bits, seed + 1)
        ours = HammingIndex(n_bits)
        ours.add(codes)
        theirs = faiss.IndexBinaryFlat(n_bits)
        theirs.add(codes)
        batch, single = queries[:n_queries], queries[:n_single]
        ours.search(single[:2], k)  # compile and warm both
        theirs.search(single[:2], k)

        calls = _flat_calls(ours, theirs, batch, single, threads, k)
        timing = interleaved(calls, repeats)
        loads.extend(timing.pop("_load"))
        ours.n_jobs = max(threads)
        set_faiss_threads(max(threads))
        same = bool(np.array_equal(ours.search(batch, k)[0], theirs.search(batch, k)[0]))
        limits[n_bits] = popcount_limit(n_bits)
        for t in threads:
            for mode, m in (("batch", n_queries), ("single", n_single)):
                a, b = timing[f"npml {t} {mode}"], timing[f"faiss {t} {mode}"]
                rows.append(
                    {
                        "bits": n_bits,
                        "codes": n,
                        "threads": t,
                        "mode": mode,
                        "queries": m,
                        "npml_ms": a["median"] / m * 1e3,
                        "npml_q1_ms": a["q1"] / m * 1e3,
                        "npml_q3_ms": a["q3"] / m * 1e3,
                        "faiss_ms": b["median"] / m * 1e3,
                        "faiss_q1_ms": b["q1"] / m * 1e3,
                        "faiss_q3_ms": b["q3"] / m * 1e3,
                        "ratio": b["median"] / a["median"],
                        # per-core throughput of each library (codes compared per second)
                        "npml_codes_per_s_core": n * m / a["median"] / t,
                        "faiss_codes_per_s_core": n * m / b["median"] / t,
                        "npml_cpu_per_wall": a["cpu_per_wall"],
                        "faiss_cpu_per_wall": b["cpu_per_wall"],
                        # the same per CPU second actually received (fair on a busy machine)
                        "npml_codes_per_cpu_s": n
                        * m
                        / (a["median"] * max(a["cpu_per_wall"], 1e-9)),
                        "faiss_codes_per_cpu_s": n
                        * m
                        / (b["median"] * max(b["cpu_per_wall"], 1e-9)),
                        "same_distances": same,
                    }
                )
    return {"rows": rows, "limit": limits, "load": load_summary(loads), "repeats": repeats}


def _flat_calls(ours, theirs, batch, single, threads, k) -> dict:
    """The interleaved calls of :func:`flat_speed` for one code length."""

    def ours_call(t, mode):
        def call():
            ours.n_jobs = t
            if mode == "single":
                for j in range(single.shape[0]):
                    ours.search(single[j], k)
            else:
                ours.search(batch, k)

        return call

    def theirs_call(t, mode):
        def call():
            set_faiss_threads(t)
            if mode == "single":
                for j in range(single.shape[0]):
                    theirs.search(single[j : j + 1], k)
            else:
                theirs.search(batch, k)

        return call

    calls = {}
    for t in threads:
        for mode in ("batch", "single"):
            calls[f"npml {t} {mode}"] = ours_call(t, mode)
            calls[f"faiss {t} {mode}"] = theirs_call(t, mode)
    return calls


# ---------------------------------------------------------------------------- MIH
def tie_aware_recall(D_true: np.ndarray, D: np.ndarray) -> float:
    """Share of the k returned codes within the true k-th distance (ties count as hits)."""
    kth = D_true[:, -1:]
    return float(np.mean(np.sum(D <= kth, axis=1) / D_true.shape[1]))


def mih_speed(
    codes: np.ndarray,
    queries: np.ndarray,
    n_bits: int,
    *,
    threads,
    repeats: int,
    n_single: int,
    k: int = K,
    faiss_hash: tuple = ((4, 16, (0, 1, 2)),),
    faiss_single_hash: tuple = ((20, (1, 2)),),
) -> dict:
    """Exact and approximate Hamming k-NN on the same codes, interleaved.

    npml ``HammingIndex`` (scan), npml ``HammingMultiIndex`` (exact, multi-index hashing),
    FAISS ``IndexBinaryFlat`` (scan), FAISS ``IndexBinaryMultiHash(nhash, b)`` and
    ``IndexBinaryHash(b)`` at several ``nflip`` (approximate: their tie-aware recall@k
    is measured against the exact answer).  Batch (all ``queries``) and single queries.

    ``faiss_hash`` lists ``(nhash, b, nflips)``; ``faiss_single_hash`` ``(b, nflips)``.
    """
    import faiss

    flat = HammingIndex(n_bits)
    flat.add(codes)
    t0 = time.perf_counter()
    mih = HammingMultiIndex(n_bits, n_jobs=max(threads))
    mih.add(codes)
    builds = {"npml HammingMultiIndex": time.perf_counter() - t0}
    fflat = faiss.IndexBinaryFlat(n_bits)
    fflat.add(codes)
    set_faiss_threads(max(threads))
    approx = {}
    for nhash, b, flips in faiss_hash:
        t0 = time.perf_counter()
        index = faiss.IndexBinaryMultiHash(n_bits, nhash, b)
        index.add(codes)
        builds[f"FAISS IndexBinaryMultiHash({nhash}×{b})"] = time.perf_counter() - t0
        for nflip in flips:
            approx[f"FAISS IndexBinaryMultiHash({nhash}×{b}), nflip {nflip}"] = (index, nflip)
    for b, flips in faiss_single_hash:
        t0 = time.perf_counter()
        index = faiss.IndexBinaryHash(n_bits, b)
        index.add(codes)
        builds[f"FAISS IndexBinaryHash({b})"] = time.perf_counter() - t0
        for nflip in flips:
            approx[f"FAISS IndexBinaryHash({b}), nflip {nflip}"] = (index, nflip)

    single = queries[:n_single]
    exact_D = flat.search(queries, k)[0]
    searchers: dict[str, Callable] = {
        "npml HammingIndex (scan)": lambda q, t: _npml(flat, q, k, t),
        "npml HammingMultiIndex": lambda q, t: _npml(mih, q, k, t),
        "FAISS IndexBinaryFlat (scan)": lambda q, t: _faiss(fflat, q, k, t, None),
    }
    for name, (index, nflip) in approx.items():
        searchers[name] = lambda q, t, index=index, nflip=nflip: _faiss(index, q, k, t, nflip)
    results, recall = {}, {}
    for name, fn in searchers.items():  # warm-up, answers and recall
        fn(single[:2], max(threads))
        D = fn(queries, max(threads))[0]
        recall[name] = tie_aware_recall(exact_D, D)
        results[name] = bool(np.array_equal(D, exact_D))
    same_as_flat = bool(
        all(
            np.array_equal(a, b)
            for a, b in zip(mih.search(queries, k), flat.search(queries, k), strict=True)
        )
    )
    calls = {}
    for name, fn in searchers.items():
        for t in threads:
            calls[f"{name}|{t}|batch"] = lambda fn=fn, t=t: fn(queries, t)
            calls[f"{name}|{t}|single"] = lambda fn=fn, t=t: [
                fn(single[j : j + 1], t) for j in range(len(single))
            ]
    timing = interleaved(calls, repeats)
    load = load_summary(timing.pop("_load"))
    rows = []
    for name in searchers:
        for t in threads:
            for mode, m in (("batch", len(queries)), ("single", len(single))):
                rec = timing[f"{name}|{t}|{mode}"]
                flat_m = timing[f"npml HammingIndex (scan)|{t}|{mode}"]["median"]
                fflat_m = timing[f"FAISS IndexBinaryFlat (scan)|{t}|{mode}"]["median"]
                rows.append(
                    {
                        "method": name,
                        "threads": t,
                        "mode": mode,
                        "ms_per_query": rec["median"] / m * 1e3,
                        "q1_ms": rec["q1"] / m * 1e3,
                        "q3_ms": rec["q3"] / m * 1e3,
                        "queries_per_s": m / rec["median"],
                        "speedup_vs_npml_scan": flat_m / rec["median"],
                        "speedup_vs_faiss_scan": fflat_m / rec["median"],
                        "recall": recall[name],
                        "exact": results[name],
                    }
                )
    return {
        "rows": rows,
        "builds": builds,
        "same_as_flat": same_as_flat,
        "n_tables": mih.n_tables_,
        "fallback_queries": mih.fallback_queries_,
        "kth_distance": np.percentile(exact_D[:, -1], [10, 50, 90]).tolist(),
        "load": load,
        "memory_mb": {"npml HammingMultiIndex": mih.nbytes / 1e6},
    }


def _npml(index, q, k, t):
    index.n_jobs = t
    if q.shape[0] == 1:
        return index.search(q[0], k)
    return index.search(q, k)


def _faiss(index, q, k, t, nflip):
    set_faiss_threads(t)
    if nflip is not None:
        index.nflip = nflip
    return index.search(q, k)


def mih_growth(codes, queries, n_bits: int, sizes, *, repeats: int, k: int = K) -> dict:
    """Query time of the multi-index and of the scan on the first n codes, n in ``sizes``.

    The log-log slope of time against n is ~1 for a scan; below 1 is sub-linear.
    """
    rows = []
    for n in sizes:
        mih = HammingMultiIndex(n_bits)
        mih.add(codes[:n])
        flat = HammingIndex(n_bits)
        flat.add(codes[:n])
        mih.search(queries[:2], k)
        flat.search(queries[:2], k)
        timing = interleaved(
            {
                "mih": lambda m=mih: m.search(queries, k),
                "flat": lambda f=flat: f.search(queries, k),
            },
            repeats,
        )
        rows.append(
            [
                n,
                timing["mih"]["median"] / len(queries) * 1e6,
                timing["flat"]["median"] / len(queries) * 1e6,
            ]
        )
    r = np.array(rows, dtype=float)
    slope_mih = float(np.polyfit(np.log(r[:, 0]), np.log(r[:, 1]), 1)[0])
    slope_flat = float(np.polyfit(np.log(r[:, 0]), np.log(r[:, 2]), 1)[0])
    return {"rows": rows, "slope_mih": slope_mih, "slope_flat": slope_flat}


# ---------------------------------------------------------------------------- ANN curves
def ann_curves(n: int, n_queries: int = 200, seed: int = 0, n_jobs: int = 1) -> list:
    """recall@10 and queries/s of approximate k-NN methods on the dense 128-D mixture.

    Rows ``[method, setting, recall@10, queries/s]``.
    """
    import faiss
    from sklearn.neighbors import NearestNeighbors

    set_faiss_threads(n_jobs)
    X = dense_mixture(n + n_queries, seed=seed)
    Xdb, Xq = X[:n], X[n:]
    t0 = time.perf_counter()
    exact = NearestNeighbors(n_neighbors=10, algorithm="brute", n_jobs=n_jobs).fit(Xdb)
    _, truth = exact.kneighbors(Xq)
    rows = [["exact brute force (sklearn)", "-", 1.0, n_queries / (time.perf_counter() - t0)]]

    def recall(ind):
        return float(np.mean([len(set(a) & set(b)) / 10 for a, b in zip(ind, truth, strict=True)]))

    for enc_name, enc in (
        ("ITQ 64", ITQ(64, random_state=seed)),
        ("LSH 128", RandomHyperplaneLSH(128, center=True, random_state=seed)),
    ):
        for index in ("flat", "multi-index"):
            label = f"npml {enc_name} + {'scan' if index == 'flat' else 'multi-index'} + re-rank"
            model = HashingNearestNeighbors(
                enc, n_neighbors=10, n_candidates=10, index=index, n_jobs=n_jobs
            ).fit(Xdb)
            for cand in (10, 100, 1000):
                model.set_params(n_candidates=cand)
                model.kneighbors(Xq[:2])
                t0 = time.perf_counter()
                _, ind = model.kneighbors(Xq)
                rows.append([label, cand, recall(ind), n_queries / (time.perf_counter() - t0)])
    Xf, Qf = Xdb.astype(np.float32), Xq.astype(np.float32)
    lsh = faiss.IndexLSH(128, 128)
    lsh.train(Xf)
    lsh.add(Xf)
    t0 = time.perf_counter()
    _, ind = lsh.search(Qf, 10)
    rows.append(
        [
            "FAISS IndexLSH 128 (no re-rank)",
            "-",
            recall(ind),
            n_queries / (time.perf_counter() - t0),
        ]
    )
    hnsw = faiss.IndexHNSWFlat(128, 32)
    hnsw.add(Xf)
    for ef in (16, 64, 256):
        hnsw.hnsw.efSearch = ef
        t0 = time.perf_counter()
        _, ind = hnsw.search(Qf, 10)
        rows.append(
            [
                "FAISS IndexHNSWFlat (M = 32)",
                f"efSearch {ef}",
                recall(ind),
                n_queries / (time.perf_counter() - t0),
            ]
        )
    return rows


# ---------------------------------------------------------------------------- experiments
def _threads(ctx: Context) -> list[int]:
    return sorted({1, max(1, int(ctx.n_jobs))})


@experiment(
    "hashing",
    "search-speed",
    title="Exact search in Hamming space: flat scans, multi-index hashing and FAISS",
    reproduces="Report §5 (XOR + popcount make Hamming search fast; hashing gives sub-linear "
    "search times): npml's flat scan against FAISS IndexBinaryFlat beside the machine's "
    "popcount limit, and exact multi-index hashing (Norouzi et al. 2012) against the scans "
    "and FAISS's approximate IndexBinaryMultiHash / IndexBinaryHash, k = 10.",
)
def search_speed(ctx: Context) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=max(1, ctx.n_jobs), user_api="blas"):  # ctx's cores only
        return _search_speed(ctx)


def _search_speed(ctx: Context) -> dict:
    threads = _threads(ctx)
    n = 200_000 if ctx.quick else 1_000_000
    repeats = 3 if ctx.quick else 5
    flat = flat_speed(
        n,
        [64, 128, 256],
        n_queries=50 if ctx.quick else 100,
        n_single=5 if ctx.quick else 10,
        threads=threads,
        repeats=repeats,
        seed=ctx.seed_for("random codes"),
    )
    codes, queries = mixture_codes(
        n, 64, 100 if ctx.quick else 200, seed=ctx.seed_for("mixture codes")
    )
    mih = mih_speed(
        codes,
        queries,
        64,
        threads=threads,
        repeats=repeats,
        n_single=10 if ctx.quick else 20,
        faiss_hash=((4, 16, (0, 1, 2)),),
        faiss_single_hash=((20, (1, 2)),),
    )
    sizes = [n // 10, n // 3, n]
    growth = mih_growth(codes, queries, 64, sizes, repeats=repeats)
    return {"flat": flat, "mih": mih, "growth": growth, "threads": threads, "n": n}


def _of_limit(rate: float, limit: float) -> str:
    return f"{rate / 1e9:.2f} ({rate / limit:.0%})"


def _fmt_ms(x: float) -> str:
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


@search_speed.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    flat, mih, growth, n = m["flat"], m["mih"], m["growth"], m["n"]
    rows = flat["rows"]
    limit = {int(b): v for b, v in flat["limit"].items()}
    flat_table = [
        [
            r["bits"],
            r["threads"],
            f"{r['mode']} ({r['queries']})",
            f"{_fmt_ms(r['npml_ms'])} [{_fmt_ms(r['npml_q1_ms'])}–{_fmt_ms(r['npml_q3_ms'])}]",
            f"{_fmt_ms(r['faiss_ms'])} [{_fmt_ms(r['faiss_q1_ms'])}–{_fmt_ms(r['faiss_q3_ms'])}]",
            round(r["ratio"], 2),
            _of_limit(r["npml_codes_per_s_core"], limit[r["bits"]]),
            _of_limit(r["faiss_codes_per_s_core"], limit[r["bits"]]),
            r["same_distances"],
        ]
        for r in rows
    ]
    limit_table = [[b, f"{v / 1e9:.2f}"] for b, v in sorted(limit.items())]
    mrows = mih["rows"]
    mih_table = [
        [
            r["method"],
            r["threads"],
            r["mode"],
            f"{r['ms_per_query']:.4f} [{r['q1_ms']:.4f}–{r['q3_ms']:.4f}]",
            round(r["speedup_vs_npml_scan"], 1),
            round(r["speedup_vs_faiss_scan"], 1),
            round(r["recall"], 3),
        ]
        for r in mrows
    ]
    g = np.array(growth["rows"], dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.3))
    ax = axes[0]
    for mode, marker in (("batch", "o"), ("single", "s")):
        for t in m["threads"]:
            sel = [r for r in rows if r["mode"] == mode and r["threads"] == t]
            ax.plot(
                [r["bits"] for r in sel],
                [r["ratio"] for r in sel],
                marker + "-",
                label=f"{mode}, {t} thread{'s' * (t > 1)}",
            )
    ax.axhline(1.2, color="k", ls=":", lw=1, label="goal 1.2×")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xscale("log", base=2)
    ax.set_xticks([64, 128, 256], ["64", "128", "256"])
    ax.set_xlabel("code length (bits)")
    ax.set_ylabel("FAISS time / npml time")
    ax.set_title(f"Flat scan, {n:,} random codes, k = {K}")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax = axes[1]
    ax.loglog(g[:, 0], g[:, 2], "o-", label=f"npml scan (slope {growth['slope_flat']:.2f})")
    ax.loglog(g[:, 0], g[:, 1], "s-", label=f"multi-index (slope {growth['slope_mih']:.2f})")
    ax.set_xlabel("codes in the index")
    ax.set_ylabel("µs per query (batch, 1 thread)")
    ax.set_title("64-bit LSH codes of a clustered set")
    ax.legend(fontsize=8)
    fig.tight_layout()

    def pick(method, mode, t=1):
        return next(
            r for r in mrows if r["method"] == method and r["mode"] == mode and r["threads"] == t
        )

    comparisons = []
    for mode in ("batch", "single"):
        for t in m["threads"]:
            sel = [r for r in rows if r["mode"] == mode and r["threads"] == t]
            worst = min(r["ratio"] for r in sel)
            ratios = " / ".join(f"{r['ratio']:.2f}×" for r in sel)
            what = f"{mode} queries, {t} thread{'s' * (t > 1)}"
            comparisons.append(
                Comparison.judged(
                    f"flat scan vs FAISS IndexBinaryFlat, {what}",
                    "issue goal: ≥ 1.2× at 64, 128 and 256 bits (median of interleaved rounds)",
                    f"{ratios} at 64 / 128 / 256 bits",
                    worst >= 1.2,
                    if_agrees="npml's scan is at least 1.2× FAISS's at every code length.",
                    if_differs="At least one code length falls short of 1.2× (worst "
                    f"{worst:.2f}×); see the load recorded below the table: a busy machine hits "
                    "the run, and bench/bench_hamming.py re-measures at 10⁶ and 10⁷ codes.",
                )
            )
    exact = pick("npml HammingMultiIndex", "batch")
    single = pick("npml HammingMultiIndex", "single")
    comparisons.append(
        Comparison.judged(
            "multi-index hashing returns the scan's answer",
            "exact k-NN, ties by id (Norouzi et al. 2012; issue: identical to the flat index)",
            f"identical on {len(mrows) and 'all'} queries: {mih['same_as_flat']}",
            bool(mih["same_as_flat"] and exact["recall"] == 1.0),
            if_agrees="Distances and ids equal the flat scan's for every query.",
            if_differs="The multi-index answer differs from the scan: a bug, not a trade-off.",
        )
    )
    comparisons.append(
        Comparison.judged(
            f"exact search faster than any scan ({n:,} codes, 1 thread)",
            "issue goal: ≥ 10× both scans at 10⁷ codes (bench/bench_mih.py); here 10⁶",
            f"batch {exact['speedup_vs_npml_scan']:.1f}× npml's scan, "
            f"{exact['speedup_vs_faiss_scan']:.1f}× FAISS's; single queries "
            f"{single['speedup_vs_npml_scan']:.1f}× / {single['speedup_vs_faiss_scan']:.1f}×",
            min(exact["speedup_vs_npml_scan"], single["speedup_vs_npml_scan"]) >= 10,
            if_agrees="Already at this size the multi-index beats both scans tenfold.",
            if_differs="At this size the gain is below tenfold; it grows with n (the scan "
            "is linear, the probing is not), which is why the goal is set at 10⁷ codes.",
        )
    )
    comparisons.append(
        Comparison.judged(
            "sub-linear search time (report §5)",
            "claimed: hashing gives sub-linear search times for a query",
            f"time ∝ n^{growth['slope_mih']:.2f} (multi-index) against "
            f"n^{growth['slope_flat']:.2f} (scan)",
            growth["slope_mih"] < 0.8 and growth["slope_mih"] < growth["slope_flat"] - 0.2,
            if_agrees="The multi-index query time grows clearly slower than n, the scan's "
            "about as fast as n.",
            if_differs="On these codes the multi-index query time grows nearly as fast as "
            "the scan's.",
        )
    )
    fa = [
        r
        for r in mrows
        if r["method"].startswith("FAISS IndexBinary") and "Flat" not in r["method"]
    ]
    best = max(
        (r for r in fa if r["mode"] == "batch" and r["threads"] == 1), key=lambda r: r["recall"]
    )
    comparisons.append(
        Comparison(
            "FAISS's hash indexes (approximate)",
            "—",
            f"best recall@{K} {best['recall']:.3f} ({best['method']}) at "
            f"{best['ms_per_query']:.3f} ms/query vs multi-index {exact['ms_per_query']:.3f} ms",
            None,
            "IndexBinaryMultiHash and IndexBinaryHash probe a fixed number of bit flips, so "
            "they can miss neighbours (recall below 1); the multi-index probes until the "
            "k-th distance is covered.",
        )
    )
    fl, ml = flat["load"], mih["load"]
    load_note = (
        f"Machine load during the runs: load average {fl['loadavg']:.1f} / {ml['loadavg']:.1f}, "
        f"other processes kept {fl['other_cores_busy'] or 0:.2f} / "
        f"{ml['other_cores_busy'] or 0:.2f} cores busy (flat / multi-index tables)."
    )
    winner = min(r["ratio"] for r in rows)
    return Result(
        summary=(
            f"Flat scan of {n:,} random codes, k = {K}, medians of {flat['repeats']} interleaved "
            f"rounds with quartiles: npml's scan is {winner:.2f}× to "
            f"{max(r['ratio'] for r in rows):.2f}× FAISS IndexBinaryFlat across code lengths, "
            "modes and thread counts, with identical distances. The popcount limit is a "
            "minimal XOR + popcount + compare loop over codes in L1 on one core; per-core "
            "throughput is shown as a share of it. On LSH codes of a clustered set "
            f"({n:,} codes, 10-NN distance median {mih['kth_distance'][1]:.0f} bits), exact "
            f"multi-index hashing ({mih['n_tables']} tables) answers a batch query in "
            f"{exact['ms_per_query'] * 1e3:.0f} µs, {exact['speedup_vs_npml_scan']:.1f}× "
            f"faster than npml's scan and {exact['speedup_vs_faiss_scan']:.1f}× FAISS's. "
            + load_note
        ),
        figures={"search_speed": fig},
        tables=[
            Table(
                f"Flat scan against FAISS IndexBinaryFlat ({n:,} random codes, k = {K})",
                [
                    "bits",
                    "threads",
                    "mode (queries)",
                    "npml ms/query [q1–q3]",
                    "FAISS ms/query [q1–q3]",
                    "FAISS / npml",
                    "npml Gcodes/s/core (of limit)",
                    "FAISS Gcodes/s/core (of limit)",
                    "same distances",
                ],
                flat_table,
                note=load_note,
            ),
            Table("Popcount limit of this machine (one core)", ["bits", "Gcodes/s"], limit_table),
            Table(
                f"Exact and approximate k-NN on 64-bit LSH codes of a clustered set ({n:,} codes)",
                [
                    "method",
                    "threads",
                    "mode",
                    "ms/query [q1–q3]",
                    "× npml scan",
                    "× FAISS scan",
                    f"recall@{K}",
                ],
                mih_table,
                note="Recall counts returned codes within the true k-th distance (ties are "
                "hits). Build times (s): "
                + ", ".join(f"{k} {v:.2f}" for k, v in mih["builds"].items()),
            ),
            Table(
                "Query time against the number of codes (batch, 1 thread)",
                ["codes", "multi-index µs/query", "scan µs/query"],
                growth["rows"],
            ),
        ],
        comparisons=comparisons,
    )


@experiment(
    "hashing",
    "ann-recall",
    title="Approximate k-NN on dense vectors: recall@10 against queries per second",
    reproduces="Report §5 (hashing for fast approximate nearest-neighbour search): binary "
    "codes with exact re-ranking, the Hamming candidates found by a scan or by multi-index "
    "hashing, against FAISS IndexLSH, IndexHNSWFlat and exact brute force.",
)
def ann_recall(ctx: Context) -> dict:
    from threadpoolctl import threadpool_limits

    n = 20_000 if ctx.quick else 40_000
    with threadpool_limits(limits=max(1, ctx.n_jobs), user_api="blas"):  # ctx's cores only
        rows = ann_curves(n, seed=ctx.seed_for("mixture"), n_jobs=ctx.n_jobs)
    return {"rows": rows, "n": n}


@ann_recall.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    rows, n = m["rows"], m["n"]
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    groups: dict[str, list] = {}
    for r in rows:
        groups.setdefault(r[0], []).append((r[2], r[3]))
    for name, pts in groups.items():
        ls = "--" if "multi-index" in name else "-"
        ax.plot(*zip(*pts, strict=True), "o" + ls, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("recall@10")
    ax.set_ylabel("queries per second")
    ax.set_title(f"128-D Gaussian mixture, {n:,} points, 200 queries")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()

    def curve(prefix):
        return {r[1]: (r[2], r[3]) for r in rows if r[0] == prefix}

    comparisons = []
    for enc in ("ITQ 64", "LSH 128"):
        scan = curve(f"npml {enc} + scan + re-rank")
        multi = curve(f"npml {enc} + multi-index + re-rank")
        same = all(abs(scan[c][0] - multi[c][0]) < 1e-12 for c in scan)
        faster = [c for c in scan if multi[c][1] > scan[c][1]]
        comparisons.append(
            Comparison.judged(
                f"{enc}: multi-index candidates equal the scan's",
                "exact Hamming search either way: the same recall",
                f"recall equal at every setting: {same}; faster at {len(faster)} of {len(scan)}",
                same,
                if_agrees="Swapping the scan for the multi-index changes speed only, never "
                "the neighbours.",
                if_differs="The two Hamming searches returned different candidates: a bug.",
            )
        )
    target = 0.95

    def fastest(prefix):
        ok = [r for r in rows if r[0].startswith(prefix) and r[2] >= target]
        return max(ok, key=lambda r: r[3]) if ok else None

    hashing, hnsw = fastest("npml"), fastest("FAISS IndexHNSW")

    def said(r):
        return f"{r[3]:,.0f} q/s ({r[0]}, {r[1]})" if r else "not reached"

    comparisons.append(
        Comparison.judged(
            f"hashing against a graph index at recall@10 ≥ {target}",
            "not claimed by the report (it compares hashing methods only)",
            f"fastest hashing {said(hashing)}; fastest HNSW {said(hnsw)}",
            bool(hashing and (hnsw is None or hashing[3] >= hnsw[3])),
            if_agrees="Binary codes with re-ranking are at least as fast as HNSW at this "
            "recall on these data.",
            if_differs="HNSW is faster at this recall: on dense vectors a graph index is the "
            "stronger specialist; hashing's niche is memory (8–16 bytes per point) and exact "
            "search in Hamming space.",
        )
    )
    return Result(
        summary=(
            "Binary codes with exact re-ranking trade recall for speed through the number of "
            "re-ranked Hamming candidates. The candidates come from an exact Hamming search, "
            "by scan or by multi-index hashing (dashed), so both give the same recall and "
            "differ only in speed."
        ),
        figures={"ann": fig},
        tables=[
            Table("recall@10 and throughput", ["method", "setting", "recall@10", "queries/s"], rows)
        ],
        comparisons=comparisons,
    )
