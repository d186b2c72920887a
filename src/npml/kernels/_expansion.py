"""Models whose posterior mean is a kernel expansion, as one public, named type.

A GP posterior mean (exact or sparse) is ``y_scale * sum_j weights_j k(x, centres_j) +
y_offset``.  Everything that differentiates a model with respect to its input
(:func:`npml.gaussian_process.predict_gradient`, the Hessian corrections of
:mod:`npml.input_noise`) reads that through :class:`KernelExpansion`.  An npml model exposes
it with a public ``kernel_expansion()`` method; scikit-learn's ``GaussianProcessRegressor``
is converted by :func:`kernel_expansion`, the one place that knows how scikit-learn stores
its target normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import Kernel
from sklearn.utils.validation import check_is_fitted

from ..utils._sklearn_compat import gpr_target_normalisation

__all__ = ["KernelExpansion", "has_kernel_expansion", "kernel_expansion"]


@dataclass(frozen=True, eq=False)
class KernelExpansion:
    """A posterior mean ``y_scale * (k(x, centres) @ weights) + y_offset``.

    Attributes
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel
    centres : ndarray of shape (n_centres, n_features)
    weights : ndarray of shape (n_centres, n_targets)
    y_scale : ndarray of shape (n_targets,)
    y_offset : ndarray of shape (n_targets,)
    squeeze : bool
        True when the model predicts a 1-D array (a single target).
    """

    kernel: Kernel
    centres: np.ndarray
    weights: np.ndarray
    y_scale: np.ndarray
    y_offset: np.ndarray
    squeeze: bool

    @property
    def n_features(self) -> int:
        return self.centres.shape[1]

    @property
    def n_targets(self) -> int:
        return self.weights.shape[1]

    def mean(self, X) -> np.ndarray:
        """The expansion evaluated at ``X`` of shape (n, n_features).

        Returns
        -------
        ndarray of shape (n,) if ``squeeze`` else (n, n_targets)
        """
        X = np.asarray(X, dtype=float)
        if self.centres.shape[0] == 0:
            out = np.zeros((X.shape[0], self.n_targets))
        else:
            out = self.kernel(X, self.centres) @ self.weights
        out = out * self.y_scale + self.y_offset
        return out[:, 0] if self.squeeze else out


def _gpr_expansion(model: GaussianProcessRegressor) -> KernelExpansion:
    check_is_fitted(model, "alpha_")
    if not hasattr(model, "X_train_") or not hasattr(model, "kernel_"):
        raise ValueError("the GaussianProcessRegressor has no training data to expand.")
    w = np.asarray(model.alpha_, dtype=float)
    w = w[:, None] if w.ndim == 1 else w
    n_t = w.shape[1]
    X = np.asarray(model.X_train_, dtype=float)
    scale, offset = np.ones(n_t), np.zeros(n_t)
    if model.normalize_y:
        scale, offset = _gpr_target_scaling(model, X, w)
    return KernelExpansion(model.kernel_, X, w, scale, offset, n_t == 1)


def _gpr_target_scaling(model, X: np.ndarray, w: np.ndarray):
    """``(y_scale, y_offset)`` that ``normalize_y=True`` applied to the targets.

    scikit-learn keeps them in private attributes, read only by
    :func:`npml.utils._sklearn_compat.gpr_target_normalisation`.  Should they move, the
    values are recovered publicly instead, by solving ``predict(x) = s * k(x, X) @ alpha + o``
    in least squares at a few training points.
    """
    n_t = w.shape[1]
    found = gpr_target_normalisation(model)
    if found is not None:
        std, mean = found
        return (
            np.broadcast_to(np.asarray(std, dtype=float), (n_t,)).copy(),
            np.broadcast_to(np.asarray(mean, dtype=float), (n_t,)).copy(),
        )
    idx = np.unique(np.linspace(0, X.shape[0] - 1, min(X.shape[0], 8)).astype(int))
    base = model.kernel_(X[idx], X) @ w  # (p, n_t)
    pred = np.asarray(model.predict(X[idx]), dtype=float).reshape(len(idx), n_t)
    scale, offset = np.ones(n_t), np.zeros(n_t)
    for t in range(n_t):
        A = np.stack([base[:, t], np.ones(len(idx))], axis=1)
        (scale[t], offset[t]), *_ = np.linalg.lstsq(A, pred[:, t], rcond=None)
    return scale, offset


def has_kernel_expansion(model) -> bool:
    """Whether :func:`kernel_expansion` accepts ``model`` (fitted or not).

    True for a ``GaussianProcessRegressor``, a :class:`KernelExpansion` and any object with a
    callable ``kernel_expansion()`` method (the protocol npml models follow).
    """
    return isinstance(model, GaussianProcessRegressor | KernelExpansion) or callable(
        getattr(model, "kernel_expansion", None)
    )


def kernel_expansion(model) -> KernelExpansion:
    """Describe a fitted model's posterior mean as a :class:`KernelExpansion`.

    Parameters
    ----------
    model : fitted GaussianProcessRegressor, a model with a ``kernel_expansion()`` method
        (for example :class:`~npml.gaussian_process.SparseOnlineGPRegressor`), or a
        KernelExpansion (returned as is)

    Returns
    -------
    KernelExpansion

    Raises
    ------
    TypeError
        If the model's mean is not a kernel expansion npml knows.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.gaussian_process import GaussianProcessRegressor
    >>> X = np.linspace(0, 1, 5)[:, None]
    >>> gp = GaussianProcessRegressor(normalize_y=True).fit(X, 3 * X[:, 0] + 2)
    >>> e = kernel_expansion(gp)
    >>> bool(np.allclose(e.mean(X), gp.predict(X)))
    True
    """
    if isinstance(model, KernelExpansion):
        return model
    if isinstance(model, GaussianProcessRegressor):
        return _gpr_expansion(model)
    method = getattr(model, "kernel_expansion", None)
    if callable(method):
        out = method()
        if isinstance(out, KernelExpansion):
            return out
    raise TypeError(
        f"{type(model).__name__} is not a kernel-expansion model; predict_gradient and "
        "predict_hessian accept a fitted sklearn GaussianProcessRegressor or an npml model "
        "with a kernel_expansion() method."
    )
