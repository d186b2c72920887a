"""Laplacian regularised least squares (Belkin, Niyogi & Sindhwani 2006)."""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.gaussian_process.kernels import RBF, Kernel
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ..kernels import median_pairwise_distance
from ._graphs import knn_graph
from ._validation import check_partial_labels

__all__ = ["LaplacianRLS", "graph_laplacian"]


def graph_laplacian(W, normalized: bool = True) -> np.ndarray:
    """Dense graph Laplacian ``D - W`` or ``I - D^{-1/2} W D^{-1/2}`` (isolated nodes: 0)."""
    W = W.toarray() if sp.issparse(W) else np.asarray(W)
    d = W.sum(1)
    if not normalized:
        return np.diag(d) - W
    inv = np.divide(1.0, np.sqrt(d), out=np.zeros_like(d), where=d > 0)
    return np.diag((d > 0).astype(float)) - inv[:, None] * W * inv[None, :]


class LaplacianRLS(ClassifierMixin, BaseEstimator):
    """Laplacian RLS: kernel least squares with ambient and intrinsic (graph) regularisation.

    With l labelled and u unlabelled points, ``f(x) = sum_i alpha_i k(x, x_i)`` over all l + u
    points minimises ``1/l sum_L (y_i - f(x_i))^2 + gamma_A ||f||_K^2 +
    gamma_I / (l + u)^2 f^T L f``, whose solution is
    ``alpha = (J K + gamma_A l I + gamma_I l / (l + u)^2 L K)^{-1} Y`` with J selecting the
    labelled points.  Several classes are handled one-vs-rest (targets +1 / -1).  With
    ``gamma_intrinsic=0`` it is kernel ridge regression on the labelled points with
    regularisation ``gamma_A l``.

    Parameters
    ----------
    kernel : sklearn kernel, default=None
        ``None``: ``RBF`` with the median pairwise distance as length scale.
    gamma_ambient : float, default=1e-4
    gamma_intrinsic : float, default=1e3
        The defaults trust the graph much more than the ambient norm (on two moons with two
        labels per class they reach 100%); tune both by cross-validation on real data.
    n_neighbors : int, default=7
        k of the symmetric k-NN graph (RBF edge weights).
    laplacian : {"normalized", "unnormalized"}, default="normalized"
    laplacian_power : int, default=1
        Use L^p (iterated Laplacians).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    dual_coef_ : ndarray of shape (n_samples, n_columns)
        alpha; one column (binary) or one per class.
    X_fit_ : ndarray of shape (n_samples, n_features)
    kernel_ : Kernel

    References
    ----------
    M. Belkin, P. Niyogi and V. Sindhwani. Manifold regularization: a geometric framework for
    learning from labeled and unlabeled examples. JMLR 7, 2006.
    """

    _parameter_constraints: ClassVar[dict] = {
        "kernel": [None, Kernel],
        "gamma_ambient": [Interval(Real, 0, None, closed="neither")],
        "gamma_intrinsic": [Interval(Real, 0, None, closed="left")],
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "laplacian": [StrOptions({"normalized", "unnormalized"})],
        "laplacian_power": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(
        self,
        kernel=None,
        *,
        gamma_ambient=1e-4,
        gamma_intrinsic=1e3,
        n_neighbors=7,
        laplacian="normalized",
        laplacian_power=1,
    ):
        self.kernel = kernel
        self.gamma_ambient = gamma_ambient
        self.gamma_intrinsic = gamma_intrinsic
        self.n_neighbors = n_neighbors
        self.laplacian = laplacian
        self.laplacian_power = laplacian_power

    def fit(self, X, y):
        """Fit on labelled (y != -1) and unlabelled (y == -1) points.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)

        Returns
        -------
        self : LaplacianRLS
        """
        self._validate_params()
        X, y = validate_data(self, X, y)
        lab, self.classes_ = check_partial_labels(y, "LaplacianRLS")
        self._solve(X, self._targets(y, lab), lab)
        return self

    def _solve(self, X, Y, lab):
        """alpha for the target matrix Y (n, n_columns); the system depends on X and lab only,
        so several binary problems on the same points share one solve."""
        if self.kernel is None:
            # a subsample keeps the O(n^2) distance computation small
            self.kernel_ = RBF(median_pairwise_distance(X[:: max(1, X.shape[0] // 500)]))
        else:
            self.kernel_ = self.kernel
        n, n_lab = X.shape[0], int(lab.sum())
        K = self.kernel_(X)
        M = K * lab[:, None] + self.gamma_ambient * n_lab * np.eye(n)
        if self.gamma_intrinsic > 0 and n > n_lab:
            L = graph_laplacian(
                knn_graph(X, self.n_neighbors, weights="rbf"),
                normalized=self.laplacian == "normalized",
            )
            L = np.linalg.matrix_power(L, self.laplacian_power)
            M += (self.gamma_intrinsic * n_lab / n**2) * (L @ K)
        self.dual_coef_ = solve(M, Y)
        self.X_fit_ = X

    def _targets(self, y, lab):
        if self.classes_.size == 2:
            Y = np.where(y == self.classes_[1], 1.0, -1.0)[:, None]
        else:
            Y = np.where(y[:, None] == self.classes_[None, :], 1.0, -1.0)
        Y[~lab] = 0.0
        return Y

    def decision_function(self, X):
        """``f(x)``: shape (n_samples,) for two classes, (n_samples, n_classes) otherwise."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        F = self.kernel_(X, self.X_fit_) @ self.dual_coef_
        return F[:, 0] if F.shape[1] == 1 else F

    def predict(self, X):
        F = self.decision_function(X)
        if F.ndim == 1:
            return self.classes_[(F > 0).astype(int)]
        return self.classes_[np.argmax(F, 1)]
