"""Approximate k nearest neighbours of every row: random-projection forest + exploration.

``forest_knn(X, k)`` returns approximate k-NN lists of all rows of a dense array or a CSR
matrix (squared Euclidean distances), in compiled code (numba) on one thread:

1. **Forest.** ``n_trees`` random-projection trees split the rows by the hyperplane midway
   between two random rows of a node until at most ``leaf_size`` rows remain (Dasgupta &
   Freund 2008, as pynndescent initialises); every row is offered the other rows of its
   leaf.  The rows are first renumbered in the leaf order of one tree, so that rows near in
   space are near in memory.
2. **Neighbour exploration** (as in LargeVis, Tang et al. 2016).  Each round offers every
   row its neighbours' neighbours and its reverse neighbours; a mark array makes each
   distance computed once per row and round; no heaps shared between rows.

Why not pynndescent (NN-descent), which ``knn_algorithm="nn_descent"`` still offers: on
sparse rows its distance functions build new index arrays for every pair, and its search of
10^5 tf-idf rows took 30.8 s, where this one scatters a row into a dense buffer once and
sweeps the others' nonzeros (``bench/bench_knn_graph.py`` measures both, with the recall of
the exact neighbours and the share of neighbours of the same class).  On dense data
pynndescent finds more of the exact neighbours (10^5 10-D moons: 0.989 against 0.972;
blobs: 0.964 against 0.921) but in 20-25% more time, and label propagation labels as many
points correctly on either graph, so ``"auto"`` uses the forest there too on one thread.

Where the time goes: each leaf's pairs are computed once and offered to both rows, and a
dense leaf's rows are first copied side by side; the leaf stage is then bound by the
cache misses of reaching each row's list (the leaves of every tree but the first are
scattered in memory), so during the forest the round stamps are not touched (all 0).

Tried and dropped: NN-descent's local join with shared heaps (every pair updates two
heaps: 3x slower per distance than this exploration on 10^5 10-D points), and, for sparse
rows, an inverted index without the most frequent words plus an exact rerank of 30
candidates (10^5 tf-idf rows, 1,452 of 2,000 words kept: 22 s, with 80% of the neighbours
in the row's class against 99.9% for the exact graph: the informative words of that
workload are frequent themselves).

Distances: dense rows by sums of squared differences (no cancellation far from the
origin), sparse ones as ``|x|^2 + |y|^2 - 2 x.y`` clipped at 0, as the exact sparse search
computes them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from sklearn.utils import check_random_state

from ..utils import check_int_arg, check_scalar_arg

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = ["forest_knn"]

if HAVE_NUMBA:
    from numba import types
    from numba.extending import overload

    # The distance sums may be reassociated (vectorised): the forest measured 14% / 24%
    # faster on 10^5 10-D moons / blobs (6 runs each, alternating); on 10^5 tf-idf rows no
    # difference stood out of the machine's noise (14-20 s a run either way).  Not numba's
    # full fastmath: the lists start at +inf, and "no infs" would let the compiler drop the
    # comparisons against it.
    _SUMS = {"reassoc", "contract", "nsz"}

    # Row access, specialised at compile time on the data's type: a 2-D array (dense rows)
    # or a tuple (indptr, indices, data, squared norms) (CSR rows).  A buffer of the data's
    # width holds one row (or a difference of two) scattered out.

    def _scatter(D, buf, i, sign):  # buf += sign * row i
        raise NotImplementedError  # pragma: no cover - compiled only

    def _unscatter(D, buf, i):  # zero buf again (sparse: only row i's entries)
        raise NotImplementedError  # pragma: no cover - compiled only

    def _load(D, buf, i):  # before _dist(D, buf, i, q): sparse rows scatter row i
        raise NotImplementedError  # pragma: no cover - compiled only

    def _unload(D, buf, i):  # after it
        raise NotImplementedError  # pragma: no cover - compiled only

    def _row_dot(D, buf, i):  # row i . buf
        raise NotImplementedError  # pragma: no cover - compiled only

    def _dist(D, buf, p, q):  # squared distance; sparse rows: row p scattered into buf
        raise NotImplementedError  # pragma: no cover - compiled only

    def _split_offset(D, buf, a, b):  # (row a - row b) . (row a + row b) / 2, buf = a - b
        raise NotImplementedError  # pragma: no cover - compiled only

    def _is_dense(D):
        return isinstance(D, types.Array)

    def _dense_rows(D):  # True for a 2-D array of rows (callable in compiled code)
        raise NotImplementedError  # pragma: no cover - compiled only

    @overload(_dense_rows)
    def _ol_dense_rows(D):  # pragma: no cover - compiled
        dense = _is_dense(D)
        return lambda D: dense

    @overload(_scatter)
    def _ol_scatter(D, buf, i, sign):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, i, sign):
                for t in range(D.shape[1]):
                    buf[t] += sign * D[i, t]

        else:

            def impl(D, buf, i, sign):
                indptr, indices, data = D[0], D[1], D[2]
                for a in range(indptr[i], indptr[i + 1]):
                    buf[indices[a]] += sign * data[a]

        return impl

    @overload(_unscatter)
    def _ol_unscatter(D, buf, i):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, i):
                buf[:] = 0.0

        else:

            def impl(D, buf, i):
                indptr, indices = D[0], D[1]
                for a in range(indptr[i], indptr[i + 1]):
                    buf[indices[a]] = 0.0

        return impl

    @overload(_load)
    def _ol_load(D, buf, i):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, i):
                pass

        else:

            def impl(D, buf, i):
                _scatter(D, buf, i, 1.0)

        return impl

    @overload(_unload)
    def _ol_unload(D, buf, i):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, i):
                pass

        else:

            def impl(D, buf, i):
                _unscatter(D, buf, i)

        return impl

    @overload(_row_dot)
    def _ol_row_dot(D, buf, i):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, i):
                s = 0.0
                for t in range(D.shape[1]):
                    s += D[i, t] * buf[t]
                return s

        else:

            def impl(D, buf, i):
                indptr, indices, data = D[0], D[1], D[2]
                s = 0.0
                for a in range(indptr[i], indptr[i + 1]):
                    s += data[a] * buf[indices[a]]
                return s

        return impl

    @overload(_dist)
    def _ol_dist(D, buf, p, q):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, p, q):
                s = 0.0
                for t in range(D.shape[1]):
                    e = D[p, t] - D[q, t]
                    s += e * e
                return s

        else:

            def impl(D, buf, p, q):
                indptr, indices, data, sq = D[0], D[1], D[2], D[3]
                s = 0.0
                for a in range(indptr[q], indptr[q + 1]):
                    s += data[a] * buf[indices[a]]
                d = sq[p] + sq[q] - 2.0 * s
                return d if d > 0.0 else 0.0

        return impl

    @overload(_split_offset)
    def _ol_split_offset(D, buf, a, b):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, buf, a, b):
                off = 0.0
                for t in range(D.shape[1]):
                    off += buf[t] * 0.5 * (D[a, t] + D[b, t])
                return off

        else:

            def impl(D, buf, a, b):
                sq = D[3]
                return 0.5 * (sq[a] - sq[b])

        return impl

    @njit(cache=True, nogil=True, fastmath=_SUMS)
    def _update_row(D, buf, nd, ni, st, rnd, mark, p, cand, n_cand):  # pragma: no cover
        # Offer the rows cand[:n_cand] to row p's list (nd, ni: ascending distances, their
        # rows; st: the round each entry came in, stamped rnd here).  mark[j] == p flags
        # rows already offered to p in this call (its current neighbours, itself,
        # repeats): each distance is computed once.  Returns the number of insertions.
        k = nd.shape[1]
        mark[p] = p
        for t in range(k):
            j = ni[p, t]
            if j >= 0:
                mark[j] = p
        _load(D, buf, p)
        changed = 0
        for c in range(n_cand):
            q = cand[c]
            if mark[q] == p:
                continue
            mark[q] = p
            d = _dist(D, buf, p, q)
            if d < nd[p, k - 1]:
                t = k - 1
                while t > 0 and nd[p, t - 1] > d:
                    nd[p, t] = nd[p, t - 1]
                    ni[p, t] = ni[p, t - 1]
                    st[p, t] = st[p, t - 1]
                    t -= 1
                nd[p, t] = d
                ni[p, t] = q
                st[p, t] = rnd
                changed += 1
        _unload(D, buf, p)
        return changed

    @njit(cache=True, nogil=True, fastmath=_SUMS)
    def _try_insert(nd, ni, st, p, q, d, rnd):  # pragma: no cover - compiled
        # Put q at distance d into row p's list unless it is not closer than the k-th or
        # already there.  Returns 1 if inserted.
        k = nd.shape[1]
        if not d < nd[p, k - 1]:
            return 0
        for t in range(k):
            if ni[p, t] == q:
                return 0
        t = k - 1
        if rnd == 0:  # the forest: every stamp is 0, so st is not touched (a cache miss)
            while t > 0 and nd[p, t - 1] > d:
                nd[p, t] = nd[p, t - 1]
                ni[p, t] = ni[p, t - 1]
                t -= 1
        else:
            while t > 0 and nd[p, t - 1] > d:
                nd[p, t] = nd[p, t - 1]
                ni[p, t] = ni[p, t - 1]
                st[p, t] = st[p, t - 1]
                t -= 1
            st[p, t] = rnd
        nd[p, t] = d
        ni[p, t] = q
        return 1

    def _leaf_rows(D, C, order, lo, hi):  # C[r] = the data of row order[r], r in [lo, hi)
        raise NotImplementedError  # pragma: no cover - compiled only

    def _pair_dist(D, C, buf, order, ra, rb):  # distance of the rows at positions ra, rb
        raise NotImplementedError  # pragma: no cover - compiled only

    def _load_at(D, C, buf, order, ra):  # before _pair_dist(..., ra, rb)
        raise NotImplementedError  # pragma: no cover - compiled only

    def _unload_at(D, C, buf, order, ra):
        raise NotImplementedError  # pragma: no cover - compiled only

    # Dense rows of a leaf are first copied side by side (C, by position in the tree's
    # order): the leaf's rows are scattered in memory, and with every row read m - 1 times
    # the cache misses dominated the leaf distances.  Sparse rows are read in place.

    @overload(_leaf_rows)
    def _ol_leaf_rows(D, C, order, lo, hi):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, C, order, lo, hi):
                for r in range(lo, hi):
                    i = order[r]
                    for t in range(D.shape[1]):
                        C[r - lo, t] = D[i, t]

        else:

            def impl(D, C, order, lo, hi):
                pass

        return impl

    @overload(_pair_dist)
    def _ol_pair_dist(D, C, buf, order, ra, rb):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, C, buf, order, ra, rb):
                s = 0.0
                for t in range(C.shape[1]):
                    e = C[ra, t] - C[rb, t]
                    s += e * e
                return s

        else:

            def impl(D, C, buf, order, ra, rb):
                return _dist(D, buf, order[ra], order[rb])

        return impl

    @overload(_load_at)
    def _ol_load_at(D, C, buf, order, ra):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, C, buf, order, ra):
                pass

        else:

            def impl(D, C, buf, order, ra):
                _load(D, buf, order[ra])

        return impl

    @overload(_unload_at)
    def _ol_unload_at(D, C, buf, order, ra):  # pragma: no cover - compiled
        if _is_dense(D):

            def impl(D, C, buf, order, ra):
                pass

        else:

            def impl(D, C, buf, order, ra):
                _unload(D, buf, order[ra])

        return impl

    @njit(cache=True, nogil=True, fastmath=_SUMS)
    def _offer_leaf(D, C, buf, nd, ni, st, kth, leaf, m):  # pragma: no cover - compiled
        # Every pair of the leaf's rows once: its distance is offered to both rows' lists
        # (half the distances of offering each row the whole leaf).  kth mirrors nd[:, -1]:
        # the rejection test reads one compact array instead of each row's list (a cache
        # miss per row of a scattered leaf); the lists are touched only to insert.
        _leaf_rows(D, C, leaf, 0, m)
        k = nd.shape[1]
        for a in range(m - 1):
            p = leaf[a]
            _load_at(D, C, buf, leaf, a)
            for b in range(a + 1, m):
                q = leaf[b]
                if p == q:
                    continue
                d = _pair_dist(D, C, buf, leaf, a, b)
                if d < kth[p] and _try_insert(nd, ni, st, p, q, d, 0):
                    kth[p] = nd[p, k - 1]
                if d < kth[q] and _try_insert(nd, ni, st, q, p, d, 0):
                    kth[q] = nd[q, k - 1]
            _unload_at(D, C, buf, leaf, a)

    @njit(cache=True, nogil=True, fastmath=_SUMS)
    def _forest(D, n, width, nd, ni, st, n_trees, leaf_size, seed, offer=True):  # pragma: no cover
        # n_trees random-projection trees; with offer, every row is offered the other rows
        # of its leaf.  Returns the row order of the last tree's leaves.
        # numba's own generator (seeded here, per thread): np.random.Generator is not
        # available in compiled code
        np.random.seed(seed)  # noqa: NPY002
        buf = np.zeros(width)
        order = np.arange(n)
        margin = np.empty(n)
        mark = np.full(n, -1, dtype=np.int64)
        stack = np.empty((2 * n + 2, 2), dtype=np.int64)
        C = np.empty((leaf_size, width if _dense_rows(D) else 1))
        kth = nd[:, nd.shape[1] - 1].copy()
        for _tree in range(n_trees):
            for i in range(n):
                order[i] = i
            stack[0, 0] = 0
            stack[0, 1] = n
            top = 1
            while top > 0:
                top -= 1
                lo = stack[top, 0]
                hi = stack[top, 1]
                m = hi - lo
                if m <= leaf_size:
                    if offer:
                        _offer_leaf(D, C, buf, nd, ni, st, kth, order[lo:hi], m)
                    continue
                # hyperplane midway between two random rows of the node
                a = order[lo + np.random.randint(m)]  # noqa: NPY002
                b = order[lo + np.random.randint(m)]  # noqa: NPY002
                _scatter(D, buf, a, 1.0)
                _scatter(D, buf, b, -1.0)
                off = _split_offset(D, buf, a, b)
                for r in range(lo, hi):
                    margin[r] = _row_dot(D, buf, order[r]) - off
                _unscatter(D, buf, a)
                _unscatter(D, buf, b)
                # partition: margin < 0 left; ties (and a == b) go either way at random
                left = lo
                right = hi - 1
                while left <= right:
                    g = margin[left]
                    if g < 0.0 or (g == 0.0 and np.random.random() < 0.5):  # noqa: NPY002
                        left += 1
                    else:
                        o = order[left]
                        order[left] = order[right]
                        order[right] = o
                        mm = margin[left]
                        margin[left] = margin[right]
                        margin[right] = mm
                        right -= 1
                split = left
                if split == lo or split == hi:
                    split = lo + m // 2  # a degenerate cut (duplicates): halve the node
                stack[top, 0] = lo
                stack[top, 1] = split
                stack[top + 1, 0] = split
                stack[top + 1, 1] = hi
                top += 2
        if offer:
            # rows short of k neighbours (in a leaf of <= k rows) get random ones
            k = nd.shape[1]
            cand = np.empty(4 * k, dtype=np.int64)
            for p in range(n):
                if ni[p, k - 1] < 0:
                    for c in range(cand.size):
                        cand[c] = np.random.randint(n)  # noqa: NPY002
                    _update_row(D, buf, nd, ni, st, 0, mark, p, cand, cand.size)
        return order

    @njit(cache=True, nogil=True, fastmath=_SUMS)
    def _explore(D, width, nd, ni, st, max_iter, delta):  # pragma: no cover - compiled
        # Neighbour exploration: each round offers every row its neighbours' neighbours and
        # its reverse neighbours (capped at k), rows updated in place.  Incremental, as
        # NN-descent's new/old flags: in round r the path p -> j -> q is offered only if
        # one of its two edges came in during round r - 1 or later (st >= r - 1); a path of
        # two older edges was offered in round r - 1 already.  The rounds after the first
        # then cost a fraction of it.  Stops when fewer than delta * n * k entries changed
        # in a round.  Returns the rounds run.
        n, k = nd.shape
        buf = np.zeros(width)
        mark = np.full(n, -1, dtype=np.int64)
        rev = np.empty((n, k), dtype=np.int32)
        rev_st = np.empty((n, k), dtype=np.int32)
        n_rev = np.zeros(n, dtype=np.int64)
        cand = np.empty(k * k + k, dtype=np.int64)
        rounds = 0
        for it in range(max_iter):
            rnd = it + 1
            rounds += 1
            n_rev[:] = 0
            for p in range(n):
                for t in range(k):
                    q = ni[p, t]
                    if q >= 0 and n_rev[q] < k:
                        rev[q, n_rev[q]] = p
                        rev_st[q, n_rev[q]] = st[p, t]
                        n_rev[q] += 1
            changed = 0
            for p in range(n):
                c = 0
                for t in range(k):
                    j = ni[p, t]
                    if j < 0:
                        continue
                    fresh = st[p, t] >= rnd - 1
                    for u in range(k):
                        q = ni[j, u]
                        if q >= 0 and (fresh or st[j, u] >= rnd - 1):
                            cand[c] = q
                            c += 1
                for t in range(n_rev[p]):
                    if rev_st[p, t] >= rnd - 1:
                        cand[c] = rev[p, t]
                        c += 1
                if c > 0:
                    changed += _update_row(D, buf, nd, ni, st, rnd, mark, p, cand, c)
            if changed <= delta * n * k:
                break
        return rounds


def forest_knn(
    X,
    n_neighbors: int,
    *,
    n_trees: int | None = None,
    leaf_size: int | None = None,
    max_iter: int = 4,
    delta: float = 0.001,
    random_state=None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Approximate ``n_neighbors`` nearest other rows of every row of ``X``.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features) or CSR matrix
        Finite float64 values (validated by the caller; see ``check_graph_input``).
    n_neighbors : int
        k, 1 <= k < n_samples.
    n_trees : int or None, default=None
        Random-projection trees of the initial candidates; ``None``: 8 for dense rows, 10
        for sparse ones.
    leaf_size : int or None, default=None
        Largest leaf; ``None``: ``max(2 k, 16)`` for dense rows, ``max(6 k, 64)`` for
        sparse ones.  Sparse rows need the larger forest: on tf-idf rows of a 10,000-word
        vocabulary and 20 topics (5·10^4 rows, a workload the defaults were not tuned on)
        4 trees of 20 rows put 94% of neighbours in the row's class against 99.5% for the
        exact graph, and label propagation on that graph reached 0.949 accuracy against
        0.9997; 16 trees of 40 rows reached 0.9992 in 10.6 s, where NN-descent took 18.6 s.
        10 trees of 64 rows replaced them: fewer, larger leaves halve the splitting (every
        level of every tree reads all rows) for about as many leaf pairs; on the 10^5
        benchmark tf-idf rows (2,000 words) the search took 14.3 s against 16.5 s (medians
        of 3, alternating), with 99.90% of neighbours in the row's class either way, and on
        the 10,000-word rows 99.18% against 99.20%.
    max_iter : int, default=4
        Rounds of neighbour exploration at most.  On 10^5 tf-idf rows (2000 words) 4 rounds
        found 99.8% of neighbours in the row's class (the exact graph: 99.9%) in about half
        the time of 8 (99.85%).
    delta : float, default=0.001
        Stop early when fewer than ``delta * n_samples * k`` list entries changed in a
        round.
    random_state : int, RandomState instance or None, default=None

    Returns
    -------
    ind : ndarray of int64, shape (n_samples, k)
        Neighbours of each row, nearest first, never the row itself (duplicate rows can be
        each other's neighbours at distance 0).
    d2 : ndarray of float64, shape (n_samples, k)
        Their squared Euclidean distances, ascending per row.
    n_rounds : int
        Exploration rounds run.
    """
    if not HAVE_NUMBA:  # pragma: no cover - depends on the installed extras
        raise ImportError("the forest search needs numba: pip install 'npml[fast]'.")
    sparse = sp.issparse(X)
    n = X.shape[0]
    k = check_int_arg(n_neighbors, "n_neighbors", low=1)
    if k >= n:
        raise ValueError(f"n_neighbors must be below the number of rows ({n}); got {k}.")
    if n_trees is None:
        n_trees = 10 if sparse else 8
    n_trees = check_int_arg(n_trees, "n_trees", low=0)
    if leaf_size is None:
        leaf_size = max(6 * k, 64) if sparse else max(2 * k, 16)
    leaf_size = check_int_arg(leaf_size, "leaf_size", low=2)
    max_iter = check_int_arg(max_iter, "max_iter", low=0)
    delta = check_scalar_arg(delta, "delta", low=0.0)
    rng = check_random_state(random_state)
    seeds = rng.randint(np.iinfo(np.int32).max, size=2)
    if sparse:
        Xc = sp.csr_matrix(X, dtype=np.float64)
        Xc.sum_duplicates()
        width = Xc.shape[1]

        def rows(M):
            sq = np.asarray(M.multiply(M).sum(1), dtype=np.float64).ravel()
            return (M.indptr.astype(np.int64), M.indices.astype(np.int32), M.data, sq)

        D = rows(Xc)
    else:
        D = np.ascontiguousarray(X, dtype=np.float64)
        width = D.shape[1]
    # Work in the order of one random-projection tree's leaves: rows that are near in space
    # are then near in memory, and the row reads hit the cache.
    nd = np.full((n, k), np.inf)
    ni = np.full((n, k), -1, dtype=np.int32)
    st = np.zeros((n, k), dtype=np.int32)
    perm = _forest(D, n, width, nd, ni, st, 1, leaf_size, seeds[0], False)
    D = rows(Xc[perm]) if sparse else D[perm]
    _forest(D, n, width, nd, ni, st, n_trees, leaf_size, seeds[1])
    rounds = _explore(D, width, nd, ni, st, max_iter, delta)
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    return perm[ni[inv]].astype(np.int64), nd[inv], int(rounds)
