"""The flat Hamming scan: exact top-k and range search over word-major codes.

Codes are stored word-major as little-endian uint64, shape ``(n_words, n)``: word ``w`` of
every code is one contiguous row, so XOR + popcount over a block of codes is a stride-1 loop
that LLVM turns into AVX-512 ``vpopcntq`` (or AVX2) code.  The scan is organised so that the
vector loop is almost the only work:

* the database is cut into blocks of about 16 KiB; each block is read once per *tile* of
  queries, so memory traffic is ``n / tile`` codes per query, not ``n``;
* for a block and a query, a vector pass counts the codes whose distance could enter the
  query's top-k (``d < kth`` when ids increase along storage, which is the default,
  ``d <= kth`` otherwise); only where that count is non-zero are the block's distances
  written to a buffer (another vector pass) and checked 16 at a time against the current
  bound, the few survivors entering a max-heap of ``(distance, id)`` pairs; after the
  first few thousand codes almost every block is dismissed by the first pass;
* work is split into tasks (a tile of queries x a part of the database) that threads
  *claim* from an atomic counter.  A thread that the OS does not schedule (the machine is
  shared) simply claims nothing: the calling thread never waits for a helper that has not
  started, only for tasks that are already running.  This is what keeps the speed stable on
  a loaded machine, where a static split (numba's ``prange``, FAISS's OpenMP loops) waits
  at the end of every parallel region for its slowest, possibly descheduled, thread;
* per-part heaps are sorted and merged by (distance, id), so ties are broken by the smaller
  id whatever the split.

Without numba the same results come from a numpy implementation.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:
    from numba import njit, types
    from numba.core import cgutils
    from numba.extending import intrinsic

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

if HAVE_NUMBA:
    import numba

    _NUMBA_THREADS = int(numba.config.NUMBA_NUM_THREADS)
else:  # pragma: no cover
    _NUMBA_THREADS = 1 << 30

__all__ = [
    "HAVE_NUMBA",
    "MISSING_DISTANCE",
    "NO_ID",
    "range_search",
    "resolve_n_jobs",
    "run_tasks",
    "sort_segments",
    "topk_search",
]

#: Distance reported where fewer than k codes exist (FAISS reports INT32_MAX as well).
MISSING_DISTANCE = np.iinfo(np.int32).max
#: Internal "no id" sentinel of the heaps (never a valid id: the indexes refuse it).
NO_ID = np.iinfo(np.int64).max
_BLOCK_BYTES = 16384  # one block of every word stays in L1 across a tile of queries
_TASKS_PER_THREAD = 8  # enough tasks that a slowed thread can hand work to the others
_MIN_PART = 32768  # shortest database part of a task (heap warm-up stays negligible)
_HEAP_BUDGET = 1 << 22  # (queries x parts x k) heap entries per call (48 MiB)
# Word comparisons (queries x codes x words) below which a call runs on one thread: a
# helper's hand-off and the extra heap warm-ups of a split cost more than they save.
# Measured on the 2-core machine, quiet (bench_hamming, 10^6 codes): a single query over
# 1-4 M words took 0.44 / 0.73 / 1.48 ms on one thread and 0.70 / 0.90 / 1.51 ms on two.
_MIN_WORDS_PER_THREAD = 1 << 22


if HAVE_NUMBA:

    @intrinsic
    def popcount(typingctx, x):
        """Population count of a uint64, as int64 (LLVM ``ctpop``: vectorises)."""
        if not (isinstance(x, types.Integer) and x.bitwidth == 64 and not x.signed):
            return None

        def codegen(context, builder, signature, args):
            return builder.ctpop(args[0])

        return types.int64(types.uint64), codegen

    @intrinsic
    def fetch_add(typingctx, arr, index, value):
        """Atomically ``arr[index] += value``; returns the old value (int64 arrays)."""
        if not (isinstance(arr, types.Array) and arr.dtype == types.int64):
            return None
        sig = types.int64(arr, types.intp, types.int64)

        def codegen(context, builder, signature, args):
            aryty = signature.args[0]
            ary = context.make_array(aryty)(context, builder, args[0])
            ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]])
            return builder.atomic_rmw("add", ptr, args[2], "seq_cst")

        return sig, codegen

    @njit(inline="always")
    def _after(d1, i1, d2, i2):
        """(d1, i1) > (d2, i2) lexicographically."""
        return d1 > d2 or (d1 == d2 and i1 > i2)

    @njit(inline="always")
    def _sift_down(hd, hi, n, d, idx):
        """Put ``(d, idx)`` at the root of the max-heap ``(hd, hi)[:n]`` and sift it down."""
        pos = 0
        while True:
            c = 2 * pos + 1
            if c >= n:
                break
            if c + 1 < n and _after(hd[c + 1], hi[c + 1], hd[c], hi[c]):
                c += 1
            if not _after(hd[c], hi[c], d, idx):
                break
            hd[pos] = hd[c]
            hi[pos] = hi[c]
            pos = c
        hd[pos] = d
        hi[pos] = idx

    @njit(inline="always")
    def heap_replace_top(hd, hi, k, d, idx):
        """Replace the largest pair of the max-heap ``(hd, hi)[:k]`` by ``(d, idx)``."""
        _sift_down(hd, hi, k, d, idx)

    @njit(inline="always")
    def heap_sort(hd, hi, k):
        """Sort a max-heap in place into ascending (distance, id) order."""
        for end in range(k - 1, 0, -1):
            d, idx = hd[end], hi[end]
            hd[end], hi[end] = hd[0], hi[0]
            _sift_down(hd, hi, end, d, idx)

    @njit(inline="always")
    def code_distance(db, i, q, j):
        d = 0
        for w in range(db.shape[0]):
            d += popcount(db[w, i] ^ q[j, w])
        return d

    @njit(inline="always")
    def count_within(db, b0, nb, q, j, thr, acc):
        """How many of codes b0..b0+nb are within distance ``thr`` of query j (vector loop)."""
        n_words = db.shape[0]
        cnt = 0
        if n_words == 1:
            a = db[0, b0 : b0 + nb]
            qa = q[j, 0]
            for i in range(nb):
                cnt += popcount(a[i] ^ qa) <= thr
        elif n_words == 2:
            a, b = db[0, b0 : b0 + nb], db[1, b0 : b0 + nb]
            qa, qb = q[j, 0], q[j, 1]
            for i in range(nb):
                cnt += popcount(a[i] ^ qa) + popcount(b[i] ^ qb) <= thr
        elif n_words == 3:
            a, b, c = db[0, b0 : b0 + nb], db[1, b0 : b0 + nb], db[2, b0 : b0 + nb]
            qa, qb, qc = q[j, 0], q[j, 1], q[j, 2]
            for i in range(nb):
                cnt += popcount(a[i] ^ qa) + popcount(b[i] ^ qb) + popcount(c[i] ^ qc) <= thr
        elif n_words == 4:
            a, b = db[0, b0 : b0 + nb], db[1, b0 : b0 + nb]
            c, e = db[2, b0 : b0 + nb], db[3, b0 : b0 + nb]
            qa, qb, qc, qe = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
            for i in range(nb):
                cnt += (
                    popcount(a[i] ^ qa)
                    + popcount(b[i] ^ qb)
                    + popcount(c[i] ^ qc)
                    + popcount(e[i] ^ qe)
                    <= thr
                )
        else:  # longer codes: accumulate word by word (each pass is a vector loop)
            for i in range(nb):
                acc[i] = 0
            for w in range(n_words):
                a = db[w, b0 : b0 + nb]
                qa = q[j, w]
                for i in range(nb):
                    acc[i] += popcount(a[i] ^ qa)
            for i in range(nb):
                cnt += acc[i] <= thr
        return cnt

    @njit(inline="always")
    def _distances_into(db, b0, nb, q, j, out):
        """out[:nb] = distances of codes b0..b0+nb to query j (vector loops)."""
        n_words = db.shape[0]
        a = db[0, b0 : b0 + nb]
        qa = q[j, 0]
        for i in range(nb):
            out[i] = popcount(a[i] ^ qa)
        for w in range(1, n_words):
            a = db[w, b0 : b0 + nb]
            qa = q[j, w]
            for i in range(nb):
                out[i] += popcount(a[i] ^ qa)

    @njit(inline="always")
    def _scan_block(db, ids, b0, nb, q, j, hd, hi, k, strict, acc):
        """Offer codes b0..b0+nb to query j's heap."""
        if count_within(db, b0, nb, q, j, hd[0] - strict, acc) == 0:
            return
        # distances of the block into acc, then 16 at a time against the current bound
        _distances_into(db, b0, nb, q, j, acc)
        full = nb - nb % 16
        for s0 in range(0, full, 16):
            thr = hd[0] - strict
            c = 0
            for u in range(16):
                c += acc[s0 + u] <= thr
            if c == 0:
                continue
            for i in range(s0, s0 + 16):
                d = acc[i]
                if d < hd[0] or (d == hd[0] and ids[b0 + i] < hi[0]):
                    heap_replace_top(hd, hi, k, d, ids[b0 + i])
        for i in range(full, nb):
            d = acc[i]
            if d < hd[0] or (d == hd[0] and ids[b0 + i] < hi[0]):
                heap_replace_top(hd, hi, k, d, ids[b0 + i])

    @njit(nogil=True, cache=True)
    def _topk_worker(db, ids, n, q, k, tile, n_parts, part_len, strict, out_d, out_i, state):
        """Claim (query tile, database part) tasks until none is left.

        ``out_d[j, p]`` / ``out_i[j, p]`` receive query j's k best pairs of part p, sorted.
        ``state[0]`` is the next task to claim, ``state[1]`` the number finished.  Only the
        first ``n`` columns of ``db`` (a buffer with spare capacity) hold codes.
        """
        n_words = db.shape[0]
        m = q.shape[0]
        n_tiles = (m + tile - 1) // tile
        n_tasks = n_tiles * n_parts
        block = max(64, (_BLOCK_BYTES // (8 * n_words)) // 64 * 64)
        acc = np.empty(block, dtype=np.int64)
        while True:
            t = fetch_add(state, 0, 1)
            if t >= n_tasks:
                break
            ti = t // n_parts
            p = t - ti * n_parts
            q0 = ti * tile
            q1 = min(m, q0 + tile)
            lo = p * part_len
            hi = min(n, lo + part_len)
            for j in range(q0, q1):
                for s in range(k):
                    out_d[j, p, s] = MISSING_DISTANCE
                    out_i[j, p, s] = NO_ID
            for b0 in range(lo, hi, block):
                nb = min(hi, b0 + block) - b0
                for j in range(q0, q1):
                    _scan_block(db, ids, b0, nb, q, j, out_d[j, p], out_i[j, p], k, strict, acc)
            for j in range(q0, q1):
                heap_sort(out_d[j, p], out_i[j, p], k)
            fetch_add(state, 1, 1)

    @njit(nogil=True, cache=True)
    def _merge_parts(part_d, part_i, k, D, I):
        """Merge each query's sorted per-part lists into its k best (distance, id) pairs."""
        m, n_parts, _ = part_d.shape
        pos = np.zeros(n_parts, dtype=np.int64)
        for j in range(m):
            pos[:] = 0
            for s in range(k):
                best = -1
                bd = MISSING_DISTANCE
                bi = NO_ID
                for p in range(n_parts):
                    c = pos[p]
                    if c < k:
                        d = part_d[j, p, c]
                        idx = part_i[j, p, c]
                        if d < bd or (d == bd and idx < bi):
                            best, bd, bi = p, d, idx
                if best < 0 or bi == NO_ID:
                    D[j, s] = MISSING_DISTANCE
                    I[j, s] = -1
                else:
                    D[j, s] = bd
                    I[j, s] = bi
                    pos[best] += 1

    @njit(nogil=True, cache=True)
    def _range_worker(db, ids, n, q, radius, tile, n_parts, part_len, counts, lims, D, I, state):
        """Count (``lims`` empty) or fill (``lims`` given) the matches of each task."""
        n_words = db.shape[0]
        m = q.shape[0]
        n_tiles = (m + tile - 1) // tile
        n_tasks = n_tiles * n_parts
        block = max(64, (_BLOCK_BYTES // (8 * n_words)) // 64 * 64)
        acc = np.empty(block, dtype=np.int64)
        fill = lims.shape[0] > 0
        while True:
            t = fetch_add(state, 0, 1)
            if t >= n_tasks:
                break
            ti = t // n_parts
            p = t - ti * n_parts
            q0 = ti * tile
            q1 = min(m, q0 + tile)
            lo = p * part_len
            hi = min(n, lo + part_len)
            for j in range(q0, q1):
                c = lims[j * n_parts + p] if fill else 0
                for b0 in range(lo, hi, block):
                    nb = min(hi, b0 + block) - b0
                    hits = count_within(db, b0, nb, q, j, radius, acc)
                    if not fill or hits == 0:
                        c += hits
                        continue
                    for i in range(b0, b0 + nb):
                        d = code_distance(db, i, q, j)
                        if d <= radius:
                            D[c] = d
                            I[c] = ids[i]
                            c += 1
                if not fill:
                    counts[j * n_parts + p] = c
            fetch_add(state, 1, 1)

    @njit(nogil=True, cache=True)
    def sort_segments(lims, D, I, n_bits):
        """Sort each query's segment by (distance, id): counting sort on the distance."""
        m = lims.shape[0] - 1
        count = np.zeros(n_bits + 2, dtype=np.int64)
        for j in range(m):
            a, b = lims[j], lims[j + 1]
            if b - a < 2:
                continue
            count[:] = 0
            for c in range(a, b):
                count[D[c] + 1] += 1
            for v in range(1, n_bits + 2):
                count[v] += count[v - 1]
            sd = np.empty(b - a, dtype=D.dtype)
            si = np.empty(b - a, dtype=I.dtype)
            for c in range(a, b):
                s = count[D[c]]
                count[D[c]] += 1
                sd[s] = D[c]
                si[s] = I[c]
            s0 = 0
            while s0 < b - a:  # runs of equal distance: by id
                s1 = s0 + 1
                ordered = True
                while s1 < b - a and sd[s1] == sd[s0]:
                    if si[s1] < si[s1 - 1]:
                        ordered = False
                    s1 += 1
                if not ordered:
                    si[s0:s1] = np.sort(si[s0:s1])
                s0 = s1
            D[a:b] = sd
            I[a:b] = si


# ---------------------------------------------------------------------------- threads
_POOL: ThreadPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_PID = 0
_POOL_LOCK = threading.Lock()


def _pool(n_helpers: int) -> ThreadPoolExecutor:
    """The persistent helper threads (re-created after a fork, grown on demand)."""
    global _POOL, _POOL_SIZE, _POOL_PID
    with _POOL_LOCK:
        if _POOL is None or _POOL_SIZE < n_helpers or _POOL_PID != os.getpid():
            old = _POOL if _POOL_PID == os.getpid() else None
            _POOL = ThreadPoolExecutor(max_workers=n_helpers, thread_name_prefix="npml-scan")
            _POOL_SIZE, _POOL_PID = n_helpers, os.getpid()
            if old is not None:
                old.shutdown(wait=False)
        return _POOL


_OPENMP_GETTERS: list = []
_OPENMP_KEY = -1


def _openmp_limit() -> int | None:
    """The smallest thread count that threadpoolctl sees on an OpenMP runtime, or None.

    :func:`npml.utils.effective_n_jobs` asks threadpoolctl the same question, but builds a
    new controller (a scan of every loaded library, ~5 ms) on each call, as long as a whole
    single-query search.  Here the runtimes' ``omp_get_max_threads`` are looked up once and
    again only when new modules were imported (which is how new OpenMP runtimes get
    loaded); a ``threadpool_limits`` is then read live from them.
    """
    global _OPENMP_GETTERS, _OPENMP_KEY
    key = len(sys.modules)
    if key != _OPENMP_KEY:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
            return None
        getters = []
        for c in ThreadpoolController().lib_controllers:
            fn = getattr(getattr(c, "dynlib", None), "omp_get_max_threads", None)
            if c.user_api == "openmp" and fn is not None:
                getters.append(fn)
        _OPENMP_GETTERS, _OPENMP_KEY = getters, key
    return min((int(fn()) for fn in _OPENMP_GETTERS), default=None)


_JOBS_CACHE: dict = {}


def _joblib_n_jobs(n_jobs) -> int:
    """``joblib.effective_n_jobs(n_jobs)``, cached per active ``parallel_config``.

    joblib keeps the active configuration in a thread-local dict that ``parallel_config``
    replaces on entry and restores on exit, so its identity is a cheap key (joblib's own
    call costs ~10 us, ~160 us for negative n_jobs, as much as a small search).  The
    cache holds the dict itself, so its id cannot be reused while cached.
    """
    import joblib

    try:
        cfg = joblib.parallel._backend.__dict__.get("config")
    except AttributeError:  # pragma: no cover - a joblib without the thread-local
        return int(joblib.effective_n_jobs(n_jobs))
    hit = _JOBS_CACHE.get(n_jobs)
    if hit is not None and hit[0] is cfg:
        return hit[1]
    n = int(joblib.effective_n_jobs(n_jobs))
    if len(_JOBS_CACHE) > 64:
        _JOBS_CACHE.clear()
    _JOBS_CACHE[n_jobs] = (cfg, n)
    return n


def resolve_n_jobs(n_jobs: int | None) -> int:
    """Threads for ``n_jobs``: :func:`npml.utils.effective_n_jobs`'s answer, cheaply.

    scikit-learn's meaning (None = 1 unless inside ``joblib.parallel_config(n_jobs=...)``,
    -1 = all cores), capped by the cores this process may use, by numba's thread limit and
    by a ``threadpoolctl.threadpool_limits`` on OpenMP.  ``n_jobs`` must already be
    validated (the indexes do it once, at construction).
    """
    if n_jobs == 1:
        return 1
    n = _joblib_n_jobs(n_jobs)
    if n <= 1:
        return 1
    limit = _openmp_limit()
    if limit is not None:
        n = min(n, limit)
    n = min(n, _cpu_count(), _NUMBA_THREADS)
    return max(1, n)


@functools.lru_cache(maxsize=1)
def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_tasks(worker, args: tuple, n_tasks: int, n_threads: int) -> None:
    """Run ``worker(*args, state)`` on up to ``n_threads`` threads until ``n_tasks`` are done.

    ``worker`` is a compiled ``nogil`` function that claims task numbers from ``state[0]``
    and counts finished ones in ``state[1]``.  The calling thread works too; helpers that
    start late find nothing to claim, so the call returns once every task is finished,
    without waiting for threads the OS has not scheduled yet.
    """
    state = np.zeros(2, dtype=np.int64)
    helpers = min(n_threads, n_tasks) - 1
    if helpers > 0:
        pool = _pool(helpers)
        for _ in range(helpers):
            pool.submit(worker, *args, state)
    worker(*args, state)
    # Every task is claimed; wait only for those still running on a helper.
    spins = 0
    while state[1] < n_tasks:
        spins += 1
        time.sleep(0 if spins < 1000 else 1e-5)


# ---------------------------------------------------------------------------- numpy path
def _numpy_distances(db: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(m, n) distances; ``db`` is word-major (n_words, n)."""
    return np.bitwise_count(db.T[None, :, :] ^ q[:, None, :]).sum(axis=2, dtype=np.int64)


def threads_for(m: int, n: int, n_words: int, n_threads: int) -> int:
    """Threads worth using for ``m`` queries over ``n`` codes of ``n_words`` words."""
    return max(1, min(n_threads, (m * n * n_words) // max(1, _MIN_WORDS_PER_THREAD)))


def _plan(m: int, n: int, k: int, n_threads: int) -> tuple[int, int, int]:
    """(query tile, database parts, part length) of a scan."""
    tile = 64 if m >= 64 else max(1, m)
    n_tiles = -(-m // tile)
    n_parts = 1
    if n_threads > 1:
        want = -(-(_TASKS_PER_THREAD * n_threads) // n_tiles)
        n_parts = max(1, min(want, n // _MIN_PART, _HEAP_BUDGET // max(1, m * k)))
    part_len = max(1, -(-n // n_parts))
    return tile, n_parts, part_len


def topk_search(db, ids, n: int, q, k: int, n_threads: int, *, ids_increasing: bool = False):
    """k nearest codes of each query by Hamming distance, ties by smaller id.

    Parameters
    ----------
    db : ndarray of shape (n_words, capacity), uint64
        Word-major codes: ``db[w, i]`` is word w of code i.
    ids : ndarray of shape (capacity,), int64
    n : int
        Number of codes (the first ``n`` columns of ``db``).
    q : ndarray of shape (m, n_words), uint64
    k : int
        1 <= k <= n (the caller clamps it).
    n_threads : int
    ids_increasing : bool, default=False
        ``ids`` is strictly increasing: a later code never wins a tie, so the vector pass
        can use a strict bound.

    Returns
    -------
    D : ndarray of shape (m, k), int32
    I : ndarray of shape (m, k), int64
    """
    m = q.shape[0]
    D = np.empty((m, k), dtype=np.int32)
    I = np.empty((m, k), dtype=np.int64)
    if m == 0 or k == 0:
        return D, I
    if HAVE_NUMBA and _USE_COMPILED:
        n_threads = threads_for(m, n, db.shape[0], n_threads)
        tile, n_parts, part_len = _plan(m, n, k, n_threads)
        if n_parts == 1:  # the tasks write the result directly (k <= n: no empty slot)
            part_d, part_i = D.reshape(m, 1, k), I.reshape(m, 1, k)
        else:
            part_d = np.empty((m, n_parts, k), dtype=np.int32)
            part_i = np.empty((m, n_parts, k), dtype=np.int64)
        n_tasks = -(-m // tile) * n_parts
        args = (db, ids, n, q, k, tile, n_parts, part_len, int(ids_increasing), part_d, part_i)
        run_tasks(_topk_worker, args, n_tasks, n_threads)
        if n_parts > 1:
            _merge_parts(part_d, part_i, k, D, I)
        return D, I
    for j0 in range(0, m, 64):  # numpy path: lexicographic (distance, id) selection
        dist = _numpy_distances(db[:, :n], q[j0 : j0 + 64])
        for r, row in enumerate(dist):
            order = np.lexsort((ids[:n], row))[:k]
            D[j0 + r] = row[order]
            I[j0 + r] = ids[order]
    return D, I


def range_search(db, ids, n: int, q, radius: int, n_threads: int, n_bits: int):
    """All codes within Hamming distance ``radius`` of each query.

    Returns
    -------
    lims : ndarray of shape (m + 1,), int64
        Results of query j are ``D[lims[j]:lims[j+1]]``, ``I[lims[j]:lims[j+1]]``, sorted by
        (distance, id).
    D : ndarray of shape (lims[-1],), int32
    I : ndarray of shape (lims[-1],), int64
    """
    m = q.shape[0]
    lims = np.zeros(m + 1, dtype=np.int64)
    if HAVE_NUMBA and _USE_COMPILED and m and n:
        n_threads = threads_for(m, n, db.shape[0], n_threads)
        tile, n_parts, part_len = _plan(m, n, 1, n_threads)
        n_tasks = -(-m // tile) * n_parts
        counts = np.zeros(m * n_parts, dtype=np.int64)
        empty = np.zeros(0, dtype=np.int64)
        D = np.empty(0, dtype=np.int32)
        I = np.empty(0, dtype=np.int64)
        head = (db, ids, n, q, radius, tile, n_parts, part_len)
        run_tasks(_range_worker, (*head, counts, empty, D, I), n_tasks, n_threads)
        starts = np.zeros(m * n_parts + 1, dtype=np.int64)
        np.cumsum(counts, out=starts[1:])
        lims[:] = starts[::n_parts]
        D = np.empty(starts[-1], dtype=np.int32)
        I = np.empty(starts[-1], dtype=np.int64)
        run_tasks(_range_worker, (*head, counts, starts, D, I), n_tasks, n_threads)
        sort_segments(lims, D, I, n_bits)
        return lims, D, I
    Ds, Is = [], []
    for j in range(m):
        dist = _numpy_distances(db[:, :n], q[j : j + 1])[0]
        hit = np.flatnonzero(dist <= radius)
        order = np.lexsort((ids[hit], dist[hit]))
        Ds.append(dist[hit][order].astype(np.int32))
        Is.append(ids[hit][order])
        lims[j + 1] = lims[j] + hit.size
    D = np.concatenate(Ds) if Ds else np.empty(0, np.int32)
    I = np.concatenate(Is) if Is else np.empty(0, np.int64)
    return lims, D, I


#: Tests switch this off to compare the compiled kernels with the numpy path.
_USE_COMPILED = True
