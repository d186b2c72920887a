"""Gradients and Hessians of a GP posterior mean with respect to the input.

A posterior mean that is a kernel expansion ``mean(x) = s * sum_j w_j k(x, c_j) + o`` has

    grad mean(x) = s * sum_j w_j  d k(x, c_j) / dx,
    hess mean(x) = s * sum_j w_j  d^2 k(x, c_j) / dx dx^T,

with the kernel derivatives of :mod:`npml.gaussian_process._kernels`.  This covers
scikit-learn's ``GaussianProcessRegressor`` (``s`` and ``o`` undo ``normalize_y``) and every
npml model that exposes ``_kernel_expansion()``.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.utils.validation import check_array, check_is_fitted

from ._kernels import check_supported_kernel, kernel_derivatives

__all__ = ["kernel_expansion", "predict_gradient", "predict_hessian"]

# Bound on the entries of one (chunk, n_centres, d, d) derivative block.
_BLOCK_ENTRIES = 4_000_000


def kernel_expansion(model):
    """Describe a fitted model's posterior mean as a kernel expansion.

    Parameters
    ----------
    model : fitted GaussianProcessRegressor or npml kernel-expansion model

    Returns
    -------
    kernel : Kernel
    centres : ndarray of shape (m, d)
    weights : ndarray of shape (m, n_targets)
    scale : ndarray of shape (n_targets,)
    offset : ndarray of shape (n_targets,)
    squeeze : bool
        True when the model predicts a 1-D array (a single target).
    """
    if isinstance(model, GaussianProcessRegressor):
        check_is_fitted(model, "alpha_")
        if not hasattr(model, "X_train_") or not hasattr(model, "kernel_"):
            raise ValueError("the GaussianProcessRegressor has no training data to expand.")
        w = np.asarray(model.alpha_, dtype=float)
        w = w[:, None] if w.ndim == 1 else w
        n_t = w.shape[1]
        scale = np.broadcast_to(np.asarray(model._y_train_std, dtype=float), (n_t,))
        offset = np.broadcast_to(np.asarray(model._y_train_mean, dtype=float), (n_t,))
        return model.kernel_, np.asarray(model.X_train_, float), w, scale, offset, n_t == 1
    if hasattr(model, "_kernel_expansion"):
        return model._kernel_expansion()
    raise TypeError(
        f"{type(model).__name__} is not a kernel-expansion model; predict_gradient and "
        "predict_hessian accept a fitted sklearn GaussianProcessRegressor or an npml GP model."
    )


def _derivative(model, X, order: int) -> np.ndarray:
    kernel, centres, w, scale, _, squeeze = kernel_expansion(model)
    check_supported_kernel(kernel)
    X = check_array(X, dtype=float)
    if X.shape[1] != centres.shape[1]:
        raise ValueError(
            f"X has {X.shape[1]} features, but the model was fitted with {centres.shape[1]}."
        )
    n, d = X.shape
    m = max(centres.shape[0], 1)
    n_t = w.shape[1]
    out = np.empty((n, d, n_t) if order == 1 else (n, d, d, n_t))
    ws = w * scale[None, :]
    chunk = max(1, _BLOCK_ENTRIES // (m * d**order))
    for start in range(0, n, chunk):
        sl = slice(start, min(n, start + chunk))
        _, G, H = kernel_derivatives(kernel, X[sl], centres, order)
        if order == 1:
            out[sl] = np.einsum("nmd,mt->ndt", G, ws)
        else:
            out[sl] = np.einsum("nmab,mt->nabt", H, ws)
    return out[..., 0] if squeeze else out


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
