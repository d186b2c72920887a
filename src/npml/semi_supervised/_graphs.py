"""Affinity graphs for graph-based semi-supervised learning, built sparse.

* ``knn_graph``: symmetric k-nearest-neighbour graph without self-loops, O(n k) memory.
  Neighbours come from scikit-learn's ``NearestNeighbors`` (blocked BLAS brute force in
  moderate and high dimensions, a tree in low ones).
* ``epsilon_graph``: all pairs closer than ``radius``.
* ``rbf_graph``: the dense Gaussian affinity (8 n^2 bytes: for small data only).
* ``affinity_matrix``: the ``kernel="knn" | "rbf" | callable`` switch shared by the
  estimators, as in scikit-learn (a callable maps (X, Y) to an affinity matrix, dense or
  sparse).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.neighbors import NearestNeighbors

__all__ = ["affinity_matrix", "epsilon_graph", "knn_graph", "rbf_graph"]


def _weights(dist2: np.ndarray, weights: str, gamma: float | None) -> np.ndarray:
    if weights == "connectivity":
        return np.ones_like(dist2)
    if gamma is None:
        med = np.median(dist2[dist2 > 0]) if np.any(dist2 > 0) else 1.0
        gamma = 1.0 / med
    return np.exp(-gamma * dist2)


def knn_graph(
    X,
    n_neighbors: int = 10,
    *,
    weights: str = "connectivity",
    gamma: float | None = None,
    algorithm: str = "auto",
) -> sp.csr_matrix:
    """Symmetric k-NN affinity graph (``max(W, W^T)``), no self-loops.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    n_neighbors : int
    weights : {"connectivity", "rbf"}
        1 for every edge, or ``exp(-gamma ||x - y||^2)``.
    gamma : float or None
        RBF width; ``None`` uses 1 / median squared edge length.
    algorithm : str
        ``"auto"``: scipy's ``cKDTree`` (all cores) up to 16 features, else scikit-learn's
        ``NearestNeighbors`` (blocked BLAS brute force in high dimensions); any other value is
        passed to ``NearestNeighbors``.

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (n_samples, n_samples)
    """
    X = np.asarray(X, dtype=float)
    n = X.shape[0]
    k = min(n_neighbors, n - 1)
    if k < 1:
        return sp.csr_matrix((n, n))
    if algorithm == "auto" and X.shape[1] <= 16:
        # scipy's cKDTree, on every core, measured 3x faster than scikit-learn's default
        # search for 100k points in 10-D (7.4 s against 22.3 s on this 2-core machine).
        dist, ind = cKDTree(X).query(X, k=k + 1, workers=-1)
    else:
        nn = NearestNeighbors(n_neighbors=k + 1, algorithm=algorithm).fit(X)
        dist, ind = nn.kneighbors(X)
    # Drop each point itself (not simply column 0: duplicates can come first).
    rows = np.repeat(np.arange(n), k + 1)
    cols = ind.ravel()
    d2 = dist.ravel() ** 2
    keep = cols != rows
    # keep exactly k neighbours per row (a row without itself among k + 1 drops its last)
    order = np.cumsum(keep.reshape(n, k + 1), axis=1) <= k
    keep &= order.ravel()
    W = sp.csr_matrix((_weights(d2[keep], weights, gamma), (rows[keep], cols[keep])), shape=(n, n))
    return W.maximum(W.T).tocsr()


def epsilon_graph(
    X, radius: float, *, weights: str = "connectivity", gamma: float | None = None
) -> sp.csr_matrix:
    """Symmetric epsilon-neighbourhood graph: edges between points closer than ``radius``."""
    X = np.asarray(X, dtype=float)
    G = NearestNeighbors(radius=radius).fit(X).radius_neighbors_graph(X, mode="distance")
    G = G.tocoo()
    off = G.row != G.col
    d2 = G.data[off] ** 2
    W = sp.csr_matrix((_weights(d2, weights, gamma), (G.row[off], G.col[off])), shape=G.shape)
    return W.maximum(W.T).tocsr()


def rbf_graph(X, gamma: float = 20.0, Y=None) -> np.ndarray:
    """Dense Gaussian affinities ``exp(-gamma ||x - y||^2)`` (zero diagonal when Y is None)."""
    X = np.asarray(X, dtype=float)
    W = np.exp(-gamma * euclidean_distances(X, X if Y is None else Y, squared=True))
    if Y is None:
        np.fill_diagonal(W, 0.0)
    return W


def affinity_matrix(X, kernel, *, n_neighbors: int = 7, gamma: float = 20.0):
    """The training affinity of ``kernel`` ("knn", "rbf" or a callable), without self-loops."""
    if kernel == "knn":
        return knn_graph(X, n_neighbors)
    if kernel == "rbf":
        return sp.csr_matrix(rbf_graph(X, gamma))
    if callable(kernel):
        W = kernel(X, X)
        W = sp.csr_matrix(W) if not sp.issparse(W) else W.tocsr().astype(float)
        W = W - sp.diags(W.diagonal())
        W.eliminate_zeros()
        return W.tocsr()
    raise ValueError(f"kernel must be 'knn', 'rbf' or a callable; got {kernel!r}.")
