"""The input-noise correction term ``tr(Sigma H_g(x))`` at the cost of a prediction.

The Hessian correction of eq. (19) needs only the trace ``tr(Sigma H_g(x))``, not the d x d
Hessian.  For a kernel expansion ``g(x) = s sum_j w_j k(x, c_j) + o`` with a stationary
kernel the trace is another kernel-weighted sum.  With ``Lambda = diag(l^2)``,
``delta = Lambda^{-1} (x - c)`` and the radial profile ``(k, g, h)`` of
:mod:`npml.kernels` (``hess k = g Lambda^{-1} + h delta delta^T``)::

    tr(Sigma hess k(x, c)) = g(r) tr(Sigma Lambda^{-1}) + h(r) |R^T (x - c)|^2,

where ``R R^T = Lambda^{-1} Sigma Lambda^{-1}``.  Both distances come from one
``cdist`` each, so a point costs O(m d) like the mean, instead of the O(m d^2) of the full
Hessian.  Sums of kernels add their traces, a product with a ``ConstantKernel`` scales it,
and ``ConstantKernel``, ``WhiteKernel`` and ``DotProduct`` have zero Hessian; any other node
(a product of two non-constant kernels, a power) falls back to its full Hessian, contracted
with Sigma, so every kernel that :func:`npml.gaussian_process.kernel_derivatives` supports is
covered.  For an ``MLPRegressor`` the trace is propagated through the layers directly
(``t = tr(Sigma T)`` per unit), which costs O(units d) per unit instead of O(units d^2).

The kernel part is written as a function of the radial profile (:func:`radial_hessian_trace`)
so that it can move with the kernel code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.spatial.distance import cdist
from sklearn.compose import TransformedTargetRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from ..kernels import check_supported_kernel, kernel_derivatives, kernel_expansion
from ..utils import check_array_arg, check_option, check_scalar_arg
from ._hessians import (
    _ACTIVATIONS,
    _check_mlp,
    check_hessian_support,
    check_input_noise,
    check_points,
)

__all__ = [
    "kernel_hessian_trace",
    "model_hessian_trace",
    "radial_hessian_trace",
]

# Entries of one (chunk, n_centres) block of the kernel-trace matrix.
_BLOCK_ENTRIES = 2_000_000

#: ``profile(r2, order) -> (k, g, h)``: a radial kernel as a function of the squared
#: scaled distance, with ``g = k'(r)/r`` and ``h = g'(r)/r`` (None below their order).
RadialProfile = Callable[[np.ndarray, int], tuple]


class _Expansion(NamedTuple):
    """The posterior mean ``scale * k(x, centres) @ weights + offset`` (named fields)."""

    kernel: K.Kernel
    centres: np.ndarray
    weights: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    squeeze: bool


def _expansion(model) -> _Expansion:
    e = kernel_expansion(model)
    return _Expansion(e.kernel, e.centres, e.weights, e.y_scale, e.y_offset, e.squeeze)


def _psd_root(P: np.ndarray) -> np.ndarray:
    """A matrix R with R @ R.T == P for a symmetric positive semi-definite P."""
    if np.count_nonzero(P - np.diag(np.diag(P))) == 0:
        return np.diag(np.sqrt(np.clip(np.diag(P), 0.0, None)))
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    keep = w > 0
    return V[:, keep] * np.sqrt(w[keep])


_SQRT3 = float(np.sqrt(3.0))
_SQRT5 = float(np.sqrt(5.0))

#: Radial kinds with a fused trace formula (the names of npml's radial-profile table).
RADIAL_KINDS = ("rbf", "matern12", "matern32", "matern52", "rq")

#: Largest input magnitude accepted: squared distances of larger points overflow float64.
_MAX_ABS = 1e150


def _fused_trace(kind: str, extra: float, r2: np.ndarray, q: np.ndarray, tr: float):
    """``g(r) tr + h(r) q`` in place in ``q`` for the named radial profile.

    One transcendental evaluation per entry (the value ``k`` itself is never formed).
    """
    if kind == "rbf":  # g = -k, h = k
        r2 *= -0.5
        np.exp(r2, out=r2)
        q -= tr
        q *= r2
        return q
    if kind == "rq":  # base = 1 + r2/(2a): g = -base^(-a-1), h = (a+1)/a base^(-a-2)
        a = float(extra)
        base = r2
        base *= 0.5 / a
        base += 1.0
        p = np.power(base, -a - 2.0)
        q *= (a + 1.0) / a
        base *= tr
        q -= base
        q *= p
        return q
    r = np.sqrt(r2, out=r2)
    if kind == "matern52":  # e = exp(-sqrt5 r): g = -5/3 (1 + sqrt5 r) e, h = 25/3 e
        e = np.exp(-_SQRT5 * r)
        r *= -(5.0 / 3.0) * _SQRT5 * tr
        r -= (5.0 / 3.0) * tr
        q *= 25.0 / 3.0
        q += r
        q *= e
        return q
    if kind == "matern32":  # e = exp(-sqrt3 r): g = -3 e, h = 3 sqrt3 e / r (0 at r = 0)
        e = np.exp(-_SQRT3 * r)
        np.divide(q, r, out=q, where=r > 0)
        q[r == 0] = 0.0
        q *= 3.0 * _SQRT3
        q -= 3.0 * tr
        q *= e
        return q
    # matern12: e = exp(-r): g = -e / r, h = e (1 + r) / r^3, both 0 at r = 0 (convention)
    e = np.exp(-r)
    inv = np.zeros_like(r)
    np.divide(1.0, r, out=inv, where=r > 0)
    q *= 1.0 + r
    q *= inv
    q *= inv
    q -= tr
    q *= inv
    q *= e
    return q


def radial_hessian_trace(
    profile: RadialProfile | str,
    length_scale: np.ndarray | float,
    X: np.ndarray,
    Y: np.ndarray,
    Sigma: np.ndarray,
    *,
    extra: float = 0.0,
) -> np.ndarray:
    """``tr(Sigma d^2 k(x_i, y_j) / dx dx^T)`` for a radial kernel.

    Parameters
    ----------
    profile : callable or {"rbf", "matern12", "matern32", "matern52", "rq"}
        ``profile(r2, order) -> (k, g, h)`` of the kernel (see the module docstring), or the
        name of a built-in profile, which is evaluated by a fused formula (one exponential
        or power per entry).
    length_scale : float or ndarray of shape (d,)
        Isotropic or per-feature (ARD) length scales.
    X : ndarray of shape (n, d)
        Points at which the Hessian is taken.
    Y : ndarray of shape (m, d)
        Second arguments (training inputs, basis vectors).
    Sigma : ndarray of shape (d, d)
        Symmetric positive semi-definite noise covariance.
    extra : float, default=0.0
        The rational-quadratic ``alpha`` (for ``profile="rq"``).

    Returns
    -------
    T : ndarray of shape (n, m)
    """
    if isinstance(profile, str):
        profile = check_option(profile, "profile", RADIAL_KINDS)
    elif not callable(profile):
        raise ValueError(f"profile must be a callable or one of {RADIAL_KINDS}; got {profile!r}.")
    X = check_array_arg(X, "X", ndim=2, max_abs=_MAX_ABS)
    d = X.shape[1]
    Y = check_array_arg(Y, "Y", ndim=2, max_abs=_MAX_ABS)
    if Y.shape[1] != d:
        raise ValueError(
            f"X and Y must have the same number of features: X has {d}, Y has {Y.shape[1]}."
        )
    Sigma = check_array_arg(Sigma, "Sigma", shape=(d, d))
    ls = check_array_arg(length_scale, "length_scale", ndim=(0, 1))
    if ls.ndim == 1 and ls.shape[0] != d:
        raise ValueError(
            f"length_scale must be a number or have one entry per feature ({d}); got shape "
            f"{ls.shape}."
        )
    if np.any(ls <= 0):
        raise ValueError(f"length_scale must be positive; got {ls.tolist()}.")
    extra = check_scalar_arg(extra, "extra")
    return _radial_hessian_trace(profile, ls, X, Y, Sigma, extra=extra)


def _radial_hessian_trace(profile, length_scale, X, Y, Sigma, *, extra: float = 0.0):
    # unchecked kernel of radial_hessian_trace (kernel_hessian_trace validates once)
    d = X.shape[1]
    ls = np.broadcast_to(np.asarray(length_scale, dtype=float), (d,))
    inv_l2 = 1.0 / ls**2
    # tr(Sigma Lambda^-1) and |R^T (x - y)|^2 with R R^T = Lambda^-1 Sigma Lambda^-1.
    trace_term = float(np.dot(np.diag(Sigma), inv_l2))
    R = _psd_root(Sigma * inv_l2[:, None] * inv_l2[None, :])
    if R.shape[1] == 0:  # Sigma == 0
        return np.zeros((X.shape[0], Y.shape[0]))
    r2 = cdist(X / ls, Y / ls, "sqeuclidean")
    q = cdist(X @ R, Y @ R, "sqeuclidean")
    if isinstance(profile, str):
        if profile not in RADIAL_KINDS:
            raise ValueError(f"unknown radial profile {profile!r}; known: {RADIAL_KINDS}.")
        return _fused_trace(profile, extra, r2, q, trace_term)
    _, g, h = profile(r2, 2)
    q *= h
    g *= trace_term
    q += g
    return q


def _radial_kind(kernel: K.Kernel) -> tuple[str, float]:
    if type(kernel) is K.RBF:
        return "rbf", 0.0
    if type(kernel) is K.RationalQuadratic:
        return "rq", float(kernel.alpha)
    nu = float(kernel.nu)
    return {0.5: "matern12", 1.5: "matern32", 2.5: "matern52", np.inf: "rbf"}[nu], 0.0


def kernel_hessian_trace(kernel: K.Kernel, X, Y, Sigma) -> np.ndarray:
    """``tr(Sigma d^2 k(x_i, y_j) / dx dx^T)`` for every pair, for any supported kernel.

    Radial kernels (``RBF``, ``Matern``, ``RationalQuadratic``, isotropic or ARD), their
    sums and their products with a ``ConstantKernel`` cost O(n m d); other nodes fall back
    to their full Hessian contracted with ``Sigma`` (exact, O(n m d^2)).

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel
    X : array-like of shape (n, d)
    Y : array-like of shape (m, d)
    Sigma : array-like of shape (d, d)

    Returns
    -------
    T : ndarray of shape (n, m)
    """
    check_supported_kernel(kernel)
    X = check_array_arg(X, "X", ndim=2, max_abs=_MAX_ABS)
    Y = check_array_arg(Y, "Y", ndim=2, max_abs=_MAX_ABS)
    if Y.shape[1] != X.shape[1]:
        raise ValueError(
            f"X and Y must have the same number of features: X has {X.shape[1]}, Y has "
            f"{Y.shape[1]}."
        )
    Sigma = check_array_arg(Sigma, "Sigma", shape=(X.shape[1], X.shape[1]))
    Sigma = check_input_noise(Sigma, X.shape[1])  # symmetric positive semi-definite
    T = _trace(kernel, X, Y, Sigma, None, 1.0)
    return np.zeros((X.shape[0], Y.shape[0])) if T is None else T


def _trace(kernel: K.Kernel, X, Y, Sigma, out: np.ndarray | None, coef: float):
    """Add ``coef * trace(kernel)`` to ``out`` (None: nothing yet); return the sum.

    Nodes with zero Hessian add nothing, so no zero matrices are formed.
    """
    kind = type(kernel)
    if kind in (K.ConstantKernel, K.WhiteKernel, K.DotProduct):
        return out  # constant or linear in x: zero Hessian
    if kind is K.Sum:
        out = _trace(kernel.k1, X, Y, Sigma, out, coef)
        return _trace(kernel.k2, X, Y, Sigma, out, coef)
    if kind is K.Product:
        for const, other in ((kernel.k1, kernel.k2), (kernel.k2, kernel.k1)):
            if type(const) is K.ConstantKernel:
                return _trace(other, X, Y, Sigma, out, coef * float(const.constant_value))
    if kind in (K.RBF, K.Matern, K.RationalQuadratic):
        name, extra = _radial_kind(kernel)
        T = _radial_hessian_trace(name, kernel.length_scale, X, Y, Sigma, extra=extra)
    else:
        # A product of two non-constant kernels or a power: the full Hessian of this node.
        _, _, H = kernel_derivatives(kernel, X, Y, order=2)
        T = np.einsum("ab,nmab->nm", Sigma, H)
    if coef != 1.0:
        T *= coef
    if out is None:
        return T
    out += T
    return out


def _expansion_trace(model, X: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    e = _expansion(model)
    check_supported_kernel(e.kernel)
    if X.shape[1] != e.centres.shape[1]:
        raise ValueError(
            f"X has {X.shape[1]} features, but the model was fitted with {e.centres.shape[1]}."
        )
    ws = e.weights * e.scale[None, :]  # (m, n_targets)
    out = np.empty((X.shape[0], ws.shape[1]))
    chunk = max(1, _BLOCK_ENTRIES // max(e.centres.shape[0], 1))
    for start in range(0, X.shape[0], chunk):
        sl = slice(start, start + chunk)
        T = _trace(e.kernel, X[sl], e.centres, Sigma, None, 1.0)
        out[sl] = 0.0 if T is None else T @ ws
    return out


def _mlp_trace(mlp: MLPRegressor, X: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """``tr(Sigma H)`` of an MLP by forward propagation of J = dh/dx and t = tr(Sigma T).

    With ``dz = J W``: ``t_l = s''(z) diag(dz Sigma dz^T) + s'(z) (t_{l-1} W)``, and the
    output layer is linear; R R^T = Sigma turns the quadratic form into a sum of squares.
    """
    check_is_fitted(mlp, "coefs_")
    _check_mlp(mlp)
    f, df, d2f = _ACTIVATIONS[mlp.activation]
    n, d = X.shape
    R = _psd_root(Sigma)
    widest = max(W.shape[1] for W in mlp.coefs_)
    chunk = max(1, _BLOCK_ENTRIES // (widest * max(R.shape[1], 1)))
    out = np.empty((n, mlp.coefs_[-1].shape[1]))
    last = len(mlp.coefs_) - 1
    for start in range(0, n, chunk):
        h = X[start : start + chunk]
        m = h.shape[0]
        r = R.shape[1]
        # (m, r, units): R^T (dh/dx)^T, laid out so that each layer is one matrix product.
        JR = np.broadcast_to(R.T, (m, r, d))
        t = np.zeros((m, d))
        for layer, (W, b) in enumerate(zip(mlp.coefs_, mlp.intercepts_, strict=True)):
            t = t @ W
            if layer == last:  # identity output activation of a regressor
                break
            z = h @ W + b
            dzR = (JR.reshape(m * r, -1) @ W).reshape(m, r, -1)
            s1 = df(z)
            t *= s1
            t += d2f(z) * np.einsum("mrv,mrv->mv", dzR, dzR)
            dzR *= s1[:, None, :]
            JR = dzR
            h = f(z)
        out[start : start + m] = t
    return out


def model_hessian_trace(model, X, input_noise) -> np.ndarray:
    """``tr(Sigma H_g(x))`` of a fitted regressor's prediction, without forming ``H_g``.

    Supports what :func:`npml.input_noise.model_hessian` supports (kernel-expansion models,
    smooth ``MLPRegressor``, ``Pipeline`` of ``StandardScaler`` + model,
    ``TransformedTargetRegressor`` with a ``StandardScaler``) and equals
    ``np.einsum("ab,nabt->nt", Sigma, model_hessian(model, X))``.

    Parameters
    ----------
    model : fitted regressor
    X : array-like of shape (n_samples, n_features)
    input_noise : float, array-like of shape (n_features,) or (n_features, n_features)
        The noise as :class:`~npml.input_noise.HessianCorrectedRegressor` takes it: a scalar
        standard deviation, per-feature standard deviations, or a covariance matrix Sigma.

    Returns
    -------
    trace : ndarray of shape (n_samples, n_outputs)
        Always with the trailing output axis (length 1 for a single target).
    """
    check_hessian_support(model)
    X = check_points(model, X)
    return _model_trace(model, X, check_input_noise(input_noise, X.shape[1]))


def _model_trace(model, X: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    if isinstance(model, Pipeline):
        *pre, (_, last) = model.steps
        scale = np.ones(X.shape[1])
        Z = X
        for _, step in pre:
            Z = step.transform(Z)
            if step.scale_ is not None:
                scale = scale / step.scale_
        # H_x = D H_z D with D = diag(scale): tr(Sigma D H_z D) = tr((D Sigma D) H_z).
        return _model_trace(last, Z, Sigma * scale[:, None] * scale[None, :])
    if isinstance(model, TransformedTargetRegressor):
        check_is_fitted(model, "regressor_")
        t = model.transformer_
        T = _model_trace(model.regressor_, X, Sigma)
        return T * (np.ones(T.shape[-1]) if t.scale_ is None else t.scale_)
    if isinstance(model, MLPRegressor):
        return _mlp_trace(model, X, Sigma)
    return _expansion_trace(model, X, Sigma)
