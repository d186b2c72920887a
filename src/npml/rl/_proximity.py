"""Proximity graphs for §2.5.1's Laplacian sparsification: k-NN and extended SIG.

The report builds the importance graph of the dictionary two ways: k nearest neighbours, and
the *extended sphere of influence graph* (eSIG).  The sphere of influence graph (Toussaint
1980) joins two points when their nearest-neighbour balls intersect,
``|x_i - x_j| <= r_i + r_j`` with ``r_i`` the distance from ``x_i`` to its nearest neighbour;
it adapts to the local density (no k to tune, no epsilon) and contains the nearest-neighbour
graph.  npml's reading of "extended" is the k-th order SIG: ``r_i`` is the distance to the
k-th nearest neighbour (k = 1 is the SIG itself), which thickens the graph where points are
sparse.  The papers' exact construction is not public; the page says which one was used.
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_option

__all__ = ["proximity_graph"]


def proximity_graph(X, kind: str = "knn", n_neighbors: int = 5) -> np.ndarray:
    """Symmetric adjacency (no self-loops) of the k-NN graph or the k-th order SIG.

    Parameters
    ----------
    X : array-like of shape (n, d)
    kind : {"knn", "esig"}, default="knn"
        ``"knn"``: i ~ j when either is among the other's ``n_neighbors`` nearest.
        ``"esig"``: i ~ j when ``|x_i - x_j| <= r_i + r_j``, ``r_i`` the distance from
        ``x_i`` to its ``n_neighbors``-th nearest neighbour.
    n_neighbors : int, default=5

    Returns
    -------
    adjacency : ndarray of bool, shape (n, n)
    """
    X = check_array_arg(X, "X", ndim=2)
    kind = check_option(kind, "kind", ("knn", "esig"))
    n = X.shape[0]
    k = min(check_int_arg(n_neighbors, "n_neighbors", low=1), max(n - 1, 0))
    adj = np.zeros((n, n), dtype=bool)
    if k == 0:
        return adj
    d2 = np.square(X[:, None, :] - X[None, :, :]).sum(-1)
    np.fill_diagonal(d2, np.inf)
    nbr = np.argpartition(d2, k - 1, axis=1)[:, :k]
    if kind == "knn":
        adj[np.repeat(np.arange(n), k), nbr.ravel()] = True
        adj |= adj.T
    else:
        r = np.sqrt(np.take_along_axis(d2, nbr, 1).max(1))
        adj = np.sqrt(d2) <= r[:, None] + r[None, :]
    np.fill_diagonal(adj, False)
    return adj
