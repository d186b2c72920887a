"""Spectral hashing (Weiss et al. 2008), linear spectral hashing (report §5.2, Algorithm 1),
PCA hashing and iterative quantisation (Gong & Lazebnik 2011)."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np

from ..utils._sklearn_compat import Interval, StrOptions
from ._base import BaseBinaryEncoder, affine_scores
from ._dask import pca_moments

__all__ = ["ITQ", "LinearSpectralHashing", "PCAHashing", "SpectralHashing"]


def top_eigh(M: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k largest eigenpairs of the symmetric matrix M, in decreasing order.

    Only the wanted eigenvectors are computed (LAPACK ``syevr``) when k is small against
    the dimension.  Each eigenvector's sign is fixed (its largest-magnitude entry positive),
    so the result does not depend on the LAPACK driver.

    Returns
    -------
    w : ndarray of shape (k,)
    V : ndarray of shape (d, k)
    """
    from scipy.linalg import eigh

    M = 0.5 * (M + M.T)
    d = M.shape[0]
    k = min(k, d)
    if 4 * k < d:
        w, V = eigh(M, subset_by_index=[d - k, d - 1], driver="evr")
    else:
        w, V = np.linalg.eigh(M)
        w, V = w[d - k :], V[:, d - k :]
    w, V = w[::-1], V[:, ::-1]
    signs = np.sign(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])])
    signs[signs == 0] = 1.0
    return w, V * signs


def _pca_from_moments(mean, cov, n_components: int):
    w, V = top_eigh(cov, n_components)
    return mean, V, w


def _pca(X: np.ndarray, n_components: int):
    # The same moment formulas as the dask path, so both give the same projections.
    n = X.shape[0]
    mean = X.sum(0) / n
    cov = (X.T @ X) / n - np.outer(mean, mean)
    return _pca_from_moments(mean, cov, n_components)


def _pca_dask(X, n_components: int):
    mean, cov = pca_moments(X)
    return _pca_from_moments(mean, cov, n_components)


class PCAHashing(BaseBinaryEncoder):
    """PCA hashing: the signs of the top ``n_bits`` centred principal projections.

    Attributes
    ----------
    mean_ : ndarray of shape (n_features,)
    components_ : ndarray of shape (n_features, n_bits)
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")]
    }

    def __init__(self, n_bits=32):
        self.n_bits = n_bits

    def _max_bits(self, n_samples, n_features):
        return n_features

    def _fit(self, X, rng):
        self.mean_, self.components_, _ = _pca(X, self.n_bits)

    def _fit_dask(self, X, rng):
        self.mean_, self.components_, _ = _pca_dask(X, self.n_bits)

    def _project(self, X):
        return affine_scores(X, self.mean_, self.components_)


class ITQ(BaseBinaryEncoder):
    """Iterative quantisation (Gong & Lazebnik 2011): PCA, then a learned rotation.

    Alternates ``B = sign(V R)`` and the orthogonal Procrustes update of R (from the SVD of
    ``V^T B``) to minimise the quantisation loss ``||B - V R||_F``.

    Parameters
    ----------
    n_bits : int
    n_iter : int, default=50
    random_state : int, RandomState instance or None, default=None
        Seeds the initial random rotation.

    Attributes
    ----------
    mean_, components_ : as in PCAHashing
    rotation_ : ndarray of shape (n_bits, n_bits)
    quantization_loss_ : list of float
        ``||B - V R||_F^2 / n`` after each iteration (non-increasing).
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")],
        "n_iter": [Interval(Integral, 0, None, closed="left")],
        "random_state": ["random_state"],
    }

    def __init__(self, n_bits=32, *, n_iter=50, random_state=None):
        self.n_bits = n_bits
        self.n_iter = n_iter
        self.random_state = random_state

    def _max_bits(self, n_samples, n_features):
        return n_features

    def _fit(self, X, rng):
        self.mean_, self.components_, _ = _pca(X, self.n_bits)
        V = (X - self.mean_) @ self.components_
        self._iterate(V, rng, lambda *arrays: arrays)

    def _fit_dask(self, X, rng):
        import dask

        self.mean_, self.components_, _ = _pca_dask(X, self.n_bits)
        V = ((X - self.mean_) @ self.components_).persist()
        self._iterate(V, rng, dask.compute)

    def _iterate(self, V, rng, compute):
        """Alternate B = sign(V R) and the Procrustes update; ``compute`` evaluates sums."""
        R, _ = np.linalg.qr(rng.standard_normal((self.n_bits, self.n_bits)))
        losses = []
        n = V.shape[0]
        (sq_norm,) = compute((V**2).sum())
        in_memory = isinstance(V, np.ndarray)
        if in_memory:
            V = np.ascontiguousarray(V)
            VR = np.empty((n, self.n_bits))  # buffers reused: nothing of size n allocated
            signs, previous = np.empty(VR.shape, bool), np.empty(VR.shape, bool)
            VtB = None
        for it in range(self.n_iter):
            if in_memory:
                np.matmul(V, R, out=VR)
                np.greater_equal(VR, 0.0, out=signs)
                VtB = self._update_vtb(V, VR, signs, previous, VtB, it)
                signs, previous = previous, signs
            else:
                B_lazy = ((V @ R) >= 0) * 2.0 - 1.0
                (VtB,) = compute(V.T @ B_lazy)
                VtB = np.asarray(VtB)
            U, _, Wt = np.linalg.svd(VtB)
            R = U @ Wt
            # ||B - V R||^2 = ||B||^2 + ||V||^2 - 2 tr(R^T V^T B) for orthogonal R: no second
            # pass over the data (B has n * n_bits entries of +-1)
            loss = n * self.n_bits + float(sq_norm) - 2.0 * float(np.sum(VtB * R))
            losses.append(max(loss, 0.0) / n)
        self.rotation_ = R
        self.quantization_loss_ = losses

    @staticmethod
    def _update_vtb(V, VR, signs, previous, VtB, it):
        """``V^T B`` for ``B = +-1 where signs``, updated from the last iteration's.

        Once few signs flip (ITQ converges within a few iterations), ``V^T B`` changes by
        ``2 sum_{flipped (i, j)} (+-1) V[i] e_j^T``: a sparse product instead of an n x b x b
        one.  Every 10th iteration (and whenever many signs flip) it is recomputed in full,
        so round-off cannot build up.
        """
        if VtB is not None and it % 10:
            flip = np.not_equal(signs, previous, out=previous)
            rows, cols = np.nonzero(flip)
            if rows.size <= 0.02 * flip.size:
                from scipy.sparse import csr_matrix

                step = np.where(signs[rows, cols], 2.0, -2.0)
                delta = csr_matrix((step, (cols, rows)), shape=(VR.shape[1], VR.shape[0]))
                return VtB + (delta @ V).T
        VR += 0.0  # -0.0 -> +0.0, so that copysign gives +1 exactly where VR >= 0
        np.copysign(1.0, VR, out=VR)  # VR now holds B
        return V.T @ VR

    def _project(self, X):
        return affine_scores(X, self.mean_, self.components_ @ self.rotation_)


