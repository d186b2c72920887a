"""``HashingNearestNeighbors``: encoder + Hamming index + optional exact re-ranking."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils._sklearn_compat import HasMethods, Interval, StrOptions
from ._index import HammingIndex, check_n_jobs, jobs_from_deprecated
from ._multi_index import HammingMultiIndex
from ._scan import resolve_n_jobs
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
        Hamming candidates re-ranked with ``metric`` (at least ``n_neighbors``, at most the
        training set); 0 returns the Hamming neighbours and Hamming distances without
        re-ranking (then X is not stored).
    metric : {"euclidean", "sqeuclidean", "manhattan", "cosine"} (or the aliases "l2", "l1",
        "cityblock"), default="euclidean"
        Metric of the exact re-ranking.
    index : {"flat", "multi-index"}, default="flat"
        The exact Hamming search: :class:`HammingIndex` (a scan) or
        :class:`HammingMultiIndex` (multi-index hashing: the same candidates, sub-linear
        where neighbours are near).
    n_jobs : int or None, default=None
        Threads of the Hamming search, with scikit-learn's meaning (``None``: 1 unless in a
        ``joblib.parallel_config`` context; ``-1``: all cores).
    n_threads : int or None
        Deprecated alias of ``n_jobs`` (``n_threads=None`` meant all cores).

    Attributes
    ----------
    encoder_ : fitted encoder
    index_ : HammingIndex or HammingMultiIndex
        Codes of the training points, with ids 0..n-1.
    n_features_in_ : int
    n_samples_fit_ : int
    X_train_ : ndarray of shape (n_samples_fit_, n_features) or None
        The training points, kept for the exact re-ranking (None when ``n_candidates=0``).
    """

    _parameter_constraints: ClassVar[dict] = {
        "encoder": [None, HasMethods(["fit", "encode"])],
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "n_candidates": [Interval(Integral, 0, None, closed="left")],
        "metric": [
            StrOptions({"euclidean", "cosine", "manhattan", "sqeuclidean", "l1", "l2", "cityblock"})
        ],
        "index": [StrOptions({"flat", "multi-index"})],
        "n_jobs": [None, Integral],
        "n_threads": [None, Interval(Integral, 1, None, closed="left"), StrOptions({"deprecated"})],
    }

    def __init__(
        self,
        encoder=None,
        *,
        n_neighbors=5,
        n_candidates=100,
        metric="euclidean",
        index="flat",
        n_jobs=None,
        n_threads="deprecated",
    ):
        self.encoder = encoder
        self.n_neighbors = n_neighbors
        self.n_candidates = n_candidates
        self.metric = metric
        self.index = index
        self.n_jobs = n_jobs
        self.n_threads = n_threads

    def _n_jobs(self):
        return check_n_jobs(
            jobs_from_deprecated(self.n_jobs, self.n_threads, type(self).__name__, stacklevel=4)
        )

    def fit(self, X, y=None):
        """Encode and index ``X`` of shape (n_samples, n_features)."""
        self._validate_params()
        n_jobs = self._n_jobs()
        X = validate_data(self, X, dtype=np.float64)
        enc = (
            ITQ(min(64, X.shape[1]), random_state=0)
            if self.encoder is None
            else clone(self.encoder)
        )
        encoder = enc.fit(X)
        cls = HammingMultiIndex if self.index == "multi-index" else HammingIndex
        index = cls(encoder.n_bits, n_jobs=n_jobs)
        index.add(encoder.encode(X))
        self.encoder_, self.index_ = encoder, index
        self.n_samples_fit_ = X.shape[0]
        self.X_train_ = X if self.n_candidates else None
        return self

    def kneighbors(self, X=None, n_neighbors=None, return_distance=True):
        """Approximate neighbours of each query (scikit-learn's ``kneighbors`` interface).

        Parameters
        ----------
        X : array-like of shape (n_queries, n_features) or None
            ``None`` queries the training points themselves, each point excluded from its
            own neighbours (as scikit-learn does).
        n_neighbors : int or None
            At most ``n_samples_fit_`` (``n_samples_fit_ - 1`` with ``X=None``).
        return_distance : bool, default=True

        Returns
        -------
        dist : ndarray of shape (n_queries, n_neighbors), float
            ``metric`` distances after re-ranking, or Hamming distances without it.
        ind : ndarray of shape (n_queries, n_neighbors), int64
            Training indices.
        """
        check_is_fitted(self)
        k = self.n_neighbors if n_neighbors is None else n_neighbors
        if isinstance(k, bool) or not isinstance(k, Integral) or k <= 0:
            raise ValueError(f"n_neighbors must be a positive integer; got {k!r}.")
        k = int(k)
        n_fit = self.n_samples_fit_
        query_is_train = X is None
        if k + query_is_train > n_fit:
            bound = (
                "n_samples_fit - 1 (X=None excludes each point)"
                if query_is_train
                else ("n_samples_fit")
            )
            raise ValueError(
                f"Expected n_neighbors <= {bound}, but n_neighbors = {k}, n_samples_fit = {n_fit}."
            )
        n_threads = resolve_n_jobs(self._n_jobs())
        if query_is_train:
            Q = self.X_train_
            codes = self.index_.reconstruct(np.arange(n_fit))
        else:
            Q = validate_data(self, X, dtype=np.float64, reset=False)
            codes = self.encoder_.encode(Q)
        kq = k + query_is_train  # one more, to drop the point itself
        n_cand = min(max(kq, self.n_candidates), n_fit) if self.n_candidates else kq
        D, I = self.index_._search(self.index_._words(codes, "queries"), n_cand, n_threads)
        if self.n_candidates:
            dist, ind = self._rerank(Q, I, kq)
        else:
            dist, ind = D.astype(float), I
        if query_is_train:
            dist, ind = _drop_self(dist, ind, k)
        return (dist, ind) if return_distance else ind

    def _rerank(self, Q, I, k):
        """Exact distances to the Hamming candidates, vectorised over blocks of queries."""
        m, r = I.shape
        dist = np.full((m, k), np.inf)
        ind = np.full((m, k), -1, dtype=np.int64)
        block = max(1, 4_000_000 // max(1, r * Q.shape[1]))
        for j0 in range(0, m, block):
            cand = I[j0 : j0 + block]
            valid = cand >= 0
            C = self.X_train_[np.where(valid, cand, 0)]  # (b, r, d)
            q = Q[j0 : j0 + block, None, :]
            # distances in units of an exact power of two: the same numbers, without
            # overflow (or underflow) for data of extreme scale (near 1e300)
            unit = _power_of_two(max(_max_abs(C), _max_abs(q)))
            C, q = C / unit, q / unit
            if self.metric in ("euclidean", "l2", "sqeuclidean"):
                d = np.einsum("brd,brd->br", C - q, C - q)
                if self.metric != "sqeuclidean":
                    d = np.sqrt(d) * unit
                else:
                    with np.errstate(over="ignore"):
                        d = d * unit * unit
                    if not np.all(np.isfinite(d[valid])):
                        raise ValueError(
                            "squared distances of X overflow float64; use "
                            "metric='euclidean' or rescale X."
                        )
            elif self.metric in ("manhattan", "l1", "cityblock"):
                d = np.abs(C - q).sum(2) * unit
            else:  # cosine (scale-free)
                num = np.einsum("brd,bd->br", C, q[:, 0, :])
                den = np.linalg.norm(C, axis=2) * np.linalg.norm(q[:, 0, :], axis=1)[:, None]
                d = 1.0 - num / np.where(den > 0, den, 1.0)
            d = np.where(valid, d, np.inf)
            # lexicographic (distance, index) order: ties by the smaller index
            order = np.lexsort((np.where(valid, cand, np.iinfo(np.int64).max), d), axis=1)
            order = order[:, :k]
            rows = np.arange(cand.shape[0])[:, None]
            got = min(k, r)
            dist[j0 : j0 + block, :got] = d[rows, order]
            ind[j0 : j0 + block, :got] = np.where(valid[rows, order], cand[rows, order], -1)
        return dist, ind


def _max_abs(A: np.ndarray) -> float:
    return float(np.max(np.abs(A))) if A.size else 0.0


def _power_of_two(x: float) -> float:
    """The power of two at or above ``x`` (1 for 0): dividing by it is exact."""
    return float(2.0 ** np.ceil(np.log2(x))) if x > 0 and np.isfinite(x) else 1.0


def _drop_self(dist: np.ndarray, ind: np.ndarray, k: int):
    """Remove each query's own index from its row (or the last column where it is absent)."""
    m = ind.shape[0]
    own = ind == np.arange(m)[:, None]
    # a point always matches itself at distance 0, but equal codes may crowd it out
    missing = ~own.any(axis=1)
    own[missing, -1] = True
    keep = ~own
    return dist[keep].reshape(m, -1)[:, :k], ind[keep].reshape(m, -1)[:, :k]
