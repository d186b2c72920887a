"""``HammingMultiIndex``: exact Hamming k-NN and range search by multi-index hashing.

Norouzi, Punjani & Fleet, "Fast search in Hamming space with multi-index hashing" (CVPR
2012).  Each b-bit code is cut into m disjoint substrings of about b/m bits, and substring
t of every code is indexed in hash table t (here a direct-address table: a CSR array of
buckets, one per possible substring value, each listing its rows in storage order).

Search rests on the pigeonhole principle.  If two codes differ in d bits, their m
substrings differ in d_0 + ... + d_{m-1} = d bits, so some substring differs in at most
floor(d / m) bits.  The query's substrings are probed at increasing radius r: round r
visits, table by table, every bucket whose value differs from the query's substring in
exactly r bits (``C(s, r)`` buckets for an s-bit substring).  After round r has reached
table t, every code within distance ``m * r + t`` of the query has been seen (a code not
seen yet has d_u >= r + 1 for the tables u <= t and d_u >= r for the others, so d >=
m * r + t + 1).  The k-NN search keeps a max-heap of the k best (distance, id) pairs of the
codes seen and stops as soon as the k-th distance is within that guaranteed radius, which
makes the result exactly the flat scan's, ties by id included.

A code can sit in several probed buckets.  Instead of a "seen" bitmap (n bits per query
and thread), a code found in table t at round r is kept only on its *first* encounter,
recognised from its substring distances: no table u < t with d_u <= r and no table u > t
with d_u < r.

Costs.  A query visits ``sum_r<=r* m * C(b/m, r)`` buckets and their codes, which is
sub-linear in n when the k-th neighbour is near (codes of real data, not random bits).
Where it is not (random codes, long codes, large radii), probing could cost more than a
scan, so each query carries a work budget of about one flat scan; a query that exceeds it
is answered by the flat scan instead (still exact).  With ``m = round(b / log2 n)`` (the
paper's choice, so that a table has about as many buckets as there are codes) the tables
take ``m * (n + 2**s)`` int32 entries (about 8 m bytes per code) on top of the codes.

Adding is incremental: new codes are appended to an un-indexed tail that every query
scans, and the tables are rebuilt (a counting sort per table, O(m n), tables in parallel)
once the tail passes 1/64 of the indexed codes, so the amortised cost of adding a code is
O(m).  ``remove_ids`` compacts the storage and rebuilds.
"""

from __future__ import annotations

import math
import struct
from numbers import Integral

import numpy as np

from . import _scan
from ._index import (
    _DEPRECATED,
    MAX_ID,
    BinaryIndexBase,
    allocate_ids,
    atomic_write,
    check_ids,
    check_k,
    check_radius,
    jobs_from_deprecated,
    read_checked,
    words_to_codes,
)
from ._scan import HAVE_NUMBA, MISSING_DISTANCE, NO_ID

if HAVE_NUMBA:
    from numba import njit

    from ._scan import (
        code_distance,
        count_within,
        fetch_add,
        heap_replace_top,
        heap_sort,
        popcount,
    )

__all__ = ["HammingMultiIndex"]

_MAGIC = b"NPMLMIH1"
_HEADER = struct.Struct("<8sIIIQ")  # magic, version, n_bits, n_tables (0 = auto), n_codes
_VERSION = 1
_MAX_SUBSTRING = 26  # bits per table at most: 2**26 buckets (256 MiB of int32 offsets)
_MIN_TAIL = 8192  # un-indexed codes a query scans before the tables are rebuilt
_TAIL_FRACTION = 64  # ... or 1/64 of the indexed codes, whichever is larger
# Work units of the per-query budget, in codes of a flat scan (a vectorised scan compares a
# code in ~0.25 ns; a bucket probe costs a cache miss on the offsets, a candidate one on
# its code): measured on this project's 2-core Xeon, see bench/bench_mih.py.
_PROBE_COST = 128
_CANDIDATE_COST = 24
_BUDGET_SCANS = 1.0  # probing may cost about one flat scan of the index ...
_BUDGET_FLOOR = 32768  # ... or of this many codes, whichever is more
_QUERIES_PER_TASK = 4


