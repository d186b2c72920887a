"""Random-hyperplane LSH (Charikar 2002) and kernelised LSH (Kulis & Grauman 2009), with the
pre-image variants of report §5.1 (Bodó & Csató 2012)."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.gaussian_process.kernels import RBF, Kernel

from ..kernels import median_pairwise_distance
from ..utils._sklearn_compat import Interval, StrOptions
from ._base import BaseBinaryEncoder, affine_scores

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
        return affine_scores(X, self.mean_, self.hyperplanes_)


def kernel_matrix(kernel: Kernel, X: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``kernel(X, Y)``; an ``RBF`` is evaluated through BLAS.

    ``RBF.__call__`` computes distances with ``cdist`` (plain loops), several times slower
    than the expansion ``|x|^2 + |y|^2 - 2 x.y`` (one matrix product) on large batches; the
    values agree to round-off.  Any other kernel (subclasses of RBF included) is called as
    it is.
    """
    if type(kernel) is not RBF:
        return kernel(X, Y)
    inv = 1.0 / np.asarray(kernel.length_scale, dtype=float)
    if inv.ndim == 0:  # isotropic: scale the small factor only, not a copy of X
        Xs, Ys = X, (X if Y is None else Y)
        c = float(inv) ** 2
    else:
        Xs = X * inv
        Ys = Xs if Y is None else Y * inv
        c = 1.0
    xx = np.einsum("ij,ij->i", Xs, Xs) * c
    yy = xx if Y is None else np.einsum("ij,ij->i", Ys, Ys) * c
    D = Xs @ (Ys.T * (-2.0 * c))
    D += xx[:, None]
    D += yy[None, :]
    np.maximum(D, 0.0, out=D)  # round-off can make a squared distance slightly negative
    if Y is None:
        np.fill_diagonal(D, 0.0)
    D *= -0.5
    np.exp(D, out=D)
    # rows whose squared norm overflows (the expansion gives inf - inf) are left to RBF
    # itself, whose direct distances are inf there (kernel value 0)
    far = ~(xx < 1e300)
    if far.any():
        D[far] = kernel(X[far], X if Y is None else Y)
    return D


