"""Affinity graphs for graph-based semi-supervised learning, built sparse.

* ``knn_graph``: symmetric k-nearest-neighbour graph without self-loops, O(n k) memory.
  Exact neighbours come from scipy's ``cKDTree`` (up to 16 features), scikit-learn's
  ``NearestNeighbors`` (blocked BLAS brute force in higher dimensions) or, for sparse rows,
  a compiled inverted-index scan (numba; without it scikit-learn's sparse brute force);
  approximate ones, for 10^5-10^6 points, from NN-descent (``pynndescent``, extra ``fast``)
  or npml's compiled random-projection forest (:mod:`._knn_forest`, numba).
  ``algorithm="auto"`` picks the forest for large data, dense or sparse, where it was
  measured faster than NN-descent and the exact searches (see :data:`NN_DESCENT_MIN_SAMPLES`
  and :data:`SPARSE_EXACT_MAX_COST`), and NN-descent when several threads are asked for
  (the forest runs on one).
* ``epsilon_graph``: all pairs closer than ``radius``.
* ``rbf_graph``: the dense Gaussian affinity (8 n^2 bytes: for small data only).
* ``affinity_matrix``: the ``kernel="knn" | "rbf" | callable`` switch shared by the
  estimators, as in scikit-learn (a callable maps (X, Y) to an affinity matrix, dense or
  sparse).

Every public function validates its arguments with :mod:`npml.utils` (a misspelt option, a
non-positive count, NaN or overflow-scale data raise ``ValueError`` naming the argument).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.neighbors import NearestNeighbors
from sklearn.utils import check_random_state

from ..utils import check_array_arg, check_int_arg, check_option, check_scalar_arg, effective_n_jobs
from ._knn_forest import forest_knn

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = [
    "KNN_ALGORITHMS",
    "NN_DESCENT_MIN_FEATURES",
    "NN_DESCENT_MIN_SAMPLES",
    "NN_DESCENT_MIN_SAMPLES_SPARSE",
    "SPARSE_EXACT_MAX_COST",
    "affinity_matrix",
    "check_graph_input",
    "epsilon_graph",
    "knn_graph",
    "rbf_graph",
    "resolve_knn_algorithm",
    "sparse_exact_cost",
]

#: Values of ``knn_graph(algorithm=...)``.
KNN_ALGORITHMS = ("auto", "kd_tree", "ball_tree", "brute", "nn_descent", "rp_forest")
#: Values of ``knn_graph(weights=...)``.
WEIGHTS = ("connectivity", "rbf")
#: ``algorithm="auto"`` uses NN-descent from this many points on (if pynndescent is
#: installed).  Measured on 10-D and 30-D blobs (2 cores): exact search (cKDTree / blocked
#: brute force) and NN-descent cost the same CPU time near 3e4 points; at 1e5 points in 10-D
#: NN-descent is 4x faster and finds 97% of the exact neighbours.
NN_DESCENT_MIN_SAMPLES = 30_000
#: ... and from this many features on: in 2-D cKDTree stayed 10x cheaper than NN-descent at
#: every size measured, so low-dimensional data keep the exact tree.
NN_DESCENT_MIN_FEATURES = 6
#: Without numba, sparse rows (text) have no fast exact search: scikit-learn's brute force
#: forms the O(n^2) sparse product.  At 2e4 tf-idf rows (2000 words) NN-descent cost half
#: its CPU time (9.3 s against 18.3 s), finding 62% of the exact edges with the same
#: propagation accuracy (0.9998), so sparse input then switches to NN-descent from this many
#: rows.
NN_DESCENT_MIN_SAMPLES_SPARSE = 10_000
#: With numba, sparse input is searched exactly (inverted index, :func:`sparse_exact_cost`
#: multiply-adds per row) up to this cost per row and by the random-projection forest
#: above.  Measured on the tf-idf workload (2000 words, about 36 per row; one core, CPU
#: medians of 3, the machine shared with other jobs): exact 0.25 / 0.65 / 2.53 / 12.1 s at
#: 5k / 10k / 20k / 40k rows (cost 2.2e4 / 4.4e4 / 8.7e4 / 1.7e5), the forest with its
#: sparse defaults 0.52 / 0.92 / 2.14 / 5.90 s with as many neighbours of the row's class
#: (99.7-99.9%): equal near a cost of 7e4 per row.
SPARSE_EXACT_MAX_COST = 7e4
#: Largest magnitude accepted in X: squared distances of larger entries overflow float64.
_MAX_ABS = 1e150


def check_graph_input(X, name: str = "X", *, accept_sparse: bool = True):
    """``X`` as a finite float64 array of shape (n_samples, n_features), or CSR if sparse.

    Raises ``ValueError`` naming ``name`` for NaN/inf, wrong dimensions, fewer than one
    sample, or entries above 1e150 in magnitude (their squared distances overflow).
    """
    if sp.issparse(X):
        if not accept_sparse:
            raise ValueError(f"{name} must be a dense array here; got a sparse matrix.")
        X = sp.csr_matrix(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[0] == 0:
            raise ValueError(f"{name} must be 2-D with at least one row; got {X.shape}.")
        check_array_arg(X.data, name, max_abs=_MAX_ABS, allow_empty=True)
        return X
    return check_array_arg(X, name, ndim=2, max_abs=_MAX_ABS)


def _weights(dist2: np.ndarray, weights: str, gamma: float | None) -> np.ndarray:
    if weights == "connectivity":
        return np.ones_like(dist2)
    if gamma is None:
        med = np.median(dist2[dist2 > 0]) if np.any(dist2 > 0) else 1.0
        gamma = 1.0 / med
    return np.exp(-gamma * dist2)


def _pair_sq_distances(X, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``||X[rows] - X[cols]||^2`` in float64, in chunks (the pair arrays can be 10^7 long)."""
    out = np.empty(rows.size)
    if sp.issparse(X):
        sq = np.asarray(X.multiply(X).sum(1)).ravel()
        step = 2**18
        for s in range(0, rows.size, step):
            r, c = rows[s : s + step], cols[s : s + step]
            dot = np.asarray(X[r].multiply(X[c]).sum(1)).ravel()
            out[s : s + step] = np.maximum(sq[r] + sq[c] - 2.0 * dot, 0.0)
        return out
    step = max(1, 2**22 // max(1, X.shape[1]))
    for s in range(0, rows.size, step):
        diff = X[rows[s : s + step]] - X[cols[s : s + step]]
        out[s : s + step] = np.einsum("ij,ij->i", diff, diff)
    return out


def _have_pynndescent() -> bool:
    try:
        import pynndescent  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the installed extras
        return False
    return True


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _sparse_topk_rows(
        indptr, indices, data, t_indptr, t_indices, t_data, sq, k, start, stop, out_ind, out_d2
    ):  # pragma: no cover - compiled
        # Exact k nearest rows of rows start..stop: the dot products of a row with every row
        # are accumulated word by word over the inverted index (X^T in CSR: each word's rows
        # in increasing order, so the accumulator is swept in address order), then one pass
        # over the accumulator keeps the k smallest ||x_j||^2 - 2 x_i.x_j and resets it.
        # (A version tiled over rows, sharing each tile of the index among 32 queries, was
        # measured no faster: 21.8 s against 20.7 s at 5e4 tf-idf rows.)
        n = sq.size
        acc = np.zeros(n)
        best_key = np.empty(k)
        best_ind = np.empty(k, dtype=np.int64)
        for i in range(start, stop):
            for a in range(indptr[i], indptr[i + 1]):
                w = indices[a]
                v = data[a]
                for b in range(t_indptr[w], t_indptr[w + 1]):
                    acc[t_indices[b]] += v * t_data[b]
            for t in range(k):
                best_key[t] = np.inf
                best_ind[t] = -1
            worst = np.inf
            for j in range(n):
                key = sq[j] - 2.0 * acc[j]
                acc[j] = 0.0
                if key < worst:  # insert, keeping best_key sorted; ties keep the lower j
                    t = k - 1
                    while t > 0 and best_key[t - 1] > key:
                        best_key[t] = best_key[t - 1]
                        best_ind[t] = best_ind[t - 1]
                        t -= 1
                    best_key[t] = key
                    best_ind[t] = j
                    worst = best_key[k - 1]
            for t in range(k):
                out_ind[i, t] = best_ind[t]
                out_d2[i, t] = max(best_key[t] + sq[i], 0.0)


def _sparse_exact_knn(X: sp.csr_matrix, k: int, n_jobs: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest rows (each row included) of CSR ``X`` by an inverted-index scan.

    O(sum over words of df_w^2) multiply-adds, the products scikit-learn's sparse brute
    force forms too, but into a dense accumulator instead of a sparse n x n result.

    Returns
    -------
    ind : ndarray of int, shape (n, k)
    d2 : ndarray of float64, shape (n, k)
        Squared Euclidean distances, ascending per row.
    """
    X = sp.csr_matrix(X, dtype=np.float64)
    X.sum_duplicates()
    n = X.shape[0]
    T = X.T.tocsr()  # the inverted index: row w lists the rows holding word w, in order
    T.sort_indices()
    sq = np.asarray(X.multiply(X).sum(1), dtype=np.float64).ravel()
    ind = np.empty((n, k), dtype=np.int64)
    d2 = np.empty((n, k))
    args = (X.indptr, X.indices, X.data, T.indptr, T.indices, T.data, sq, k)
    n_jobs = max(1, min(n_jobs, n))
    if n_jobs == 1:
        _sparse_topk_rows(*args, 0, n, ind, d2)
    else:
        # the kernel releases the GIL: threads share X and its index, each its accumulator
        from concurrent.futures import ThreadPoolExecutor

        bounds = np.linspace(0, n, 8 * n_jobs + 1).astype(np.int64)
        with ThreadPoolExecutor(n_jobs) as pool:
            list(
                pool.map(
                    lambda s: _sparse_topk_rows(*args, bounds[s], bounds[s + 1], ind, d2),
                    range(bounds.size - 1),
                )
            )
    return ind, d2


def _nn_descent(X, k: int, random_state, n_jobs: int) -> np.ndarray:
    try:
        from pynndescent import NNDescent
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise ImportError(
            "algorithm='nn_descent' needs pynndescent: pip install 'npml[fast]'."
        ) from exc
    seed = check_random_state(random_state).randint(np.iinfo(np.int32).max)
    ind, _ = NNDescent(X, n_neighbors=k, random_state=seed, n_jobs=n_jobs).neighbor_graph
    return ind.astype(np.intp)


def sparse_exact_cost(X) -> float:
    """Multiply-adds per row of the exact sparse k-NN search of CSR ``X``.

    ``(sum over columns of nnz_c^2) / n + n``: the products of every row with the rows
    sharing a column (summed over the inverted index), plus one pass over the ``n``
    accumulated scores per row.  Deterministic and O(nnz) to evaluate.

    Parameters
    ----------
    X : array-like or sparse matrix of shape (n_samples, n_features)
        Finite values (a dense array counts its nonzero entries).

    Returns
    -------
    cost : float
    """
    X = sp.csr_matrix(check_graph_input(X))
    n = max(1, X.shape[0])
    df = np.bincount(X.indices, minlength=X.shape[1]).astype(np.float64)
    return float(df @ df) / n + n


def resolve_knn_algorithm(
    algorithm: str,
    n_samples: int,
    n_features: int,
    *,
    sparse: bool = False,
    exact_cost: float | None = None,
    n_jobs: int = 1,
) -> str:
    """The search that ``algorithm`` means for data of this size (``"auto"`` resolved).

    Returns ``algorithm`` itself unless it is ``"auto"``, which gives ``"exact"``,
    ``"rp_forest"`` or ``"nn_descent"``: for dense rows from :data:`NN_DESCENT_MIN_SAMPLES`
    points with :data:`NN_DESCENT_MIN_FEATURES` features, the forest on one thread and
    NN-descent (pynndescent, multi-threaded) for ``n_jobs > 1`` or without numba; for
    sparse rows the forest where the exact search would cost more than
    :data:`SPARSE_EXACT_MAX_COST` (without numba NN-descent from
    :data:`NN_DESCENT_MIN_SAMPLES_SPARSE` rows).

    Dense rows went to NN-descent until the forest's leaf distances were halved and its
    SSOR-solved propagation made the graph most of the time: at 10^5 points (one thread,
    ``bench/bench_knn_graph.py``) the forest took 1.20 s on 10-D moons (recall 0.972) and
    1.46 s on 10-D blobs (0.921), against NN-descent's 1.44 s (0.989) and 1.83 s (0.964);
    label propagation on either graph labelled the same share of points correctly (0.999).
    Choose ``"nn_descent"`` where the neighbours themselves, not a classifier built on
    them, must be found at the higher recall.

    Parameters
    ----------
    algorithm : str
    n_samples, n_features : int
    sparse : bool, default=False
        Sparse (CSR) input.
    exact_cost : float or None, default=None
        For sparse input, :func:`sparse_exact_cost` of the data: with numba installed the
        exact inverted-index search is kept while it is below ``SPARSE_EXACT_MAX_COST``.
        ``None`` falls back to the size rule ``NN_DESCENT_MIN_SAMPLES_SPARSE``.
    n_jobs : int, default=1
        Threads the search may use (after ``effective_n_jobs``), >= 1.
    """
    algorithm = check_option(algorithm, "algorithm", (*KNN_ALGORITHMS, "exact"))
    n_samples = check_int_arg(n_samples, "n_samples", low=1)
    n_features = check_int_arg(n_features, "n_features", low=1)
    n_jobs = check_int_arg(n_jobs, "n_jobs", low=1)
    if exact_cost is not None:
        exact_cost = check_scalar_arg(exact_cost, "exact_cost", low=0.0)
    if algorithm != "auto":
        return algorithm
    if sparse:
        if HAVE_NUMBA:
            if exact_cost is None:
                return "rp_forest" if n_samples >= NN_DESCENT_MIN_SAMPLES_SPARSE else "exact"
            return "exact" if exact_cost <= SPARSE_EXACT_MAX_COST else "rp_forest"
        if not _have_pynndescent():
            return "exact"
        return "nn_descent" if n_samples >= NN_DESCENT_MIN_SAMPLES_SPARSE else "exact"
    if n_samples < NN_DESCENT_MIN_SAMPLES or n_features < NN_DESCENT_MIN_FEATURES:
        return "exact"
    if HAVE_NUMBA and (n_jobs == 1 or not _have_pynndescent()):
        return "rp_forest"
    return "nn_descent" if _have_pynndescent() else "exact"


def knn_graph(
    X,
    n_neighbors: int = 10,
    *,
    weights: str = "connectivity",
    gamma: float | None = None,
    algorithm: str = "auto",
    random_state=None,
    n_jobs: int | None = None,
) -> sp.csr_matrix:
    """Symmetric k-NN affinity graph (``max(W, W^T)``), no self-loops.

    Parameters
    ----------
    X : array-like or sparse matrix of shape (n_samples, n_features)
        Finite values, below 1e150 in magnitude.  Sparse rows (text-like data) are
        searched by the inverted-index scan, brute force, NN-descent or the forest.
    n_neighbors : int, default=10
        k >= 1 (capped at ``n_samples - 1``).
    weights : {"connectivity", "rbf"}, default="connectivity"
        1 for every edge, or ``exp(-gamma ||x - y||^2)``.
    gamma : float or None, default=None
        RBF width (> 0); ``None`` uses 1 / median squared edge length.
    algorithm : {"auto", "kd_tree", "ball_tree", "brute", "nn_descent", "rp_forest"}, \
default="auto"
        ``"auto"``: the random-projection forest (approximate, below) from
        ``NN_DESCENT_MIN_SAMPLES`` = 30,000 points with at least ``NN_DESCENT_MIN_FEATURES``
        = 6 features (NN-descent instead when ``n_jobs`` asks for several threads), and for
        sparse rows whose exact search would cost more than ``SPARSE_EXACT_MAX_COST``
        multiply-adds per row (:func:`sparse_exact_cost`; without numba NN-descent from
        ``NN_DESCENT_MIN_SAMPLES_SPARSE`` = 10,000 rows), where each was measured faster
        than exact search (:func:`resolve_knn_algorithm` has the numbers); otherwise exact
        search: scipy's ``cKDTree`` up to 16 dense features, the inverted-index scan for
        sparse rows (with numba), else scikit-learn's ``NearestNeighbors`` (blocked BLAS
        brute force).  ``"kd_tree"``, ``"ball_tree"`` and ``"brute"`` are passed to
        ``NearestNeighbors``.  ``"nn_descent"``: approximate
        neighbours by NN-descent (``pynndescent``), 4x faster than ``cKDTree`` at 10^5
        points in 10-D with 97% of the exact neighbours found
        (``bench/bench_label_propagation.py``).  ``"rp_forest"``: npml's compiled
        random-projection forest with neighbour exploration (one thread; see
        ``bench/bench_knn_graph.py`` for its time and recall against NN-descent and the
        exact searches).  Inputs of at most ``4 (n_neighbors + 1)`` points are searched
        exactly.  NN-descent's float32 edge lengths are recomputed in float64.
    random_state : int, RandomState instance or None, default=None
        Seed of the approximate searches' random trees (the exact searches are
        deterministic).
    n_jobs : int or None, default=None
        Threads of the search (scikit-learn's meaning: None = 1 unless in a joblib
        context, -1 = all cores), passed to cKDTree, NearestNeighbors and NN-descent
        (``"rp_forest"`` runs on one thread).

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (n_samples, n_samples)
    """
    X = check_graph_input(X)
    n_neighbors = check_int_arg(n_neighbors, "n_neighbors", low=1)
    weights = check_option(weights, "weights", WEIGHTS)
    if gamma is not None:
        gamma = check_scalar_arg(gamma, "gamma", low=0.0, include_low=False)
    algorithm = check_option(algorithm, "algorithm", KNN_ALGORITHMS)
    workers = effective_n_jobs(n_jobs)
    n = X.shape[0]
    k = min(n_neighbors, n - 1)
    if k < 1:
        return sp.csr_matrix((n, n))
    sparse = sp.issparse(X)
    cost = sparse_exact_cost(X) if sparse and algorithm == "auto" else None
    algorithm = resolve_knn_algorithm(
        algorithm, n, X.shape[1], sparse=sparse, exact_cost=cost, n_jobs=workers
    )
    dist = None  # exact searches return float64 distances; NN-descent's are recomputed
    sq_dist = None
    if algorithm == "nn_descent" and n > 4 * (k + 1):
        ind = _nn_descent(X, k + 1, random_state, workers)
    elif algorithm == "rp_forest" and n > 4 * (k + 1):
        # compiled forest + neighbour exploration; excludes each row itself, so put it back
        # in front for the common bookkeeping below
        found, d2, _ = forest_knn(X, k, random_state=random_state)
        ind = np.hstack([np.arange(n)[:, None], found])
        sq_dist = np.hstack([np.zeros((n, 1)), d2])
    elif sparse and HAVE_NUMBA and algorithm in ("exact", "nn_descent", "rp_forest"):
        # inverted-index scan: the same products as scikit-learn's sparse brute force,
        # into a dense accumulator (6x less CPU at 2e4 tf-idf rows: 2.4 s against 14.3 s)
        ind, sq_dist = _sparse_exact_knn(X, k + 1, workers)
    elif algorithm in ("exact", "nn_descent", "rp_forest") and not sparse and X.shape[1] <= 16:
        # scipy's cKDTree measured 3x faster than scikit-learn's default search for 100k
        # points in 10-D (7.4 s against 22.3 s on a 2-core machine).
        dist, ind = cKDTree(X).query(X, k=k + 1, workers=workers)
    else:
        method = "auto" if algorithm in ("exact", "nn_descent", "rp_forest") else algorithm
        if sparse:
            method = "brute"  # the only exact search of scikit-learn for sparse rows
        nn = NearestNeighbors(n_neighbors=k + 1, algorithm=method, n_jobs=workers).fit(X)
        dist, ind = nn.kneighbors(X)
    ar = np.arange(n)
    if (ind[:, 0] == ar).all():
        # the usual case: every point is its own first neighbour (indices are unique per row)
        keep = np.s_[:, 1:]
    else:
        # Drop each point itself (not simply column 0: duplicates can come first), and keep
        # exactly k neighbours per row (a row without itself among k + 1 drops its last).
        mask = ind != ar[:, None]
        keep = mask & (np.cumsum(mask, axis=1) <= k)
    cols = ind[keep].reshape(n, k)
    if weights == "connectivity":
        w = np.ones((n, k))  # no edge lengths needed (NN-descent's cost 0.4 s at 10^5)
    else:
        if sq_dist is not None:
            d2 = sq_dist[keep]
        elif dist is not None:
            d2 = dist[keep] ** 2
        else:
            d2 = _pair_sq_distances(X, np.repeat(ar, k), cols.ravel())
        w = _weights(d2, weights, gamma).reshape(n, k)
    return _symmetric_knn_matrix(cols, w)


def _symmetric_knn_matrix(cols: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    """``max(W, W^T)`` of the directed k-NN matrix ``W[i, cols[i, t]] = w[i, t]``.

    Parameters
    ----------
    cols : ndarray of int, shape (n, k)
        Neighbours of every row, no self-loops, no column twice in a row (as the searches
        return them; a repeat would be summed).
    w : ndarray of float64, shape (n, k)
        Their weights, >= 0.

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (n, n)
        Symmetric, with sorted indices.
    """
    n, k = cols.shape
    # exactly k entries per row, in row order: CSR directly, without a COO sort (a compiled
    # union of each row with its transpose was measured no faster: 0.08 s against 0.06-0.13 s)
    indptr = np.arange(0, n * k + 1, k)
    W = sp.csr_matrix((w.ravel(), cols.ravel(), indptr), shape=(n, n), copy=True)
    W.sum_duplicates()  # in place, hence the copy
    return W.maximum(W.T.tocsr()).tocsr()


def epsilon_graph(
    X, radius: float, *, weights: str = "connectivity", gamma: float | None = None
) -> sp.csr_matrix:
    """Symmetric epsilon-neighbourhood graph: edges between points closer than ``radius``.

    Parameters
    ----------
    X : array-like or sparse matrix of shape (n_samples, n_features)
    radius : float
        > 0.
    weights : {"connectivity", "rbf"}, default="connectivity"
    gamma : float or None, default=None
        RBF width (> 0); ``None`` uses 1 / median squared edge length.

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (n_samples, n_samples)
    """
    X = check_graph_input(X)
    radius = check_scalar_arg(radius, "radius", low=0.0, include_low=False)
    weights = check_option(weights, "weights", WEIGHTS)
    if gamma is not None:
        gamma = check_scalar_arg(gamma, "gamma", low=0.0, include_low=False)
    G = NearestNeighbors(radius=radius).fit(X).radius_neighbors_graph(X, mode="distance")
    G = G.tocoo()
    off = G.row != G.col
    d2 = G.data[off] ** 2
    W = sp.csr_matrix((_weights(d2, weights, gamma), (G.row[off], G.col[off])), shape=G.shape)
    return W.maximum(W.T).tocsr()


def rbf_graph(X, gamma: float = 20.0, Y=None) -> np.ndarray:
    """Dense Gaussian affinities ``exp(-gamma ||x - y||^2)`` (zero diagonal when Y is None).

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
    gamma : float, default=20.0
        > 0.
    Y : array-like of shape (n_other, n_features), optional

    Returns
    -------
    W : ndarray of shape (n_samples, n_samples) or (n_samples, n_other)
    """
    X = check_graph_input(X)
    gamma = check_scalar_arg(gamma, "gamma", low=0.0, include_low=False)
    if Y is not None:
        Y = check_graph_input(Y, "Y")
        if Y.shape[1] != X.shape[1]:
            raise ValueError(f"Y must have as many columns as X ({X.shape[1]}); got {Y.shape[1]}.")
    W = np.exp(-gamma * euclidean_distances(X, X if Y is None else Y, squared=True))
    if Y is None:
        np.fill_diagonal(W, 0.0)
    return W


def callable_affinity(kernel, X, Y) -> sp.csr_matrix:
    """``kernel(X, Y)`` as a float64 CSR matrix of shape (len(X), len(Y)), checked."""
    W = kernel(X, Y)
    W = sp.csr_matrix(W, dtype=np.float64) if not sp.issparse(W) else W.tocsr()
    W = W.astype(np.float64)
    if W.shape != (X.shape[0], Y.shape[0]):
        raise ValueError(
            f"the kernel callable must return a matrix of shape ({X.shape[0]}, "
            f"{Y.shape[0]}) for inputs of {X.shape[0]} and {Y.shape[0]} rows; got {W.shape}."
        )
    if not np.all(np.isfinite(W.data)) or (W.data < 0).any():
        raise ValueError(
            "the kernel callable returned negative, NaN or infinite affinities; "
            "affinities must be finite and >= 0."
        )
    return W


def affinity_matrix(
    X,
    kernel,
    *,
    n_neighbors: int = 7,
    gamma: float = 20.0,
    knn_algorithm: str = "auto",
    random_state=None,
    n_jobs: int | None = None,
):
    """The training affinity of ``kernel`` ("knn", "rbf" or a callable), without self-loops.

    Parameters
    ----------
    X : array-like or sparse matrix of shape (n_samples, n_features)
        Sparse only for ``kernel="knn"`` or a callable.
    kernel : {"knn", "rbf"} or callable
    n_neighbors, knn_algorithm, random_state, n_jobs
        Of :func:`knn_graph` (``kernel="knn"``).
    gamma : float
        RBF width (``kernel="rbf"``).

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (n_samples, n_samples)
        float64, symmetric for the built-in kernels.
    """
    if isinstance(kernel, str):
        kernel = check_option(kernel, "kernel", ("knn", "rbf"))
    elif not callable(kernel):
        raise ValueError(f"kernel must be 'knn', 'rbf' or a callable; got {kernel!r}.")
    # every argument is checked, used or not (as scikit-learn validates all parameters)
    check_option(knn_algorithm, "knn_algorithm", KNN_ALGORITHMS)
    check_scalar_arg(gamma, "gamma", low=0.0, include_low=False)
    check_int_arg(n_neighbors, "n_neighbors", low=1)
    if kernel == "knn":
        return knn_graph(
            X, n_neighbors, algorithm=knn_algorithm, random_state=random_state, n_jobs=n_jobs
        )
    if kernel == "rbf":
        return sp.csr_matrix(rbf_graph(X, gamma))
    W = callable_affinity(kernel, X, X)
    W = W - sp.diags(W.diagonal())
    W.eliminate_zeros()
    return W.tocsr()
