"""Compiled Hamming-distance kernels: fused XOR + popcount + top-k, and range search.

Codes are stored word-major as little-endian uint64, shape (n_words, n).  Top-k keeps, per query
and per database part, a sorted array of the k best ``(distance, id)`` pairs; a code enters
only if it beats the current k-th pair lexicographically, so ties are broken by the smaller
id in a single pass and no distance buffer is ever written.  Queries are processed in tiles
over cache-sized blocks of the database (each block is read once per tile, not once per
query), and the work is split over (query tile, database part) tasks so that a single query
uses every core too.  Without numba the same results come from a numpy implementation.
"""

from __future__ import annotations

import numpy as np

try:
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "MISSING_DISTANCE", "range_search", "topk_search"]

#: Distance reported where fewer than k codes exist (FAISS reports INT32_MAX as well).
MISSING_DISTANCE = np.iinfo(np.int32).max
_NO_ID = np.iinfo(np.int64).max
_TILE = 8  # queries per tile
_BLOCK = 2048  # database codes per block (16 KiB per word): stays in L1/L2 across a tile


if HAVE_NUMBA:

    @njit(inline="always")
    def _popcount(x):
        x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
        x = (x & np.uint64(0x3333333333333333)) + (
            (x >> np.uint64(2)) & np.uint64(0x3333333333333333)
        )
        x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
        return np.int64((x * np.uint64(0x0101010101010101)) >> np.uint64(56))

    @njit(inline="always")
    def _distance(db, i, q, j, n_words):
        d = 0
        for w in range(n_words):
            d += _popcount(db[w, i] ^ q[j, w])
        return d

    @njit(inline="always")
    def _block_distances(db, q, j, b0, nb, dist):
        """dist[:nb] = distances of codes b0..b0+nb to query j, four words per fused pass."""
        n_words = db.shape[0]
        for i in range(nb):
            dist[i] = 0
        w = 0
        while w < n_words:
            r = n_words - w
            if r >= 4:
                a, b, c, e = db[w], db[w + 1], db[w + 2], db[w + 3]
                qa, qb, qc, qe = q[j, w], q[j, w + 1], q[j, w + 2], q[j, w + 3]
                for i in range(nb):
                    dist[i] += (
                        _popcount(a[b0 + i] ^ qa)
                        + _popcount(b[b0 + i] ^ qb)
                        + _popcount(c[b0 + i] ^ qc)
                        + _popcount(e[b0 + i] ^ qe)
                    )
                w += 4
            elif r == 3:
                a, b, c = db[w], db[w + 1], db[w + 2]
                qa, qb, qc = q[j, w], q[j, w + 1], q[j, w + 2]
                for i in range(nb):
                    dist[i] += (
                        _popcount(a[b0 + i] ^ qa)
                        + _popcount(b[b0 + i] ^ qb)
                        + _popcount(c[b0 + i] ^ qc)
                    )
                w += 3
            elif r == 2:
                a, b = db[w], db[w + 1]
                qa, qb = q[j, w], q[j, w + 1]
                for i in range(nb):
                    dist[i] += _popcount(a[b0 + i] ^ qa) + _popcount(b[b0 + i] ^ qb)
                w += 2
            else:
                a = db[w]
                qa = q[j, w]
                for i in range(nb):
                    dist[i] += _popcount(a[b0 + i] ^ qa)
                w += 1

    @njit(parallel=True, cache=True)
    def _topk_parts(db, ids, q, k, n_parts, out_d, out_i):
        # db is word-major, shape (n_words, n): for each block of codes and each query the
        # distances are first accumulated word by word into a small buffer (contiguous,
        # vectorised popcount), then scanned against the current k-th best pair.
        n_words, n = db.shape
        m = q.shape[0]
        n_tiles = (m + _TILE - 1) // _TILE
        chunk = (n + n_parts - 1) // n_parts
        for task in prange(n_tiles * n_parts):
            t = task // n_parts
            p = task - t * n_parts
            q0 = t * _TILE
            q1 = min(m, q0 + _TILE)
            lo = p * chunk
            hi = min(n, lo + chunk)
            dist = np.empty(_BLOCK, dtype=np.int64)
            for j in range(q0, q1):
                for s in range(k):
                    out_d[j, p, s] = MISSING_DISTANCE
                    out_i[j, p, s] = _NO_ID
            # keep one block of every word (8 * n_words * block bytes) within ~32 KiB of L1
            block = max(256, min(_BLOCK, 4096 // n_words))
            for b0 in range(lo, hi, block):
                nb = min(hi, b0 + block) - b0
                for j in range(q0, q1):
                    _block_distances(db, q, j, b0, nb, dist)
                    wd = out_d[j, p, k - 1]
                    wi = out_i[j, p, k - 1]
                    for i in range(nb):
                        d = dist[i]
                        if d > wd:
                            continue
                        idx = ids[b0 + i]
                        if d == wd and idx >= wi:
                            continue
                        # insertion into the sorted top-k array
                        s = k - 1
                        while s > 0 and (
                            out_d[j, p, s - 1] > d
                            or (out_d[j, p, s - 1] == d and out_i[j, p, s - 1] > idx)
                        ):
                            out_d[j, p, s] = out_d[j, p, s - 1]
                            out_i[j, p, s] = out_i[j, p, s - 1]
                            s -= 1
                        out_d[j, p, s] = d
                        out_i[j, p, s] = idx
                        wd = out_d[j, p, k - 1]
                        wi = out_i[j, p, k - 1]

    @njit(parallel=True, cache=True)
    def _merge(part_d, part_i, k, D, I):
        m, n_parts, _ = part_d.shape
        for j in prange(m):
            pos = np.zeros(n_parts, dtype=np.int64)
            for s in range(k):
                best = -1
                bd = MISSING_DISTANCE
                bi = _NO_ID
                for p in range(n_parts):
                    c = pos[p]
                    if c < k:
                        d = part_d[j, p, c]
                        idx = part_i[j, p, c]
                        if d < bd or (d == bd and idx < bi):
                            best, bd, bi = p, d, idx
                if best < 0 or bi == _NO_ID:
                    D[j, s] = MISSING_DISTANCE
                    I[j, s] = -1
                else:
                    D[j, s] = bd
                    I[j, s] = bi
                    pos[best] += 1

    @njit(parallel=True, cache=True)
    def _range_count(db, q, radius, counts):
        n_words, n = db.shape
        for j in prange(q.shape[0]):
            c = 0
            for i in range(n):
                if _distance(db, i, q, j, n_words) <= radius:
                    c += 1
            counts[j] = c

    @njit(parallel=True, cache=True)
    def _range_fill(db, ids, q, radius, lims, D, I):
        n_words, n = db.shape
        for j in prange(q.shape[0]):
            c = lims[j]
            for i in range(n):
                d = _distance(db, i, q, j, n_words)
                if d <= radius:
                    D[c] = d
                    I[c] = ids[i]
                    c += 1


def _numpy_distances(db: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(m, n) distances; ``db`` is word-major (n_words, n)."""
    return np.bitwise_count(db.T[None, :, :] ^ q[:, None, :]).sum(axis=2, dtype=np.int64)


def topk_search(db, ids, q, k: int, n_threads: int):
    """k nearest codes of each query by Hamming distance, ties by smaller id.

    Parameters
    ----------
    db : ndarray of shape (n_words, n), uint64
        Word-major codes: ``db[w, i]`` is word w of code i.
    ids : ndarray of shape (n,), int64
    q : ndarray of shape (m, n_words), uint64
    k : int
    n_threads : int
        Number of database parts (one per core).

    Returns
    -------
    D : ndarray of shape (m, k), int32 (``MISSING_DISTANCE`` where fewer than k codes)
    I : ndarray of shape (m, k), int64 (-1 where fewer than k codes)
    """
    m = q.shape[0]
    D = np.empty((m, k), dtype=np.int32)
    I = np.empty((m, k), dtype=np.int64)
    if HAVE_NUMBA and _USE_COMPILED:
        import numba

        numba.set_num_threads(max(1, min(n_threads, numba.config.NUMBA_NUM_THREADS)))
        n_parts = max(1, min(n_threads, db.shape[1] // 4096 + 1))
        part_d = np.empty((m, n_parts, k), dtype=np.int32)
        part_i = np.empty((m, n_parts, k), dtype=np.int64)
        _topk_parts(db, ids, q, k, n_parts, part_d, part_i)
        _merge(part_d, part_i, k, D, I)
        return D, I
    # numpy path: blocks of queries, lexicographic (distance, id) selection
    for j0 in range(0, m, 64):
        dist = _numpy_distances(db, q[j0 : j0 + 64])
        for r, row in enumerate(dist):
            order = np.lexsort((ids, row))[:k]
            got = order.shape[0]
            D[j0 + r, :got] = row[order]
            I[j0 + r, :got] = ids[order]
            D[j0 + r, got:] = MISSING_DISTANCE
            I[j0 + r, got:] = -1
    return D, I


def range_search(db, ids, q, radius: int):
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
    if HAVE_NUMBA and _USE_COMPILED:
        counts = np.empty(m, dtype=np.int64)
        _range_count(db, q, radius, counts)
        lims[1:] = np.cumsum(counts)
        D = np.empty(lims[-1], dtype=np.int32)
        I = np.empty(lims[-1], dtype=np.int64)
        _range_fill(db, ids, q, radius, lims, D, I)
    else:
        Ds, Is = [], []
        for j in range(m):
            dist = _numpy_distances(db, q[j : j + 1])[0]
            hit = np.flatnonzero(dist <= radius)
            Ds.append(dist[hit].astype(np.int32))
            Is.append(ids[hit])
            lims[j + 1] = lims[j] + hit.size
        D = np.concatenate(Ds) if Ds else np.empty(0, np.int32)
        I = np.concatenate(Is) if Is else np.empty(0, np.int64)
    for j in range(m):  # deterministic order within each query
        a, b = lims[j], lims[j + 1]
        if b - a > 1:
            order = np.lexsort((I[a:b], D[a:b]))
            D[a:b], I[a:b] = D[a:b][order], I[a:b][order]
    return lims, D, I


#: Tests switch this off to compare the compiled kernels with the numpy path.
_USE_COMPILED = True