def auto_n_tables(n_bits: int, n_codes: int) -> int:
    """m = round(n_bits / log2 n) (Norouzi et al.), within [ceil(n_bits / 26), n_bits]."""
    m = round(n_bits / math.log2(max(n_codes, 16)))
    return int(min(n_bits, max(m, -(-n_bits // _MAX_SUBSTRING), 1)))


def substring_layout(n_bits: int, n_tables: int) -> tuple[np.ndarray, np.ndarray]:
    """(start bit, length) of each table's substring; lengths differ by at most one."""
    base, extra = divmod(n_bits, n_tables)
    lengths = np.array([base + (t < extra) for t in range(n_tables)], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return starts, lengths


if HAVE_NUMBA:

    @njit(inline="always")
    def _substring(code, start, length):
        """Bits [start, start + length) of a row of words, as an integer (length <= 32)."""
        w = start >> 6
        o = start & 63
        v = code[w] >> np.uint64(o)
        if o + length > 64:
            v |= code[w + 1] << np.uint64(64 - o)
        return np.int64(v & ((np.uint64(1) << np.uint64(length)) - np.uint64(1)))

    @njit(nogil=True, cache=True)
    def _build_worker(codes, n, starts, lengths, off_start, offsets, rows, tcodes, state):
        """Bucket the rows by the substring of table t (a stable counting sort), per task.

        ``rows[t]`` lists the rows bucket by bucket, ``tcodes[t]`` their codes word-major
        in the same order, so that a bucket is scanned as contiguous memory.
        """
        m = starts.shape[0]
        n_words = codes.shape[1]
        while True:
            t = fetch_add(state, 0, 1)
            if t >= m:
                break
            base = off_start[t]
            size = 1 << lengths[t]
            for v in range(size + 1):
                offsets[base + v] = 0
            for i in range(n):
                offsets[base + _substring(codes[i], starts[t], lengths[t]) + 1] += 1
            for v in range(size):
                offsets[base + v + 1] += offsets[base + v]
            pos = offsets[base : base + size].copy()
            for i in range(n):
                v = _substring(codes[i], starts[t], lengths[t])
                rows[t, pos[v]] = i
                for w in range(n_words):
                    tcodes[t, w, pos[v]] = codes[i, w]
                pos[v] += 1
            fetch_add(state, 1, 1)

    @njit(nogil=True)
    def _first_encounter(tc, p, q, masks, t, r):
        """True unless the code at p of table t was met in an earlier probe.

        Probes go round by round (r), table by table (t); a code met now has substring
        distance r in table t, and was met before iff some table u < t has d_u <= r or
        some table u > t has d_u < r.  (Not inlined: it runs only for heap entrants.)
        """
        for u in range(masks.shape[0]):
            if u == t:
                continue
            du = 0
            for w in range(tc.shape[0]):
                du += popcount((tc[w, p] ^ q[0, w]) & masks[u, w])
            if du < r or (u < t and du == r):
                return False
        return True

    @njit(inline="always")
    def _bucket_knn(tc, rows, ids, q, a, b, hd, hi, k, masks, t, r, acc):
        """Offer the codes at a..b of table t to the heap (vector pre-check per 256 codes)."""
        for g0 in range(a, b, 256):
            ng = min(b, g0 + 256) - g0
            if ng >= 32 and count_within(tc, g0, ng, q, 0, hd[0], acc) == 0:
                continue
            for p in range(g0, g0 + ng):
                d = code_distance(tc, p, q, 0)
                if d > hd[0]:
                    continue
                idx = ids[rows[p]]
                if d == hd[0] and idx >= hi[0]:
                    continue
                if _first_encounter(tc, p, q, masks, t, r):
                    heap_replace_top(hd, hi, k, d, idx)

    @njit(inline="always")
    def _bucket_range(tc, rows, ids, q, a, b, radius, masks, t, r, fill, out_d, out_i, c, acc):
        """Count (or write at c..) the first-met codes at a..b within ``radius``."""
        for g0 in range(a, b, 256):
            ng = min(b, g0 + 256) - g0
            if ng >= 32 and count_within(tc, g0, ng, q, 0, radius, acc) == 0:
                continue
            for p in range(g0, g0 + ng):
                d = code_distance(tc, p, q, 0)
                if d <= radius and _first_encounter(tc, p, q, masks, t, r):
                    if fill:
                        out_d[c] = d
                        out_i[c] = ids[rows[p]]
                    c += 1
        return c

    @njit(nogil=True)
    def _mih_query(
        codes, ids, n_idx, n, q, starts, lengths, masks, off_start, offsets, rows, tcodes,
        k, radius, mode, budget, hd, hi, out_d, out_i, c0, acc,
    ):  # fmt: skip
        """One query (``q`` of shape (1, n_words)): k-NN into the heap (mode 0), or range
        count (1) / fill (2).  Returns (finished within budget, range results so far).
        """
        m = starts.shape[0]
        c = c0
        work = 0
        # the un-indexed tail: every code is a candidate (never in a table: no duplicates)
        for i in range(n_idx, n):
            d = 0
            for w in range(codes.shape[1]):
                d += popcount(codes[i, w] ^ q[0, w])
            if mode == 0:
                if d < hd[0] or (d == hd[0] and ids[i] < hi[0]):
                    heap_replace_top(hd, hi, k, d, ids[i])
            elif d <= radius:
                if mode == 2:
                    out_d[c] = d
                    out_i[c] = ids[i]
                c += 1
        if n_idx == 0:
            return True, c
        max_len = 0
        for t in range(m):
            max_len = max(max_len, lengths[t])
        for r in range(max_len + 1):
            for t in range(m):
                # after the previous step, every code within m r + t - 1 has been met
                if (hd[0] if mode == 0 else radius) <= m * r + t - 1:
                    return True, c
                s = lengths[t]
                if r > s:
                    continue
                qs = _substring(q[0], starts[t], s)
                base = off_start[t]
                tc = tcodes[t]
                rt = rows[t]
                mask = (np.uint64(1) << np.uint64(r)) - np.uint64(1)
                limit = np.uint64(1) << np.uint64(s)
                while mask < limit:
                    v = qs ^ np.int64(mask)
                    a = offsets[base + v]
                    b = offsets[base + v + 1]
                    if b > a:
                        if mode == 0:
                            _bucket_knn(tc, rt, ids, q, a, b, hd, hi, k, masks, t, r, acc)
                        else:
                            c = _bucket_range(
                                tc, rt, ids, q, a, b, radius, masks, t, r, mode == 2,
                                out_d, out_i, c, acc,
                            )  # fmt: skip
                    work += _PROBE_COST + _CANDIDATE_COST * (b - a)
                    if work > budget:
                        return False, c
                    if r == 0:
                        break
                    # Gosper's hack: the next s-bit mask with r bits set
                    low = mask & (~mask + np.uint64(1))
                    ripple = mask + low
                    mask = (((ripple ^ mask) >> np.uint64(2)) // low) | ripple
        return True, c

    @njit(nogil=True, cache=True)
    def _knn_worker(
        codes, ids, n_idx, n, q, starts, lengths, masks, off_start, offsets, rows, tcodes,
        k, budget, D, I, ok, state,
    ):  # fmt: skip
        m_q = q.shape[0]
        n_tasks = (m_q + _QUERIES_PER_TASK - 1) // _QUERIES_PER_TASK
        hd = np.empty(k, dtype=np.int32)
        hi = np.empty(k, dtype=np.int64)
        dummy_d = np.empty(0, dtype=np.int32)
        dummy_i = np.empty(0, dtype=np.int64)
        acc = np.empty(256, dtype=np.int64)
        while True:
            task = fetch_add(state, 0, 1)
            if task >= n_tasks:
                break
            for j in range(task * _QUERIES_PER_TASK, min(m_q, (task + 1) * _QUERIES_PER_TASK)):
                hd[:] = MISSING_DISTANCE
                hi[:] = NO_ID
                done, _ = _mih_query(
                    codes, ids, n_idx, n, q[j : j + 1], starts, lengths, masks, off_start,
                    offsets, rows, tcodes, k, 0, 0, budget, hd, hi, dummy_d, dummy_i, 0, acc,
                )  # fmt: skip
                ok[j] = done
                if done:
                    heap_sort(hd, hi, k)
                    D[j] = hd
                    I[j] = hi
            fetch_add(state, 1, 1)

    @njit(nogil=True, cache=True)
    def _range_worker(
        codes, ids, n_idx, n, q, starts, lengths, masks, off_start, offsets, rows, tcodes,
        radius, budget, lims, counts, D, I, ok, state,
    ):  # fmt: skip
        """Count (``lims`` empty) or fill the range results of each query."""
        m_q = q.shape[0]
        n_tasks = (m_q + _QUERIES_PER_TASK - 1) // _QUERIES_PER_TASK
        hd = np.empty(1, dtype=np.int32)
        hi = np.empty(1, dtype=np.int64)
        acc = np.empty(256, dtype=np.int64)
        fill = lims.shape[0] > 0
        while True:
            task = fetch_add(state, 0, 1)
            if task >= n_tasks:
                break
            for j in range(task * _QUERIES_PER_TASK, min(m_q, (task + 1) * _QUERIES_PER_TASK)):
                if fill and not ok[j]:
                    continue
                done, c = _mih_query(
                    codes, ids, n_idx, n, q[j : j + 1], starts, lengths, masks, off_start,
                    offsets, rows, tcodes, 1, radius, 2 if fill else 1, budget, hd, hi, D, I,
                    lims[j] if fill else 0, acc,
                )  # fmt: skip
                if not fill:
                    ok[j] = done
                    counts[j] = c if done else 0
            fetch_add(state, 1, 1)


class HammingMultiIndex(BinaryIndexBase):
    """Exact Hamming search by multi-index hashing: the flat index's results, sub-linearly.

    Same contract as :class:`HammingIndex` (``add`` / ``search`` / ``range_search`` /
    ``remove_ids`` / ``reconstruct`` / ``save`` / ``load``, int64 ids, ties broken by the
    smaller id) and the same results, found by probing m substring hash tables at
    increasing radius instead of scanning every code (see the module docstring for the
    algorithm and its guarantee).  It is much faster than a scan when the neighbours are
    near -- codes of real data from LSH or ITQ, at 32-128 bits -- and falls back to the
    scan, query by query, where probing would cost more (random codes, long codes, large
    radii), so it is never much slower.

    Parameters
    ----------
    n_bits : int
        Code length (codes are ``ceil(n_bits / 8)`` bytes, the bit order of
        :func:`pack_bits`).
    n_tables : int or None, default=None
        Number m of substrings / hash tables; ``None`` chooses ``round(n_bits / log2 n)``
        whenever the tables are (re)built (Norouzi et al.'s rule), at least
        ``ceil(n_bits / 26)`` so that no table has more than 2**26 buckets.
    n_jobs : int or None, default=None
        Threads (scikit-learn's meaning: ``None`` = 1 unless inside
        ``joblib.parallel_config``, ``-1`` = all cores).  A batch of queries is split over
        threads; a single query runs on one.
    n_threads : int or None
        Deprecated alias of ``n_jobs``.

    Attributes
    ----------
    ntotal : int
    ids : ndarray of shape (ntotal,), int64
    n_tables_ : int
        Tables of the current build (0 before the first one).
    fallback_queries_ : int
        Queries of the last ``search`` / ``range_search`` answered by the flat scan because
        probing exceeded its budget.

    References
    ----------
    M. Norouzi, A. Punjani, D. J. Fleet. Fast search in Hamming space with multi-index
    hashing. CVPR 2012.

    Examples
    --------
    >>> import numpy as np
    >>> from npml.hashing import HammingMultiIndex, HammingIndex
    >>> rng = np.random.default_rng(0)
    >>> codes = rng.integers(0, 256, size=(5000, 8), dtype=np.uint8)
    >>> mih, flat = HammingMultiIndex(64), HammingIndex(64)
    >>> mih.add(codes); flat.add(codes)
    >>> all(np.array_equal(a, b) for a, b in zip(mih.search(codes[:5], 3), flat.search(codes[:5], 3)))
    True
    """  # noqa: E501

    def __init__(
        self,
        n_bits: int,
        n_tables: int | None = None,
        *,
        n_jobs: int | None = None,
        n_threads=_DEPRECATED,
    ):
        super().__init__(n_bits, n_jobs=n_jobs, n_threads=n_threads)
        if n_tables is not None and (
            isinstance(n_tables, bool)
            or not isinstance(n_tables, Integral)
            or not -(-self.n_bits // _MAX_SUBSTRING) <= n_tables <= self.n_bits
        ):
            raise ValueError(
                f"n_tables must be None or an integer in [{-(-self.n_bits // _MAX_SUBSTRING)}, "
                f"{self.n_bits}] (at most {_MAX_SUBSTRING} bits per table); got {n_tables!r}."
            )
        self.n_tables = None if n_tables is None else int(n_tables)
        # row-major codes (capacity, n_words): a candidate is one cache line
        self._codes = np.zeros((0, self.n_words), dtype=np.uint64)
        self._id_buf = np.zeros(0, dtype=np.int64)
        self._n = 0
        self._n_idx = 0  # rows 0.._n_idx are in the tables, the rest is the scanned tail
        self._next_id = 0
        self._increasing = True
        self.n_tables_ = 0
        self.fallback_queries_ = 0
        self._set_tables(0)

    # ------------------------------------------------------------------ state
    @property
    def ntotal(self) -> int:
        return self._n

    @property
    def ids(self) -> np.ndarray:
        """The stored ids, in storage order (a copy)."""
        return self._id_buf[: self._n].copy()

    @property
    def nbytes(self) -> int:
        """Bytes held by codes, ids and tables (capacity included)."""
        return int(
            self._codes.nbytes
            + self._id_buf.nbytes
            + self._offsets.nbytes
            + self._rows.nbytes
            + self._tcodes.nbytes
        )

    def _set_tables(self, m: int) -> None:
        self.n_tables_ = m
        if m == 0:
            self._starts = np.zeros(0, dtype=np.int64)
            self._lengths = np.zeros(0, dtype=np.int64)
            self._masks = np.zeros((0, self.n_words), dtype=np.uint64)
            self._off_start = np.zeros(0, dtype=np.int64)
            self._offsets = np.zeros(1, dtype=np.int32)
            self._rows = np.zeros((0, 0), dtype=np.int32)
            self._tcodes = np.zeros((0, self.n_words, 0), dtype=np.uint64)
            return
        self._starts, self._lengths = substring_layout(self.n_bits, m)
        bits = np.zeros((m, self.n_words * 64), dtype=np.uint8)
        for t in range(m):
            bits[t, self._starts[t] : self._starts[t] + self._lengths[t]] = 1
        self._masks = np.packbits(bits, axis=1, bitorder="little").view("<u8").astype(np.uint64)
        sizes = (1 << self._lengths) + 1
        self._off_start = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)

    def _rebuild(self) -> None:
        """Index every stored code (tables in parallel over threads)."""
        n = self._n
        m = self.n_tables or auto_n_tables(self.n_bits, n)
        self._set_tables(m)
        dtype = np.int32 if n < 2**31 - 1 else np.int64
        self._offsets = np.zeros(int(((1 << self._lengths) + 1).sum()), dtype=dtype)
        self._rows = np.zeros((m, n), dtype=dtype)
        self._tcodes = np.zeros((m, self.n_words, n), dtype=np.uint64)
        if n:
            if not HAVE_NUMBA:  # pragma: no cover - the index needs the compiled kernels
                raise ImportError("HammingMultiIndex needs numba (pip install 'npml[fast]').")
            args = (
                self._codes, n, self._starts, self._lengths, self._off_start,
                self._offsets, self._rows, self._tcodes,
            )  # fmt: skip
            _scan.run_tasks(_build_worker, args, m, self._threads())
        self._n_idx = n

    def _maybe_rebuild(self) -> None:
        tail = self._n - self._n_idx
        if tail > max(_MIN_TAIL, self._n_idx // _TAIL_FRACTION):
            self._rebuild()

    def _reserve(self, n: int) -> None:
        if n <= self._codes.shape[0]:
            return
        cap = max(n, int(self._codes.shape[0] * 1.5) + 1024)
        codes = np.zeros((cap, self.n_words), dtype=np.uint64)
        codes[: self._n] = self._codes[: self._n]
        ids = np.zeros(cap, dtype=np.int64)
        ids[: self._n] = self._id_buf[: self._n]
        self._codes, self._id_buf = codes, ids

    # ------------------------------------------------------------------ building
    def add(self, codes, ids=None) -> None:
        """Add codes (n, n_bytes) uint8 with int64 ids (default: continuing 0, 1, 2, ...).

        Incremental: appended to a scanned tail, indexed by a rebuild once the tail passes
        1/64 of the indexed codes (amortised O(n_tables) per code).  Ids must be unique and
        lie in [0, 2**63 - 2]; nothing is added if a check fails.
        """
        words = self._words(codes, "codes")
        n = words.shape[0]
        new_ids, later = allocate_ids(ids, n, self._next_id, self._id_buf[: self._n])
        if n == 0:
            return
        self._reserve(self._n + n)
        self._codes[self._n : self._n + n] = words
        self._id_buf[self._n : self._n + n] = new_ids
        self._n += n
        self._increasing = self._increasing and later
        self._next_id = max(self._next_id, int(new_ids.max()) + 1)
        self._maybe_rebuild()

    def remove_ids(self, ids) -> int:
        """Remove the codes with these ids (unknown ids are ignored); returns how many.

        The storage is compacted and the tables rebuilt (O(n_tables * ntotal)).
        """
        ids = check_ids(ids, "ids")
        keep = ~np.isin(self._id_buf[: self._n], ids)
        removed = int(self._n - keep.sum())
        if removed:
            self._codes = np.ascontiguousarray(self._codes[: self._n][keep])
            self._id_buf = np.ascontiguousarray(self._id_buf[: self._n][keep])
            self._n = int(self._id_buf.shape[0])
            self._n_idx = 0
            self._rebuild()
        return removed

    def reset(self) -> None:
        """Remove every code."""
        self._codes = np.zeros((0, self.n_words), dtype=np.uint64)
        self._id_buf = np.zeros(0, dtype=np.int64)
        self._n = self._n_idx = 0
        self._increasing = True
        self._set_tables(0)

    def reconstruct(self, ids) -> np.ndarray:
        """The stored codes (len(ids), n_bytes) of the given ids (ValueError if missing)."""
        ids = check_ids(ids, "ids")
        stored = self._id_buf[: self._n]
        order = np.argsort(stored, kind="stable")
        pos = np.searchsorted(stored[order], ids)
        if ids.size and (
            self._n == 0
            or np.any(pos >= self._n)
            or np.any(stored[order][np.minimum(pos, self._n - 1)] != ids)
        ):
            raise ValueError("some ids are not in the index.")
        return words_to_codes(self._codes[order[pos]], self.n_bits)

    # ------------------------------------------------------------------ search
    def _tables(self) -> tuple:
        return (
            self._starts, self._lengths, self._masks, self._off_start, self._offsets,
            self._rows, self._tcodes,
        )  # fmt: skip

    def _budget(self) -> int:
        """Work a query may spend probing before it is answered by the flat scan."""
        return int(min(2**62, max(self._n, _BUDGET_FLOOR) * _BUDGET_SCANS))

    def _flat_view(self) -> np.ndarray:
        """The codes word-major, as the flat scan reads them (a view, no copy)."""
        return self._codes.T

    def search(self, queries, k: int):
        """The k nearest stored codes of each query, exactly as :meth:`HammingIndex.search`.

        Parameters
        ----------
        queries : ndarray of shape (n_queries, n_bytes) or (n_bytes,), uint8
        k : int
            Clamped to ``ntotal``.

        Returns
        -------
        D : ndarray of shape (n_queries, min(k, ntotal)), int32
            Hamming distances, ascending; ties broken by the smaller id.
        I : ndarray of shape (n_queries, min(k, ntotal)), int64
        """
        q = self._words(queries, "queries")
        return self._search(q, check_k(k, self._n), self._threads())

    def _search(self, q: np.ndarray, k: int, n_threads: int):
        m = q.shape[0]
        D = np.empty((m, k), dtype=np.int32)
        I = np.empty((m, k), dtype=np.int64)
        self.fallback_queries_ = 0
        if m == 0 or k == 0:
            return D, I
        ok = np.zeros(m, dtype=np.bool_)
        args = (
            self._codes, self._id_buf, self._n_idx, self._n, q, *self._tables(), k,
            self._budget(), D, I, ok,
        )  # fmt: skip
        _scan.run_tasks(_knn_worker, args, -(-m // _QUERIES_PER_TASK), n_threads)
        late = np.flatnonzero(~ok)
        if late.size:  # probing would have cost more than a scan: scan for these queries
            self.fallback_queries_ = int(late.size)
            D[late], I[late] = _scan.topk_search(
                self._flat_view(), self._id_buf, self._n, np.ascontiguousarray(q[late]), k,
                n_threads, ids_increasing=self._increasing,
            )  # fmt: skip
        return D, I

    def range_search(self, queries, radius: int):
        """All stored codes within Hamming distance ``radius`` (inclusive) of each query.

        Returns
        -------
        lims : ndarray of shape (n_queries + 1,), int64
        D : ndarray, int32
        I : ndarray, int64
            Query j's results are ``D[lims[j]:lims[j + 1]]``, sorted by (distance, id),
            exactly as :meth:`HammingIndex.range_search`.
        """
        radius = check_radius(radius)
        q = self._words(queries, "queries")
        m = q.shape[0]
        n_threads = self._threads()
        self.fallback_queries_ = 0
        lims = np.zeros(m + 1, dtype=np.int64)
        if m == 0 or self._n == 0:
            return lims, np.empty(0, np.int32), np.empty(0, np.int64)
        ok = np.zeros(m, dtype=np.bool_)
        counts = np.zeros(m, dtype=np.int64)
        head = (self._codes, self._id_buf, self._n_idx, self._n, q, *self._tables())
        n_tasks = -(-m // _QUERIES_PER_TASK)
        empty_d, empty_i = np.empty(0, np.int32), np.empty(0, np.int64)
        count_args = (*head, radius, self._budget(), lims[:0], counts, empty_d, empty_i, ok)
        _scan.run_tasks(_range_worker, count_args, n_tasks, n_threads)
        late = np.flatnonzero(~ok)
        flat = None
        if late.size:
            self.fallback_queries_ = int(late.size)
            flat = _scan.range_search(
                self._flat_view(), self._id_buf, self._n, np.ascontiguousarray(q[late]),
                radius, n_threads, self.n_bits,
            )  # fmt: skip
            counts[late] = np.diff(flat[0])
        np.cumsum(counts, out=lims[1:])
        D = np.empty(lims[-1], dtype=np.int32)
        I = np.empty(lims[-1], dtype=np.int64)
        if flat is not None:  # sorted already; copied first so that every segment is valid
            for r, j in enumerate(late):
                a, b = flat[0][r], flat[0][r + 1]
                D[lims[j] : lims[j + 1]] = flat[1][a:b]
                I[lims[j] : lims[j + 1]] = flat[2][a:b]
        fill_args = (*head, radius, self._budget(), lims, counts, D, I, ok)
        _scan.run_tasks(_range_worker, fill_args, n_tasks, n_threads)
        _scan.sort_segments(lims, D, I, self.n_bits)
        return lims, D, I

    # ------------------------------------------------------------------ persistence
    def save(self, path) -> None:
        """Write the index to ``path`` (atomic: a temporary file, then a rename).

        Layout: header ``<8sIIIQ`` (magic ``NPMLMIH1``, format version, n_bits, n_tables
        with 0 for automatic, n_codes); the codes as ``n_codes * n_words`` little-endian
        uint64 (code-major); the ids as ``n_codes`` little-endian int64; the SHA-256 of
        everything before it.  The tables are rebuilt on load (O(n_tables * n_codes)).
        """
        atomic_write(
            path,
            [
                _HEADER.pack(_MAGIC, _VERSION, self.n_bits, self.n_tables or 0, self._n),
                self._codes[: self._n].astype("<u8"),
                self._id_buf[: self._n].astype("<i8"),
            ],
        )

    @classmethod
    def load(cls, path, *, n_jobs: int | None = None, n_threads=_DEPRECATED) -> HammingMultiIndex:
        """Read an index written by :meth:`save`; refuses a corrupt or truncated file."""
        raw = read_checked(path, _MAGIC, _HEADER, "HammingMultiIndex")
        _magic, version, n_bits, n_tables, n = _HEADER.unpack_from(raw)
        if version != _VERSION:
            raise ValueError(f"{path}: unsupported HammingMultiIndex format version {version}.")
        if n_bits <= 0 or n_tables > n_bits:
            raise ValueError(f"{path} is corrupt: n_bits = {n_bits}, n_tables = {n_tables}.")
        n_words = (n_bits + 63) // 64
        expected = _HEADER.size + n * n_words * 8 + n * 8 + 32
        if len(raw) != expected:
            raise ValueError(
                f"{path} is truncated or corrupt: {len(raw)} bytes, expected {expected} for "
                f"{n} codes of {n_bits} bits."
            )
        jobs = jobs_from_deprecated(n_jobs, n_threads, "HammingMultiIndex.load")
        index = cls(int(n_bits), n_tables or None, n_jobs=jobs)
        off = _HEADER.size
        words = np.frombuffer(raw, dtype="<u8", count=n * n_words, offset=off)
        ids = np.frombuffer(raw, dtype="<i8", count=n, offset=off + n * n_words * 8)
        if n and (ids.min() < 0 or ids.max() > MAX_ID or np.unique(ids).size != n):
            raise ValueError(f"{path} is corrupt: invalid or repeated ids.")
        index._codes = words.reshape(n, n_words).astype(np.uint64)
        index._id_buf = ids.astype(np.int64)
        index._n = int(n)
        index._next_id = int(ids.max()) + 1 if n else 0
        index._increasing = bool(np.all(np.diff(ids) > 0))
        index._rebuild()
        return index
