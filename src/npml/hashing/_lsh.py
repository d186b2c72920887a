"""Random-hyperplane LSH (Charikar 2002) and kernelised LSH (Kulis & Grauman 2009), with the
pre-image variant of report §5.1 (Bodó & Csató 2012)."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.gaussian_process.kernels import RBF, Kernel
from sklearn.utils._param_validation import Interval

from ..kernels import median_pairwise_distance
from ._base import BaseBinaryEncoder

__all__ = ["KernelLSH", "RandomHyperplaneLSH"]


class RandomHyperplaneLSH(BaseBinaryEncoder):
    """Random-hyperplane LSH: bit = [r^T x >= 0] with r ~ N(0, I) (Charikar 2002).

    Two points at angle theta collide on a bit with probability 1 - theta / pi.

    Parameters
    ----------
    n_bits : int
        Code length.
    center : bool, default=False
        Subtract the training mean first (hyperplanes through the data's centre rather than
        the origin; useful for non-negative data).  ``False`` is Charikar's scheme.
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    hyperplanes_ : ndarray of shape (n_features, n_bits)
    mean_ : ndarray of shape (n_features,)
        Zero unless ``center=True``.
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")],
        "center": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(self, n_bits=64, *, center=False, random_state=None):
        self.n_bits = n_bits
        self.center = center
        self.random_state = random_state

    def _fit(self, X, rng):
        self.mean_ = X.mean(0) if self.center else np.zeros(X.shape[1])
        self.hyperplanes_ = rng.standard_normal((X.shape[1], self.n_bits))

    def _fit_dask(self, X, rng):
        self.mean_ = X.mean(0).compute() if self.center else np.zeros(X.shape[1])
        self.hyperplanes_ = rng.standard_normal((X.shape[1], self.n_bits))

    def _project(self, X):
        return (X - self.mean_) @ self.hyperplanes_


class KernelLSH(BaseBinaryEncoder):
    """Kernelised LSH (Kulis & Grauman 2009), optionally with pre-images (report §5.1).

    **KLSH.** From a sample ``x_1..x_p`` with centred kernel matrix ``K``, a random direction
    in feature space is built by the central limit theorem as the whitened mean of ``t``
    sampled feature vectors; with ``e_S`` the indicator of a random subset ``S`` of size t,
    its coefficients are ``w = K^{-1/2} e_S`` (negative eigenvalues of K set to 0), and the
    bit is ``sign(sum_j w_j k~(x, x_j))`` with ``k~`` the centred kernel.  Encoding costs p
    kernel evaluations per point.

    **Pre-images (``preimage=True``).** The random feature-space vector
    ``r = sum_j w_j phi(x_j)`` is replaced by the image ``phi(z)`` of one input-space point.
    The report's formula for the pre-image's j-th coordinate is
    ``(1/sqrt t) X_j K^{-3/2} sum_{k in S} k_{x_k}``; since ``sum_{k in S} k_{x_k} = K e_S``,
    that is ``z = (1/sqrt t) X^T K^{-1/2} e_S = (1/sqrt t) X^T w``: the same weights applied to
    the sample points, so it costs nothing beyond KLSH's own fit.  For the linear kernel this
    is exact (``<phi(x), r> = x^T X^T w``).  The bit then becomes
    ``[k(x, z) >= b]``: ``<phi(x), r>`` is compared with the centre's projection in KLSH, and
    here the threshold ``b`` is the median of ``k(x_j, z)`` over the sample, which also keeps
    the bits balanced.  Encoding costs **one kernel evaluation per bit** instead of p.

    Parameters
    ----------
    n_bits : int
        Code length.
    kernel : sklearn kernel, default=None
        ``None``: ``RBF`` with the median pairwise distance of the sample as length scale.
    n_samples : int, default=300
        Sample size p (capped at n_samples of the data).
    subset_size : int or None, default=None
        Subset size t; ``None`` means ``min(p // 4, 30)`` as in the reference code.
    preimage : bool, default=False
        Encode with pre-images (one kernel evaluation per bit).
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    kernel_ : Kernel
    sample_ : ndarray of shape (p, n_features)
    weights_ : ndarray of shape (p, n_bits)
        The coefficients w of each bit.
    preimages_ : ndarray of shape (n_bits, n_features)
        Pre-images z (only with ``preimage=True``).
    thresholds_ : ndarray of shape (n_bits,)
        Pre-image thresholds b (only with ``preimage=True``).
    kernel_evaluations_per_point_ : int
        p for KLSH, n_bits with pre-images.

    References
    ----------
    B. Kulis and K. Grauman. Kernelized locality-sensitive hashing for scalable image
    search. ICCV 2009.  Z. Bodó and L. Csató. Kernel LSH using pre-images. IJCNN 2012.
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")],
        "kernel": [None, Kernel],
        "n_samples": [Interval(Integral, 2, None, closed="left")],
        "subset_size": [None, Interval(Integral, 1, None, closed="left")],
        "preimage": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        n_bits=64,
        *,
        kernel=None,
        n_samples=300,
        subset_size=None,
        preimage=False,
        random_state=None,
    ):
        self.n_bits = n_bits
        self.kernel = kernel
        self.n_samples = n_samples
        self.subset_size = subset_size
        self.preimage = preimage
        self.random_state = random_state

    def _fit(self, X, rng):
        p = min(self.n_samples, X.shape[0])
        if p < 2:
            raise ValueError(f"KernelLSH needs at least 2 samples; got {X.shape[0]} sample.")
        idx = rng.choice(X.shape[0], size=p, replace=False)
        S = X[idx]
        if self.kernel is None:
            self.kernel_ = RBF(median_pairwise_distance(S))
        else:
            self.kernel_ = self.kernel
        K = self.kernel_(S)
        self._col_mean = K.mean(0)
        self._all_mean = K.mean()
        Kc = K - self._col_mean[None, :] - self._col_mean[:, None] + self._all_mean
        w, V = np.linalg.eigh(0.5 * (Kc + Kc.T))
        keep = w > 1e-10 * max(w.max(), 1e-300)
        inv_sqrt = (V[:, keep] / np.sqrt(w[keep])) @ V[:, keep].T
        t = self.subset_size or max(1, min(p // 4, 30))
        t = min(t, p)
        E = np.zeros((p, self.n_bits))
        for b in range(self.n_bits):
            E[rng.choice(p, size=t, replace=False), b] = 1.0
        self.sample_ = S
        self.weights_ = inv_sqrt @ E
        self.subset_size_ = t
        if self.preimage:
            self.preimages_ = (self.weights_.T @ S) / np.sqrt(t)
            self.thresholds_ = np.median(self.kernel_(S, self.preimages_), axis=0)
            self.kernel_evaluations_per_point_ = self.n_bits
        else:
            self.kernel_evaluations_per_point_ = p

    def _project(self, X):
        if self.preimage:
            return self.kernel_(X, self.preimages_) - self.thresholds_
        Kx = self.kernel_(X, self.sample_)
        Kx = Kx - Kx.mean(1, keepdims=True) - self._col_mean[None, :] + self._all_mean
        return Kx @ self.weights_
