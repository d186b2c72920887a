"""``HashingNearestNeighbors``: encoder + Hamming index + optional exact re-ranking."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.metrics import pairwise_distances
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ._index import HammingIndex
from ._spectral import ITQ

__all__ = ["HashingNearestNeighbors"]


class HashingNearestNeighbors(BaseEstimator):
    """Approximate k-NN: binary codes, Hamming search, exact re-ranking of the best candidates.

    Parameters
    ----------
    encoder : npml binary encoder, default=None
        Any encoder of :mod:`npml.hashing` (cloned and fitted on ``X``); ``None`` means
        ``ITQ(64)`` (capped at n_features bits).
    n_neighbors : int, default=5
    n_candidates : int, default=100
        Hamming candidates re-ranked with ``metric``; 0 returns the Hamming neighbours and
        Hamming distances without re-ranking (then X is not stored).
    metric : str, default="euclidean"
        Any metric of :func:`sklearn.metrics.pairwise_distances`.
    n_threads : int or None, default=None
        Cores for the Hamming search.

    Attributes
    ----------
    encoder_ : fitted encoder
    index_ : HammingIndex
        Codes of the training points, with ids 0..n-1.
    n_features_in_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        "encoder": [None, HasMethods(["fit", "encode"])],
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "n_candidates": [Interval(Integral, 0, None, closed="left")],
        "metric": [
            StrOptions({"euclidean", "cosine", "manhattan", "sqeuclidean", "l1", "l2", "cityblock"})
        ],
        "n_threads": [None, Interval(Integral, 1, None, closed="left")],
    }

    def __init__(
        self, encoder=None, *, n_neighbors=5, n_candidates=100, metric="euclidean", n_threads=None
    ):
        self.encoder = encoder
        self.n_neighbors = n_neighbors
        self.n_candidates = n_candidates
        self.metric = metric
        self.n_threads = n_threads

    def fit(self, X, y=None):
        """Encode and index ``X`` of shape (n_samples, n_features)."""
        self._validate_params()
        X = validate_data(self, X, dtype=np.float64)
        enc = (
            ITQ(min(64, X.shape[1]), random_state=0)
            if self.encoder is None
            else clone(self.encoder)
        )
        self.encoder_ = enc.fit(X)
        self.index_ = HammingIndex(self.encoder_.n_bits, n_threads=self.n_threads)
        self.index_.add(self.encoder_.encode(X))
        self._X = X if self.n_candidates else None
        return self

    def kneighbors(self, X=None, n_neighbors=None, return_distance=True):
        """Approximate neighbours of each query (scikit-learn's ``kneighbors`` interface).

        Parameters
        ----------
        X : array-like of shape (n_queries, n_features) or None
            ``None`` queries the training points themselves (each is its own first match).
        n_neighbors : int or None
        return_distance : bool, default=True

        Returns
        -------
        dist : ndarray of shape (n_queries, n_neighbors), float
            ``metric`` distances after re-ranking, or Hamming distances without it.
        ind : ndarray of shape (n_queries, n_neighbors), int64
            Training indices (-1 where fewer exist).
        """
        check_is_fitted(self)
        k = self.n_neighbors if n_neighbors is None else n_neighbors
        if not isinstance(k, Integral) or k <= 0:
            raise ValueError(f"n_neighbors must be a positive integer; got {k!r}.")
        Q = self._X if X is None and self._X is not None else X
        if Q is None:
            raise ValueError("kneighbors(X=None) needs n_candidates > 0 (the stored X).")
        Q = validate_data(self, Q, dtype=np.float64, reset=False)
        n_cand = max(k, self.n_candidates) if self.n_candidates else k
        D, I = self.index_.search(self.encoder_.encode(Q), n_cand)
        if not self.n_candidates:
            dist, ind = D[:, :k].astype(float), I[:, :k]
        else:
            dist, ind = self._rerank(Q, I, k)
        return (dist, ind) if return_distance else ind

    def _rerank(self, Q, I, k):
        m = Q.shape[0]
        dist = np.full((m, k), np.inf)
        ind = np.full((m, k), -1, dtype=np.int64)
        for j in range(m):
            cand = I[j][I[j] >= 0]
            if cand.size == 0:
                continue
            d = pairwise_distances(Q[j : j + 1], self._X[cand], metric=self.metric)[0]
            order = np.lexsort((cand, d))[:k]  # ties by smaller index
            dist[j, : order.size] = d[order]
            ind[j, : order.size] = cand[order]
        return dist, ind
