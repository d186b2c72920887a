"""Input derivatives of kernels, read from their :class:`KernelDescription`.

npml needs the first and second derivatives of a kernel with respect to its first input,

    G[i, j, a]    = d k(x_i, y_j) / d x_ia,
    H[i, j, a, b] = d^2 k(x_i, y_j) / d x_ia d x_ib,

for posterior-mean gradients and Hessians (input-noise corrections, gradient-based inverse
kinematics).  Supported: ``RBF`` (isotropic and ARD), ``Matern`` with nu in {0.5, 1.5, 2.5,
inf}, ``RationalQuadratic``, ``DotProduct``, ``ConstantKernel``, ``WhiteKernel`` and any
``Sum``, ``Product`` or ``Exponentiation`` of these.  Anything else raises a ``ValueError``
naming the kernel.  The radial profiles are in :mod:`._profiles`.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process import kernels as K

from ..utils import check_array_arg, check_int_arg
from ._description import KernelDescription, describe_kernel
from ._profiles import radial_profile

__all__ = ["check_supported_kernel", "kernel_derivatives"]

_SUPPORTED = (
    "Supported: RBF, Matern(nu in 0.5, 1.5, 2.5, inf), RationalQuadratic, DotProduct, "
    "ConstantKernel, WhiteKernel, and sums, products and powers of these."
)


def _described(kernel: K.Kernel | KernelDescription) -> KernelDescription:
    return kernel if isinstance(kernel, KernelDescription) else describe_kernel(kernel)


def check_supported_kernel(kernel: K.Kernel | KernelDescription) -> None:
    """Raise ``ValueError`` unless npml can differentiate ``kernel`` with respect to x.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel or KernelDescription
        The kernel to inspect (the whole tree is walked).
    """
    bad = _described(kernel).first_unsupported()
    if bad is not None:
        raise ValueError(
            f"Input derivatives are not implemented for kernel {bad.kernel!r} "
            f"({bad.reason}). {_SUPPORTED}"
        )


def _stationary(desc: KernelDescription, X: np.ndarray, Y: np.ndarray, order: int):
    d = X.shape[1]
    inv_l2 = 1.0 / np.broadcast_to(desc.length_scale, (d,)) ** 2
    diff = X[:, None, :] - Y[None, :, :]  # (n, m, d)
    delta = diff * inv_l2
    r2 = np.einsum("nmd,nmd->nm", diff, delta)
    k, g, h = radial_profile(desc.code, r2, desc.extra, order)
    G = H = None
    if order >= 1:
        G = g[..., None] * delta
    if order >= 2:
        H = h[..., None, None] * delta[..., :, None] * delta[..., None, :]
        idx = np.arange(d)
        H[..., idx, idx] += g[..., None] * inv_l2
    return k, G, H


def _base(desc: KernelDescription, X: np.ndarray, Y: np.ndarray, order: int):
    """Value and derivatives of ``desc`` without its amplitude."""
    n, d = X.shape
    m = Y.shape[0]
    kind = desc.kind

    def zeros():
        return (
            np.zeros((n, m, d)) if order >= 1 else None,
            np.zeros((n, m, d, d)) if order >= 2 else None,
        )

    if desc.is_radial:
        return _stationary(desc, X, Y, order)
    if kind == "constant":
        return (np.ones((n, m)), *zeros())
    if kind == "white":
        # k(X, Y) of a WhiteKernel is zero for two separate point sets.
        return (np.zeros((n, m)), *zeros())
    if kind == "dot":
        Km = desc.extra**2 + X @ Y.T
        G = np.broadcast_to(Y[None, :, :], (n, m, d)).copy() if order >= 1 else None
        H = np.zeros((n, m, d, d)) if order >= 2 else None
        return Km, G, H
    if kind == "sum":
        K1, G1, H1 = _value(desc.parts[0], X, Y, order)
        K2, G2, H2 = _value(desc.parts[1], X, Y, order)
        return (
            K1 + K2,
            G1 + G2 if order >= 1 else None,
            H1 + H2 if order >= 2 else None,
        )
    if kind == "product":
        K1, G1, H1 = _value(desc.parts[0], X, Y, order)
        K2, G2, H2 = _value(desc.parts[1], X, Y, order)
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
    if kind == "power":
        p = desc.extra
        K1, G1, H1 = _value(desc.parts[0], X, Y, order)
        G = H = None
        if order >= 1:
            G = (p * K1 ** (p - 1.0))[..., None] * G1
        if order >= 2:
            H = (p * K1 ** (p - 1.0))[..., None, None] * H1 + (p * (p - 1.0) * K1 ** (p - 2.0))[
                ..., None, None
            ] * (G1[..., :, None] * G1[..., None, :])
        return K1**p, G, H
    check_supported_kernel(desc)
    raise AssertionError("unreachable")  # pragma: no cover


def _value(desc: KernelDescription, X: np.ndarray, Y: np.ndarray, order: int):
    k, G, H = _base(desc, X, Y, order)
    c = desc.amplitude
    if c != 1.0:
        k = c * k
        G = None if G is None else c * G
        H = None if H is None else c * H
    return k, G, H


def kernel_derivatives(
    kernel: K.Kernel | KernelDescription, X: np.ndarray, Y: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Kernel matrix and its derivatives with respect to the first argument.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel or KernelDescription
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

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.gaussian_process.kernels import RBF
    >>> K, G, H = kernel_derivatives(RBF(1.0), np.zeros((1, 2)), np.ones((3, 2)), order=1)
    >>> K.shape, G.shape, H is None
    ((1, 3), (1, 3, 2), True)
    """
    desc = _described(kernel)
    check_supported_kernel(desc)
    order = check_int_arg(order, "order", low=0, high=2)
    X = check_array_arg(X, "X", ndim=2, allow_empty=True)
    Y = check_array_arg(Y, "Y", ndim=2, allow_empty=True)
    if X.shape[1] != Y.shape[1]:
        raise ValueError(
            f"X and Y must have the same number of features; got X of shape {X.shape} and "
            f"Y of shape {Y.shape}."
        )
    ls = desc.length_scale
    if ls is not None and ls.size > 1 and ls.size != X.shape[1]:
        raise ValueError(f"X has {X.shape[1]} features but the kernel has {ls.size} length scales.")
    return _value(desc, X, Y, order)
