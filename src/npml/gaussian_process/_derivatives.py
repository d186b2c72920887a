"""Gradients and Hessians of a GP posterior mean with respect to the input.

A posterior mean that is a kernel expansion ``mean(x) = s * sum_j w_j k(x, c_j) + o``
(:class:`npml.kernels.KernelExpansion`) has

    grad mean(x) = s * sum_j w_j  d k(x, c_j) / dx,
    hess mean(x) = s * sum_j w_j  d^2 k(x, c_j) / dx dx^T,

with the kernel derivatives of :func:`npml.kernels.kernel_derivatives`.  This covers
scikit-learn's ``GaussianProcessRegressor`` (``s`` and ``o`` undo ``normalize_y``) and every
npml model with a ``kernel_expansion()`` method.
"""

from __future__ import annotations

import numpy as np

from ..kernels import check_supported_kernel, describe_kernel, kernel_derivatives, kernel_expansion
from ..utils import check_array_arg

__all__ = ["predict_gradient", "predict_hessian"]

# Bound on the entries of one (chunk, n_centres, d, d) derivative block.
_BLOCK_ENTRIES = 4_000_000


def _derivative(model, X, order: int) -> np.ndarray:
    exp = kernel_expansion(model)
    desc = describe_kernel(exp.kernel)
    check_supported_kernel(desc)
    X = check_array_arg(X, "X", ndim=2)
    centres = exp.centres
    if X.shape[1] != centres.shape[1]:
        raise ValueError(
            f"X has {X.shape[1]} features, but the model was fitted with {centres.shape[1]}."
        )
    n, d = X.shape
    m = max(centres.shape[0], 1)
    n_t = exp.n_targets
    out = np.empty((n, d, n_t) if order == 1 else (n, d, d, n_t))
    ws = exp.weights * exp.y_scale[None, :]
    chunk = max(1, _BLOCK_ENTRIES // (m * d**order))
    for start in range(0, n, chunk):
        sl = slice(start, min(n, start + chunk))
        _, G, H = kernel_derivatives(desc, X[sl], centres, order)
        if order == 1:
            out[sl] = np.einsum("nmd,mt->ndt", G, ws)
        else:
            out[sl] = np.einsum("nmab,mt->nabt", H, ws)
    return out[..., 0] if exp.squeeze else out


def predict_gradient(model, X) -> np.ndarray:
    """Gradient of the posterior mean with respect to the input.

    Parameters
    ----------
    model : fitted GaussianProcessRegressor or npml kernel-expansion model
        For example :class:`~npml.gaussian_process.SparseOnlineGPRegressor`.  Works with and
        without ``normalize_y``.
    X : array-like of shape (n_samples, n_features)

    Returns
    -------
    grad : ndarray of shape (n_samples, n_features) or (n_samples, n_features, n_targets)
        The trailing axis is present for models with several targets.

    Raises
    ------
    ValueError
        If the model's kernel has no implemented input derivative (the message names it).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.gaussian_process import GaussianProcessRegressor
    >>> from npml.gaussian_process import predict_gradient
    >>> X = np.linspace(0, 3, 20)[:, None]
    >>> gp = GaussianProcessRegressor(optimizer=None).fit(X, np.sin(X[:, 0]))
    >>> bool(abs(predict_gradient(gp, [[1.0]])[0, 0] - np.cos(1.0)) < 1e-3)
    True
    """
    return _derivative(model, X, 1)


def predict_hessian(model, X) -> np.ndarray:
    """Hessian of the posterior mean with respect to the input.

    Parameters
    ----------
    model : fitted GaussianProcessRegressor or npml kernel-expansion model
    X : array-like of shape (n_samples, n_features)

    Returns
    -------
    hess : ndarray of shape (n_samples, n_features, n_features) or
        (n_samples, n_features, n_features, n_targets)
        The trailing axis is present for models with several targets.
    """
    return _derivative(model, X, 2)
