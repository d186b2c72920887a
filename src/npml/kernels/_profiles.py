"""Radial profiles in numpy: ``k(r)``, ``g(r) = k'(r) / r`` and ``h(r) = g'(r) / r``.

Stationary kernels are functions of the scaled distance ``r^2 = sum_a (x_a - y_a)^2 / l_a^2``.
With ``delta_a = (x_a - y_a) / l_a^2`` every supported radial kernel satisfies

    grad k = g(r) delta,    hess k = g(r) diag(1 / l^2) + h(r) delta delta^T,

so only ``k``, ``g`` and ``h`` differ per profile.  Matern-1/2 is not differentiable where
``x = y``: there npml uses the symmetric convention ``g = h = 0`` (a zero subgradient).
"""

from __future__ import annotations

import numpy as np

from ._description import RADIAL_CODES

__all__ = ["radial_profile"]

_SQRT3 = np.sqrt(3.0)
_SQRT5 = np.sqrt(5.0)


def _safe_inv(r: np.ndarray, power: int) -> np.ndarray:
    """``r**-power`` with 0 where r == 0 (the places where delta vanishes too)."""
    out = np.zeros_like(r)
    np.power(r, -power, out=out, where=r > 0)
    return out


def radial_profile(code: int, r2: np.ndarray, extra: float = 0.0, order: int = 0):
    """``(k, g, h)`` of profile ``code`` at squared scaled distances ``r2``.

    Parameters
    ----------
    code : int
        A value of :data:`~npml.kernels.RADIAL_CODES`.
    r2 : ndarray
    extra : float, default=0.0
        Rational-quadratic ``alpha``.
    order : {0, 1, 2}, default=0
        ``g`` is None below order 1 and ``h`` below order 2.

    Returns
    -------
    k, g, h : ndarray or None, shaped like ``r2``
    """
    if code == RADIAL_CODES["rbf"]:
        k = np.exp(-0.5 * r2)
        return k, (-k if order >= 1 else None), (k if order >= 2 else None)
    if code == RADIAL_CODES["rq"]:
        a = float(extra)
        base = 1.0 + r2 / (2.0 * a)
        k = base**-a
        g = -(base ** (-a - 1.0)) if order >= 1 else None
        h = ((a + 1.0) / a) * base ** (-a - 2.0) if order >= 2 else None
        return k, g, h
    r = np.sqrt(r2)
    if code == RADIAL_CODES["matern12"]:
        e = np.exp(-r)
        g = -e * _safe_inv(r, 1) if order >= 1 else None
        h = e * (1.0 + r) * _safe_inv(r, 3) if order >= 2 else None
        return e, g, h
    if code == RADIAL_CODES["matern32"]:
        e = np.exp(-_SQRT3 * r)
        k = (1.0 + _SQRT3 * r) * e
        g = -3.0 * e if order >= 1 else None
        h = 3.0 * _SQRT3 * e * _safe_inv(r, 1) if order >= 2 else None
        return k, g, h
    if code == RADIAL_CODES["matern52"]:
        e = np.exp(-_SQRT5 * r)
        k = (1.0 + _SQRT5 * r + (5.0 / 3.0) * r2) * e
        g = -(5.0 / 3.0) * (1.0 + _SQRT5 * r) * e if order >= 1 else None
        h = (25.0 / 3.0) * e if order >= 2 else None
        return k, g, h
    raise ValueError(f"unknown radial profile code {code}; expected one of {RADIAL_CODES}")
