"""Fast one-point kernel evaluations for on-line hot paths, read from a kernel description.

``kernel.__call__`` validates its inputs on every call (tens of microseconds), which
dominates an O(k^2) on-line update for k in the hundreds.  These closures evaluate
``k(x, Y)`` for one point ``x`` directly from the :class:`KernelDescription`; kernels npml
does not describe fall back to ``kernel(x[None], Y)[0]``, which is exact but slower.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.gaussian_process import kernels as K

from ._description import RADIAL_CODES, KernelDescription, describe_kernel
from ._profiles import radial_profile

__all__ = ["KernelVector", "make_kernel_diag", "make_kernel_vector"]

KernelVector = Callable[[np.ndarray, np.ndarray], np.ndarray]


def make_kernel_vector(kernel: K.Kernel | KernelDescription) -> KernelVector:
    """Compile ``kernel`` into ``f(x, Y) -> k(x, Y)`` for one point ``x`` of shape (d,).

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel or KernelDescription

    Returns
    -------
    callable
        ``f(x, Y)`` with x of shape (d,) and Y of shape (m, d), returning shape (m,).
    """
    desc = kernel if isinstance(kernel, KernelDescription) else describe_kernel(kernel)
    f = _vector(desc)
    c = desc.amplitude
    if c == 1.0 or desc.kind in ("constant", "other"):
        return f
    return lambda x, Y: c * f(x, Y)


def _vector(desc: KernelDescription) -> KernelVector:
    """``f(x, Y)`` of the base of ``desc`` (without its amplitude, except for constants)."""
    kind = desc.kind
    if desc.is_radial:
        w = 1.0 / desc.length_scale**2
        if desc.code == RADIAL_CODES["rbf"]:
            w = -0.5 * w  # fold the -1/2 of exp(-r^2 / 2) into the weights
            exp = np.exp

            def f(x, Y):
                diff = Y - x
                np.square(diff, out=diff)
                return exp(diff @ w if w.shape[0] > 1 else diff.sum(1) * w[0])

            return f
        code, extra = desc.code, desc.extra

        def f(x, Y):
            diff = Y - x
            np.square(diff, out=diff)
            r2 = diff @ w if w.shape[0] > 1 else diff.sum(1) * w[0]
            return radial_profile(code, r2, extra)[0]

        return f
    if kind == "constant":
        c = desc.amplitude
        return lambda x, Y: np.full(Y.shape[0], c)
    if kind == "white":
        return lambda x, Y: np.zeros(Y.shape[0])
    if kind == "dot":
        s2 = desc.extra**2
        return lambda x, Y: Y @ x + s2
    if kind in ("sum", "product"):
        f1, f2 = make_kernel_vector(desc.parts[0]), make_kernel_vector(desc.parts[1])
        if kind == "sum":
            return lambda x, Y: f1(x, Y) + f2(x, Y)
        return lambda x, Y: f1(x, Y) * f2(x, Y)
    if kind == "power":
        f1 = make_kernel_vector(desc.parts[0])
        p = desc.extra
        return lambda x, Y: f1(x, Y) ** p
    kernel = desc.kernel
    return lambda x, Y: kernel(x[None, :], Y)[0] if Y.shape[0] else np.zeros(0)


def make_kernel_diag(
    kernel: K.Kernel | KernelDescription, n_features: int
) -> Callable[[np.ndarray], float]:
    """Compile ``kernel`` into ``f(x) -> k(x, x)`` for one point ``x`` of shape (n_features,).

    Stationary kernels have a constant diagonal, which is evaluated once.
    """
    kernel = kernel.kernel if isinstance(kernel, KernelDescription) else kernel
    if kernel.is_stationary():
        value = float(kernel.diag(np.zeros((1, n_features)))[0])
        return lambda x: value
    return lambda x: float(kernel.diag(x[None, :])[0])
