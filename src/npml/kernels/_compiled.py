"""Compiled (numba) radial profiles, indexed by :data:`~npml.kernels.RADIAL_CODES`.

Imported only where numba is installed; :mod:`._profiles` holds the same formulas in numpy.
"""

from __future__ import annotations

import math

from numba import njit

from ._description import RADIAL_CODES

__all__ = ["radial_profile"]

# Module-level integers are compile-time constants for numba.
_RBF = RADIAL_CODES["rbf"]
_M12 = RADIAL_CODES["matern12"]
_M32 = RADIAL_CODES["matern32"]
_RQ = RADIAL_CODES["rq"]
_SQRT3 = math.sqrt(3.0)
_SQRT5 = math.sqrt(5.0)


@njit(cache=True, inline="always")
def radial_profile(code, r2, extra):
    """``k(r^2)`` of the radial profile ``code`` (amplitude 1)."""
    if code == _RBF:
        return math.exp(-0.5 * r2)
    if code == _RQ:
        return (1.0 + r2 / (2.0 * extra)) ** (-extra)
    r = math.sqrt(r2)
    if code == _M12:
        return math.exp(-r)
    if code == _M32:
        t = _SQRT3 * r
        return (1.0 + t) * math.exp(-t)
    t = _SQRT5 * r
    return (1.0 + t + (5.0 / 3.0) * r2) * math.exp(-t)