class SpectralHashing(BaseBinaryEncoder):
    """Spectral hashing (Weiss, Torralba & Fergus 2008).

    PCA, a bounding box per principal direction, and the analytical eigenfunctions of the
    1-D Laplacian on each interval, ``sin(pi/2 + m pi (y - a) / (b - a))``; the ``n_bits``
    modes with the smallest eigenvalues (``(m / (b - a))^2``, m >= 1) give the bits.

    Attributes
    ----------
    mean_, components_ : PCA of the data (up to ``min(n_bits, n_features)`` components)
    mins_, maxs_ : ndarray of shape (n_components,)
        The bounding box.
    modes_ : ndarray of shape (n_bits, 2), int
        ``(component, m)`` of each bit.
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")]
    }

    def __init__(self, n_bits=32):
        self.n_bits = n_bits

    def _fit(self, X, rng):
        n_pc = min(self.n_bits, X.shape[1])
        self.mean_, self.components_, _ = _pca(X, n_pc)
        Y = (X - self.mean_) @ self.components_
        eps = 1e-10
        self.mins_ = Y.min(0) - eps
        self.maxs_ = Y.max(0) + eps
        ranges = self.maxs_ - self.mins_
        # every (component c, mode m) with its eigenvalue (m / range_c)^2; the n_bits smallest,
        # ties by (c, m) as a sort of (value, c, m) tuples would break them
        c, m = np.meshgrid(np.arange(n_pc), np.arange(1, self.n_bits + 1), indexing="ij")
        c, m = c.ravel(), m.ravel()
        value = (m / ranges[c]) ** 2
        order = np.lexsort((m, c, value))[: self.n_bits]
        self.modes_ = np.column_stack([c[order], m[order]]).astype(int)

    def _project(self, X):
        Y = affine_scores(X, self.mean_, self.components_)
        c, m = self.modes_[:, 0], self.modes_[:, 1]
        omega = m * np.pi / (self.maxs_[c] - self.mins_[c])
        with np.errstate(over="ignore", invalid="ignore"):
            phase = np.pi / 2 + omega * (Y[:, c] - self.mins_[c])
        if not np.all(np.isfinite(phase)):
            row = int(np.argwhere(~np.isfinite(phase))[0, 0])
            raise ValueError(
                f"X row {row} lies too far outside the training data's bounding box for "
                "spectral hashing's sinusoids to be evaluated (its principal coordinates "
                "overflow); rescale X like the training data."
            )
        return np.sin(phase)


class LinearSpectralHashing(BaseBinaryEncoder):
    """Linear spectral hashing (report §5.2, Algorithm 1; Bodó & Csató 2013, 2014).

    With data rows x_i, affinities ``W = X X^T`` and degrees ``d_i = x_i^T sum_j x_j``
    (``D = diag(X^T X 1)`` in the report's column notation), the n x n normalised affinity
    ``D^{-1/2} X X^T D^{-1/2}`` and the d x d matrix ``X^T D^{-1} X`` share their non-zero
    eigenvalues, so training is O(n d^2).  The top eigenvector (eigenvalue 1, the degree
    vector) is trivial and dropped; eigenvectors ``u_2 .. u_{r+1}`` of ``X^T D^{-1} X`` give
    linear codes ``f_i(x) = x^T u_i``, whose signs on the training points are exactly the
    signs of the spectral-clustering eigenvectors (``X u_i = sqrt(e_i) D^{1/2} v_i``).

    The degrees must be positive (true for non-negative features such as tf-idf or pixels).

    Parameters
    ----------
    n_bits : int
        At most n_features - 1.
    shift : {"error", "min"}, default="error"
        Data whose degrees are not all positive: ``"error"`` refuses it with a clear message;
        ``"min"`` subtracts each feature's training minimum less a small margin (0.1% of the
        feature's range + 0.001; learned at fit, applied at transform), so that every
        training feature is positive.

    Attributes
    ----------
    projections_ : ndarray of shape (n_features, n_bits)
        ``u_2 .. u_{n_bits+1}``.
    eigenvalues_ : ndarray of shape (n_bits + 1,)
        Including the trivial top eigenvalue (1 up to round-off).
    offset_ : ndarray of shape (n_features,)
        The shift subtracted before projecting (zeros with ``shift="error"``).
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")],
        "shift": [StrOptions({"error", "min"})],
    }

    def __init__(self, n_bits=32, *, shift="error"):
        self.n_bits = n_bits
        self.shift = shift

    def _max_bits(self, n_samples, n_features):
        return n_features - 1

    def _fit(self, X, rng):
        if self.shift == "min":
            # A margin below the minimum keeps every shifted row strictly positive, so no
            # degree is 0 (a row at the minimum of every feature would have degree 0).
            lo, hi = X.min(0), X.max(0)
            self.offset_ = lo - 1e-3 * (hi - lo + 1.0)
        else:
            self.offset_ = np.zeros(X.shape[1])
        Z = X - self.offset_
        total = Z.sum(0)
        M = _degree_normalised_gram(Z, total)
        self._set_eigen(M)

    def _fit_dask(self, X, rng):
        import dask

        if self.shift == "min":
            lo, hi = dask.compute(X.min(0), X.max(0))
            self.offset_ = lo - 1e-3 * (hi - lo + 1.0)
        else:
            self.offset_ = np.zeros(X.shape[1])
        Z = X - self.offset_
        total = Z.sum(0).compute()  # pass 1
        deg = Z @ total
        bad, M = dask.compute((deg <= 0).sum(), Z.T @ (Z / deg[:, None]))  # pass 2
        if bad:
            _degree_normalised_gram(np.zeros((1, 1)), np.zeros(1))  # raises the clear error
        self._set_eigen(M)

    def _set_eigen(self, M):
        w, U = top_eigh(M, self.n_bits + 1)
        self.eigenvalues_ = w
        self.projections_ = U[:, 1:]

    def _project(self, X):
        return affine_scores(X, self.offset_, self.projections_)


def _degree_normalised_gram(Z: np.ndarray, total: np.ndarray) -> np.ndarray:
    """``Z^T D^{-1} Z`` with degrees ``Z @ total``; refuses non-positive degrees."""
    deg = Z @ total
    if np.any(deg <= 0):
        bad = int(np.sum(deg <= 0))
        raise ValueError(
            f"linear spectral hashing needs positive degrees x_i . sum_j x_j, but {bad} "
            "sample(s) have degree <= 0 (the features are not non-negative). Use non-negative "
            "features (e.g. MinMaxScaler) or LinearSpectralHashing(shift='min')."
        )
    return Z.T @ (Z / deg[:, None])
