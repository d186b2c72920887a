"""Scaling the hashing pipeline beyond one machine with Dask.

* ``fit`` of :class:`RandomHyperplaneLSH`, :class:`LinearSpectralHashing`,
  :class:`PCAHashing` and :class:`ITQ` accepts a dask array: every statistic they need is a
  sum over rows (means, d x d second moments, ``V^T B`` for ITQ's rotation), computed as
  dask reductions with O(d^2) state; linear spectral hashing takes two passes (the column
  sums, then the degree-normalised Gram matrix).
* ``transform`` / ``encode`` of a dask array return a dask array (``map_blocks`` over row
  blocks).
* :func:`sharded_search` searches codes held as a row-chunked dask array: one exact top-k
  per shard, merged by (distance, id), so the result equals a single :class:`HammingIndex`
  over all codes.

Dask is optional (the ``dask`` extra); nothing here imports it unless a dask array is used.
"""

from __future__ import annotations

import numpy as np

from ._index import HammingIndex, check_ids, check_k, check_n_jobs
from ._scan import MISSING_DISTANCE

__all__ = ["is_dask_array", "sharded_search"]


def is_dask_array(X) -> bool:
    """True for a ``dask.array.Array`` (checked without importing dask)."""
    return type(X).__module__.startswith("dask.") and hasattr(X, "map_blocks")


def _rows_only(X):
    """Rechunk so that every block holds whole rows (all columns)."""
    if len(X.chunks[1]) != 1:
        X = X.rechunk({1: -1})
    return X


def check_dask_input(est, X):
    """Validate a dask array for fitting: 2-D, float, finite (checked lazily, then computed)."""
    import dask.array as da

    if X.ndim != 2:
        raise ValueError(f"Expected a 2-D dask array; got {X.ndim}-D.")
    if X.shape[0] == 0:
        raise ValueError("Found array with 0 sample(s) while a minimum of 1 is required.")
    X = _rows_only(X.astype(np.float64))
    if not bool(da.isfinite(X).all().compute()):
        raise ValueError("Input X contains NaN or infinity.")
    est.n_features_in_ = X.shape[1]
    return X


def pca_moments(X):
    """Mean (d,) and covariance (d, d) of a dask array in one pass."""
    import dask

    n = X.shape[0]
    total, gram = dask.compute(X.sum(0), X.T @ X)
    mean = total / n
    return mean, gram / n - np.outer(mean, mean)


def pca_from_moments(mean, cov, n_components: int):
    """Top principal directions from the moments (shared by the numpy and dask paths)."""
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    order = np.argsort(w)[::-1][:n_components]
    return mean, V[:, order], w[order]


def encode_blocks(est, X, packed: bool):
    """``transform`` (bits) or ``encode`` (packed codes) of a dask array, block by block."""
    X = _rows_only(X)
    width = (est.n_bits + 7) // 8 if packed else est.n_bits
    fn = est.encode if packed else est.transform
    return X.map_blocks(lambda b: fn(b), dtype=np.uint8, chunks=(X.chunks[0], (width,)))


def sharded_search(codes, queries, k: int, *, n_bits: int, ids=None, n_jobs=None):
    """Exact Hamming top-k over codes sharded as a dask array, merged by (distance, id).

    Parameters
    ----------
    codes : dask array of shape (n, ceil(n_bits / 8)), uint8
        Row-chunked codes; each chunk is one shard.
    queries : ndarray of shape (n_queries, ceil(n_bits / 8)), uint8
    k : int
        Clamped to ``n`` as in :meth:`HammingIndex.search`.
    n_bits : int
    ids : dask or numpy array of shape (n,), int64, optional
        Default: the global row numbers.
    n_jobs : int or None, default=None
        Threads of each shard's search (scikit-learn's meaning; ``None`` = 1: the
        parallelism comes from the dask workers).

    Returns
    -------
    D : ndarray of shape (n_queries, min(k, n)), int32
    I : ndarray of shape (n_queries, min(k, n)), int64
    """
    import dask
    import dask.array as da

    k = check_k(k, int(codes.shape[0]))
    n_jobs = check_n_jobs(n_jobs)
    codes = _rows_only(codes)
    if ids is None:
        ids = da.arange(codes.shape[0], chunks=(codes.chunks[0],), dtype=np.int64)
    elif not is_dask_array(ids):
        ids = da.from_array(check_ids(ids, "ids", codes.shape[0]), chunks=(codes.chunks[0],))
    else:
        ids = ids.rechunk((codes.chunks[0],))
    blocks = codes.to_delayed().ravel()
    id_blocks = ids.to_delayed().ravel()

    def shard_topk(block, block_ids):
        index = HammingIndex(n_bits, n_jobs=n_jobs)
        index.add(np.asarray(block), ids=np.asarray(block_ids))
        D, I = index.search(queries, k)
        pad = k - D.shape[1]  # shards smaller than k
        if pad:
            D = np.pad(D, ((0, 0), (0, pad)), constant_values=MISSING_DISTANCE)
            I = np.pad(I, ((0, 0), (0, pad)), constant_values=-1)
        return D, I

    if k == 0:
        m = np.atleast_2d(queries).shape[0]
        return np.empty((m, 0), np.int32), np.empty((m, 0), np.int64)
    parts = dask.compute(
        *[dask.delayed(shard_topk)(b, i) for b, i in zip(blocks, id_blocks, strict=True)]
    )
    D = np.concatenate([p[0] for p in parts], axis=1)
    I = np.concatenate([p[1] for p in parts], axis=1)
    missing = I < 0
    key_i = np.where(missing, np.iinfo(np.int64).max, I)
    order = np.lexsort((key_i, D), axis=1)[:, :k]
    rows = np.arange(D.shape[0])[:, None]
    return D[rows, order], I[rows, order]
