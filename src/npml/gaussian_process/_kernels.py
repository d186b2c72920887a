"""Input derivatives of scikit-learn kernels, and fast kernel-vector closures.

scikit-learn's kernel objects (:mod:`sklearn.gaussian_process.kernels`) are npml's kernel
language.  They know their value and their gradient with respect to the *hyperparameters*;
npml also needs the first and second derivatives with respect to the first *input*,

    G[i, j, a]    = d k(x_i, y_j) / d x_ia,
    H[i, j, a, b] = d^2 k(x_i, y_j) / d x_ia d x_ib,

for posterior-mean gradients and Hessians (input-noise corrections, gradient-based inverse
kinematics).  Supported: ``RBF`` (isotropic and ARD), ``Matern`` with nu in {0.5, 1.5, 2.5,
inf}, ``RationalQuadratic``, ``DotProduct``, ``ConstantKernel``, ``WhiteKernel`` and any
``Sum``, ``Product`` or ``Exponentiation`` of these.  Anything else raises a ``ValueError``
naming the kernel.

Stationary kernels are written as functions of the scaled distance
``r^2 = sum_a (x_a - y_a)^2 / l_a^2``.  With ``delta_a = (x_a - y_a) / l_a^2`` every supported
radial kernel satisfies

    grad k = g(r) * delta,    hess k = g(r) * diag(1 / l^2) + h(r) * delta delta^T,

with ``g = k'(r) / r`` and ``h = g'(r) / r``; only ``k``, ``g`` and ``h`` differ per kernel.
Matern-1/2 is not differentiable where ``x = y``: there npml uses the symmetric convention
``g = h = 0`` (a zero subgradient), which is documented rather than hidden.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.gaussian_process import kernels as K

__all__ = [
    "check_supported_kernel",
    "kernel_derivatives",
    "make_kernel_diag",
    "make_kernel_vector",
    "median_pairwise_distance",
]

_SQRT3 = np.sqrt(3.0)
_SQRT5 = np.sqrt(5.0)


def _unsupported(kernel: K.Kernel) -> ValueError:
    return ValueError(
        f"Input derivatives are not implemented for kernel {kernel!r} "
        f"(type {type(kernel).__name__}). Supported: RBF, Matern(nu in 0.5, 1.5, 2.5, inf), "
        "RationalQuadratic, DotProduct, ConstantKernel, WhiteKernel, and sums, products and "
        "powers of these."
    )


def _matern_nu(kernel: K.Matern) -> float:
    nu = float(kernel.nu)
    if nu not in (0.5, 1.5, 2.5, np.inf):
        raise ValueError(
            f"Input derivatives of Matern need nu in (0.5, 1.5, 2.5, inf); got nu={nu}. "
            "Other orders need Bessel-function derivatives that npml does not implement."
        )
    return nu


def check_supported_kernel(kernel: K.Kernel) -> None:
    """Raise ``ValueError`` unless npml can differentiate ``kernel`` with respect to x.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel
        The kernel to inspect (the whole tree is walked).
    """
    kind = type(kernel)
    if kind in (K.Sum, K.Product):
        check_supported_kernel(kernel.k1)
        check_supported_kernel(kernel.k2)
    elif kind is K.Exponentiation:
        check_supported_kernel(kernel.kernel)
    elif kind is K.Matern:
        _matern_nu(kernel)
    elif kind not in (K.RBF, K.RationalQuadratic, K.DotProduct, K.ConstantKernel, K.WhiteKernel):
        raise _unsupported(kernel)


# --------------------------------------------------------------------------------------
# Radial profiles: k(r), g(r) = k'(r)/r, h(r) = g'(r)/r.
# --------------------------------------------------------------------------------------
def _safe_inv(r: np.ndarray, power: int) -> np.ndarray:
    """``r**-power`` with 0 where r == 0 (the places where delta vanishes too)."""
    out = np.zeros_like(r)
    np.power(r, -power, out=out, where=r > 0)
    return out


def _radial_profile(kernel: K.Kernel, r2: np.ndarray, order: int):
    """Return (k, g, h) as arrays shaped like ``r2`` (g, h are None below their order)."""
    kind = type(kernel)
    if kind is K.RBF or (kind is K.Matern and np.isinf(kernel.nu)):
        k = np.exp(-0.5 * r2)
        return k, (-k if order >= 1 else None), (k if order >= 2 else None)
    if kind is K.RationalQuadratic:
        a = float(kernel.alpha)
        base = 1.0 + r2 / (2.0 * a)
        k = base**-a
        g = -(base ** (-a - 1.0)) if order >= 1 else None
        h = ((a + 1.0) / a) * base ** (-a - 2.0) if order >= 2 else None
        return k, g, h
    nu = _matern_nu(kernel)
    r = np.sqrt(r2)
    if nu == 0.5:
        e = np.exp(-r)
        g = -e * _safe_inv(r, 1) if order >= 1 else None
        h = e * (1.0 + r) * _safe_inv(r, 3) if order >= 2 else None
        return e, g, h
    if nu == 1.5:
        e = np.exp(-_SQRT3 * r)
        k = (1.0 + _SQRT3 * r) * e
        g = -3.0 * e if order >= 1 else None
        h = 3.0 * _SQRT3 * e * _safe_inv(r, 1) if order >= 2 else None
        return k, g, h
    # nu == 2.5
    e = np.exp(-_SQRT5 * r)
    k = (1.0 + _SQRT5 * r + (5.0 / 3.0) * r2) * e
    g = -(5.0 / 3.0) * (1.0 + _SQRT5 * r) * e if order >= 1 else None
    h = (25.0 / 3.0) * e if order >= 2 else None
    return k, g, h


def _stationary(kernel: K.Kernel, X: np.ndarray, Y: np.ndarray, order: int):
    d = X.shape[1]
    ls = np.broadcast_to(np.asarray(kernel.length_scale, dtype=float), (d,))
    inv_l2 = 1.0 / ls**2
    diff = X[:, None, :] - Y[None, :, :]  # (n, m, d)
    delta = diff * inv_l2
    r2 = np.einsum("nmd,nmd->nm", diff, delta)
    k, g, h = _radial_profile(kernel, r2, order)
    G = H = None
    if order >= 1:
        G = g[..., None] * delta
    if order >= 2:
        H = h[..., None, None] * delta[..., :, None] * delta[..., None, :]
        idx = np.arange(d)
        H[..., idx, idx] += g[..., None] * inv_l2
    return k, G, H


def kernel_derivatives(
    kernel: K.Kernel, X: np.ndarray, Y: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Kernel matrix and its derivatives with respect to the first argument.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel
        A supported kernel (see the module docstring).
    X : ndarray of shape (n, d)
        Points at which the derivative is taken.
    Y : ndarray of shape (m, d)
        Second arguments (for example training inputs or basis vectors).
    order : {0, 1, 2}, default=2
        Highest derivative to compute.

    Returns
    -------
    K : ndarray of shape (n, m)
        ``k(x_i, y_j)``.  ``WhiteKernel`` contributes zero, as in ``kernel(X, Y)``.
    G : ndarray of shape (n, m, d) or None
        First derivatives (None when ``order < 1``).
    H : ndarray of shape (n, m, d, d) or None
        Second derivatives (None when ``order < 2``).
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    n, d = X.shape
    m = Y.shape[0]
    kind = type(kernel)

    def zeros():
        return (
            np.zeros((n, m, d)) if order >= 1 else None,
            np.zeros((n, m, d, d)) if order >= 2 else None,
        )

    if kind in (K.RBF, K.Matern, K.RationalQuadratic):
        return _stationary(kernel, X, Y, order)
    if kind is K.ConstantKernel:
        return (np.full((n, m), float(kernel.constant_value)), *zeros())
    if kind is K.WhiteKernel:
        # k(X, Y) of a WhiteKernel is zero for two separate point sets.
        return (np.zeros((n, m)), *zeros())
    if kind is K.DotProduct:
        Km = float(kernel.sigma_0) ** 2 + X @ Y.T
        G = np.broadcast_to(Y[None, :, :], (n, m, d)).copy() if order >= 1 else None
        H = np.zeros((n, m, d, d)) if order >= 2 else None
        return Km, G, H
    if kind is K.Sum:
        K1, G1, H1 = kernel_derivatives(kernel.k1, X, Y, order)
        K2, G2, H2 = kernel_derivatives(kernel.k2, X, Y, order)
        return (
            K1 + K2,
            G1 + G2 if order >= 1 else None,
            H1 + H2 if order >= 2 else None,
        )
    if kind is K.Product:
        K1, G1, H1 = kernel_derivatives(kernel.k1, X, Y, order)
        K2, G2, H2 = kernel_derivatives(kernel.k2, X, Y, order)
        G = H = None
        if order >= 1:
            G = G1 * K2[..., None] + K1[..., None] * G2
        if order >= 2:
            cross = G1[..., :, None] * G2[..., None, :]
            H = (
                H1 * K2[..., None, None]
                + K1[..., None, None] * H2
                + cross
                + np.swapaxes(cross, -1, -2)
            )
        return K1 * K2, G, H
    if kind is K.Exponentiation:
        p = float(kernel.exponent)
        K1, G1, H1 = kernel_derivatives(kernel.kernel, X, Y, order)
        G = H = None
        if order >= 1:
            G = (p * K1 ** (p - 1.0))[..., None] * G1
        if order >= 2:
            H = (p * K1 ** (p - 1.0))[..., None, None] * H1 + (p * (p - 1.0) * K1 ** (p - 2.0))[
                ..., None, None
            ] * (G1[..., :, None] * G1[..., None, :])
        return K1**p, G, H
    raise _unsupported(kernel)


# --------------------------------------------------------------------------------------
# Fast closures for the on-line hot path: k(x, Y) for one x, and k(x, x).
# --------------------------------------------------------------------------------------
KernelVector = Callable[[np.ndarray, np.ndarray], np.ndarray]


def make_kernel_vector(kernel: K.Kernel) -> KernelVector:
    """Compile ``kernel`` into ``f(x, Y) -> k(x, Y)`` for one point ``x`` of shape (d,).

    The closure avoids the per-call validation of ``kernel.__call__`` (tens of microseconds),
    which dominates an O(k^2) on-line update for k in the hundreds.  Kernels without a fast
    form fall back to ``kernel(x[None], Y)[0]``, which is exact but slower.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel

    Returns
    -------
    callable
        ``f(x, Y)`` with x of shape (d,) and Y of shape (m, d), returning shape (m,).
    """
    kind = type(kernel)
    if kind in (K.RBF, K.Matern, K.RationalQuadratic):
        try:
            _radial_profile(kernel, np.zeros(1), 0)
        except ValueError:
            return _fallback_vector(kernel)
        ls = np.asarray(kernel.length_scale, dtype=float)
        w = np.broadcast_to(1.0 / ls**2, (1,) if ls.ndim == 0 else ls.shape).copy()
        if kind is K.RBF or (kind is K.Matern and np.isinf(kernel.nu)):
            w *= -0.5  # fold the -1/2 of exp(-r^2 / 2) into the weights
            exp = np.exp

            def f(x, Y):
                diff = Y - x
                np.square(diff, out=diff)
                return exp(diff @ w if w.shape[0] > 1 else diff.sum(1) * w[0])

            return f
        profile = kernel

        def f(x, Y):
            diff = Y - x
            np.square(diff, out=diff)
            r2 = diff @ w if w.shape[0] > 1 else diff.sum(1) * w[0]
            return _radial_profile(profile, r2, 0)[0]

        return f
    if kind is K.ConstantKernel:
        c = float(kernel.constant_value)
        return lambda x, Y: np.full(Y.shape[0], c)
    if kind is K.WhiteKernel:
        return lambda x, Y: np.zeros(Y.shape[0])
    if kind is K.DotProduct:
        s2 = float(kernel.sigma_0) ** 2
        return lambda x, Y: Y @ x + s2
    if kind in (K.Sum, K.Product):
        k1, k2 = kernel.k1, kernel.k2
        # A constant factor or summand is the common case (amplitude * RBF): fold it.
        if type(k1) is K.ConstantKernel or type(k2) is K.ConstantKernel:
            const, other = (k1, k2) if type(k1) is K.ConstantKernel else (k2, k1)
            c = float(const.constant_value)
            g = make_kernel_vector(other)
            if kind is K.Product:
                return lambda x, Y: c * g(x, Y)
            return lambda x, Y: g(x, Y) + c
        f1, f2 = make_kernel_vector(k1), make_kernel_vector(k2)
        if kind is K.Sum:
            return lambda x, Y: f1(x, Y) + f2(x, Y)
        return lambda x, Y: f1(x, Y) * f2(x, Y)
    if kind is K.Exponentiation:
        f1 = make_kernel_vector(kernel.kernel)
        p = float(kernel.exponent)
        return lambda x, Y: f1(x, Y) ** p
    return _fallback_vector(kernel)


def _fallback_vector(kernel: K.Kernel) -> KernelVector:
    return lambda x, Y: kernel(x[None, :], Y)[0]


def make_kernel_diag(kernel: K.Kernel, n_features: int) -> Callable[[np.ndarray], float]:
    """Compile ``kernel`` into ``f(x) -> k(x, x)`` for one point ``x`` of shape (n_features,).

    Stationary kernels have a constant diagonal, which is evaluated once.
    """
    if kernel.is_stationary():
        value = float(kernel.diag(np.zeros((1, n_features)))[0])
        return lambda x: value
    return lambda x: float(kernel.diag(x[None, :])[0])


def median_pairwise_distance(X: np.ndarray) -> float:
    """Median of the non-zero pairwise distances of ``X`` (1.0 if all points coincide).

    The usual default length scale of an RBF kernel built from data.
    """
    from scipy.spatial.distance import pdist

    dist = pdist(np.asarray(X, dtype=float))
    return float(np.median(dist[dist > 0])) if np.any(dist > 0) else 1.0