class KernelLSH(BaseBinaryEncoder):
    """Kernelised LSH (Kulis & Grauman 2009), optionally with pre-images (report §5.1).

    **KLSH.** From a sample ``x_1..x_p`` with centred kernel matrix ``K``, a random direction
    in feature space is built by the central limit theorem as the whitened mean of ``t``
    sampled feature vectors; with ``e_S`` the indicator of a random subset ``S`` of size t,
    its coefficients are ``w = K^{-1/2} e_S`` (negative and null eigenvalues of K dropped),
    and the bit is ``sign(sum_j w_j k~(x, x_j))`` with ``k~`` the centred kernel.  Encoding
    costs p kernel evaluations per point.

    **Pre-images** replace the feature-space vector ``r = sum_j w_j phi(x_j)`` of each bit by
    the image ``phi(z)`` of one input-space point and the bit by ``[k(x, z) >= b]``, with
    ``b`` the median of ``k(x_j, z)`` over the sample (balanced bits).  Encoding then costs
    **one kernel evaluation per bit** instead of p.  Two pre-images are implemented:

    ``preimage="literal"`` -- the report's formula as printed,
    ``z_j = (1/sqrt t) X_j K^{-3/2} sum_{k in S} k_{x_k}``, with K the centred matrix of KLSH
    itself.  Since ``sum_{k in S} k_{x_k} = K e_S``, this is ``z = X^T w / sqrt t``.  Because
    K is centred, ``sum_j w_j = 0``: z is a zero-sum combination of the sample, i.e. a
    *direction* (for a linear kernel on centred data it is the exact image of r), and used as
    a point it lies near the origin, whatever the data's location.  For a stationary kernel
    the bit ``[k(x, z) >= b]`` is the ball ``|x - z| <= rho``, so on data away from the
    origin the balls are nearly concentric and the bits redundant (retrieval collapses), and
    translating the data changes the codes.  Kept for the reproduction.

    ``preimage="anchored"`` (also ``preimage=True``, the default pre-image) -- the same
    direction ``d = X^T w / sqrt t``, anchored at the sample mean: ``z = mean + g d``.  The
    one free number g (how far along d the pre-image lies, which the zero-sum formula leaves
    undetermined) is chosen per bit on a grid of powers of two around the data's spread, as
    the one whose ball bit agrees best with the KLSH bit it replaces on the sample (kernel
    values that underflow, which would make the bit constant, exclude a candidate).  This is
    translation-equivariant (codes do not change when the data are shifted) and costs
    ``8 p`` extra kernel evaluations per bit at fit, nothing at encoding.  Far along d the
    ball becomes the half-space ``(x - mean)^T d >= c``, so on data where large g wins the
    bits are close to hyperplanes with KLSH's whitened directions.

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
    preimage : {False, True, "anchored", "literal"}, default=False
        Encode with pre-images (one kernel evaluation per bit); ``True`` is ``"anchored"``.
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    kernel_ : Kernel
        Acts on ``X / scale_``.
    scale_ : float
        Power of two dividing X (1.0 unless max|X| is beyond 2^±400; only with
        ``kernel=None``, whose median length scale makes the codes scale-invariant).
    sample_ : ndarray of shape (p, n_features)
        The p training points sampled for the kernel expansion (a random subset, which is
        why it is not called ``X_train_``, the name npml uses for stored training sets).
    subsets_ : ndarray of shape (n_bits, t), int
        Indices (into ``sample_``) of each bit's subset S.
    weights_ : ndarray of shape (p, n_bits)
        The coefficients ``w = K^{-1/2} e_S`` of each bit (K centred).
    subset_size_ : int
        t.
    preimage_ : {None, "anchored", "literal"}
        The variant in use.
    preimages_ : ndarray of shape (n_bits, n_features)
        Pre-images z (only with pre-images).
    preimage_scales_ : ndarray of shape (n_bits,)
        g of each bit: ``preimages_ = sample_.mean(0) + g * weights_.T @ sample_ / sqrt t``
        (only with ``preimage="anchored"``).
    thresholds_ : ndarray of shape (n_bits,)
        Pre-image thresholds b (only with pre-images).
    kernel_evaluations_per_point_ : int
        p for KLSH, n_bits with pre-images.

    References
    ----------
    B. Kulis and K. Grauman. Kernelized locality-sensitive hashing for scalable image
    search. ICCV 2009.  Z. Bodó and L. Csató. Improving kernel locality-sensitive hashing
    using pre-images and bounds. IJCNN 2012.
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_bits": [Interval(Integral, 1, None, closed="left")],
        "kernel": [None, Kernel],
        "n_samples": [Interval(Integral, 2, None, closed="left")],
        "subset_size": [None, Interval(Integral, 1, None, closed="left")],
        "preimage": ["boolean", StrOptions({"anchored", "literal"})],
        "random_state": ["random_state"],
    }

    #: Candidate distances along the direction, in units of the data's spread.
    _SCALE_GRID = 2.0 ** np.arange(-2, 6)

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

    def _scale_invariant(self) -> bool:
        # A user's kernel has its own length scales: rescaling X would change its meaning.
        return self.kernel is None

    def _fit(self, X, rng):
        p = min(self.n_samples, X.shape[0])
        if p < 2:
            raise ValueError(
                f"KernelLSH needs at least 2 samples in X; got {X.shape[0]} sample. Pass more rows."
            )
        idx = rng.choice(X.shape[0], size=p, replace=False)
        S = X[idx]
        kernel = RBF(median_pairwise_distance(S)) if self.kernel is None else self.kernel
        with np.errstate(all="ignore"):  # non-finite values are refused just below
            K = kernel_matrix(kernel, S)
        if not np.all(np.isfinite(K)):
            raise ValueError(
                f"the kernel {kernel!r} is not finite on the sample of X (largest |X| "
                f"{np.max(np.abs(S)):.3g}); rescale X or choose a kernel defined there."
            )
        col_mean = K.mean(0)
        all_mean = K.mean()
        Kc = K - col_mean[None, :] - col_mean[:, None] + all_mean
        ev, V = np.linalg.eigh(0.5 * (Kc + Kc.T))
        keep = ev > 1e-10 * max(ev.max(), 1e-300)
        inv_sqrt = (V[:, keep] / np.sqrt(ev[keep])) @ V[:, keep].T
        t = min(self.subset_size or max(1, min(p // 4, 30)), p)
        subsets = np.stack(
            [np.sort(rng.choice(p, size=t, replace=False)) for _ in range(self.n_bits)]
        )
        E = np.zeros((p, self.n_bits))
        E[subsets, np.arange(self.n_bits)[:, None]] = 1.0
        weights = inv_sqrt @ E
        self.kernel_ = kernel
        self.sample_ = S
        self.subsets_ = subsets
        self.weights_ = weights
        self.subset_size_ = t
        self._col_mean = col_mean
        self._all_mean = all_mean
        if isinstance(self.preimage, str):
            variant = self.preimage
        else:
            variant = "anchored" if self.preimage else None
        self.preimage_ = variant
        for name in ("preimages_", "preimage_scales_", "thresholds_"):
            self.__dict__.pop(name, None)
        if variant is None:
            self.kernel_evaluations_per_point_ = p
            return
        literal = (weights.T @ S) / np.sqrt(t)  # the report's formula: (1/sqrt t) X^T K^{-1/2} e_S
        if variant == "literal":
            Z = literal
        else:
            klsh_bits = Kc @ weights >= 0  # KLSH's own bits on the sample
            self.preimage_scales_ = self._anchor_scales(S, literal, klsh_bits, kernel)
            Z = S.mean(0) + self.preimage_scales_[:, None] * literal
        self.preimages_ = Z
        self.thresholds_ = np.median(kernel_matrix(kernel, S, Z), axis=0)
        self.kernel_evaluations_per_point_ = self.n_bits

    def _anchor_scales(self, S, D, klsh_bits, kernel) -> np.ndarray:
        """Per bit, the g on the grid whose ball bit best agrees with the KLSH bit on S."""
        mean = S.mean(0)
        spread = np.sqrt(np.mean(np.sum((S - mean) ** 2, axis=1)))
        length = np.sqrt(np.mean(np.sum(D**2, axis=1)))
        if spread == 0.0 or length == 0.0:  # all sample points equal: nothing to separate
            return np.zeros(D.shape[0])
        grid = self._SCALE_GRID * (spread / length)
        best_g = np.full(D.shape[0], grid[0])
        best = np.full(D.shape[0], -1.0)
        with np.errstate(under="ignore"):
            for g in grid:
                Ks = kernel_matrix(kernel, S, mean + g * D)
                bits = Ks >= np.median(Ks, axis=0)
                share = bits.mean(0)
                # underflowed (or otherwise tied) kernel values make the median split lopsided
                usable = np.all(np.isfinite(Ks), axis=0) & (share > 0.25) & (share < 0.75)
                agree = (bits == klsh_bits).mean(0)
                agree = np.maximum(agree, 1.0 - agree)  # a bit and its complement are equivalent
                better = usable & (agree > best)
                best[better] = agree[better]
                best_g[better] = g
        return best_g

    def _project(self, X):
        # Rows in blocks: the (rows, p) kernel block stays in cache instead of a (n, p)
        # array (240 MB for 100k points) being written and read three times.
        n = X.shape[0]
        width = self.sample_.shape[0] if self.preimage_ is None else self.n_bits
        step = max(256, (1 << 19) // max(width, 1))
        scores = np.empty((n, self.n_bits))
        # non-finite values are detected below and refused with a clear message
        with np.errstate(all="ignore"):
            for a in range(0, n, step):
                scores[a : a + step] = self._project_block(X[a : a + step])
        if not np.all(np.isfinite(scores)):
            raise ValueError(
                f"the kernel {self.kernel_!r} is not finite at some rows of X (largest |X| "
                f"{np.max(np.abs(X)) * self.scale_:.3g}); rescale X like the training data."
            )
        return scores

    def _project_block(self, X):
        if self.preimage_ is not None:
            return kernel_matrix(self.kernel_, X, self.preimages_) - self.thresholds_
        Kx = kernel_matrix(self.kernel_, X, self.sample_)
        Kx -= Kx.mean(1, keepdims=True)
        Kx -= self._col_mean[None, :] - self._all_mean
        return Kx @ self.weights_
