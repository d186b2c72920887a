"""Laplacian regularised least squares (Belkin, Niyogi & Sindhwani 2006)."""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.gaussian_process.kernels import RBF, Kernel
from sklearn.neighbors import NearestNeighbors
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils import check_array_arg, check_bool_array_arg
from ._graphs import knn_graph
from ._validation import check_partial_labels

__all__ = ["LaplacianRLS", "default_length_scale", "graph_laplacian"]


def graph_laplacian(W, normalized: bool = True) -> np.ndarray:
    """Dense graph Laplacian ``D - W`` or ``I - D^{-1/2} W D^{-1/2}`` (isolated nodes: 0).

    Parameters
    ----------
    W : array-like or sparse matrix of shape (n, n)
        Finite, non-negative affinities.
    normalized : bool, default=True

    Returns
    -------
    L : ndarray of shape (n, n)
    """
    if sp.issparse(W):
        data = check_array_arg(W.tocsr().data, "W", allow_empty=True)
        if data.size and data.min() < 0:
            raise ValueError("W must hold non-negative affinities; got negative entries.")
        W = W.toarray()
    W = check_array_arg(W, "W", ndim=2)
    if W.shape[0] != W.shape[1]:
        raise ValueError(f"W must be a square affinity matrix; got shape {W.shape}.")
    if W.min() < 0:
        raise ValueError("W must hold non-negative affinities; got negative entries.")
    if not isinstance(normalized, bool | np.bool_):
        raise ValueError(f"normalized must be True or False; got {normalized!r}.")
    d = W.sum(1)
    if not normalized:
        return np.diag(d) - W
    inv = np.divide(1.0, np.sqrt(d), out=np.zeros_like(d), where=d > 0)
    return np.diag((d > 0).astype(float)) - inv[:, None] * W * inv[None, :]


#: The default RBF length scale is this multiple of the median distance to the
#: ``n_neighbors``-th neighbour (see ``LaplacianRLS`` for how it was chosen).
LENGTH_SCALE_FACTOR = 1.0


def default_length_scale(X: np.ndarray, n_neighbors: int) -> float:
    """``LENGTH_SCALE_FACTOR`` x the median distance from a point to its k-th neighbour.

    A local scale: the RBF then has the reach of the graph's edges, so the ambient norm does
    not smooth across gaps that the graph respects (the median *pairwise* distance, the
    previous default, spans a whole two-moons data set).
    """
    k = min(n_neighbors, X.shape[0] - 1)
    if k < 1:
        return 1.0
    dist, _ = NearestNeighbors(n_neighbors=k + 1).fit(X).kneighbors(X)
    d = dist[:, -1]
    d = d[d > 0]
    return float(LENGTH_SCALE_FACTOR * np.median(d)) if d.size else 1.0


def _median_kth_distance(W, X: np.ndarray, n_neighbors: int) -> float:
    """``default_length_scale`` from an already built symmetric k-NN graph of X.

    Row i of ``max(W, W^T)`` holds its own k neighbours plus the points that chose it; its
    k-th smallest edge length is the distance to its k-th neighbour, as a direct search
    gives (the heat weights are decreasing in the distance, so they order the edges).
    """
    k = min(n_neighbors, X.shape[0] - 1)
    if k < 1 or W is None:
        return default_length_scale(X, n_neighbors)
    W = W.tocsr()
    if np.diff(W.indptr).min() < k:  # underflowed heat weights were dropped: search again
        return default_length_scale(X, n_neighbors)
    kth = np.empty(X.shape[0])
    for i in range(X.shape[0]):
        cols = W.indices[W.indptr[i] : W.indptr[i + 1]]
        w = W.data[W.indptr[i] : W.indptr[i + 1]]
        j = cols[np.argsort(-w, kind="stable")[k - 1]]
        kth[i] = np.sqrt(np.sum((X[i] - X[j]) ** 2))
    kth = kth[kth > 0]
    return float(LENGTH_SCALE_FACTOR * np.median(kth)) if kth.size else 1.0


class LaplacianRLS(ClassifierMixin, BaseEstimator):
    """Laplacian RLS: kernel least squares with ambient and intrinsic (graph) regularisation.

    With l labelled and u unlabelled points, ``f(x) = sum_i alpha_i k(x, x_i)`` over all
    n = l + u points minimises ``1/l sum_L (y_i - f(x_i))^2 + gamma_A ||f||_K^2 +
    gamma_I / n^2 f^T L f``, whose solution is
    ``alpha = (J K + gamma_A l I + gamma_I l / n^2 L K)^{-1} Y`` with J selecting the
    labelled points (Belkin et al. 2006, eq. 35).  The intrinsic term is kept whenever
    ``gamma_intrinsic > 0``, also when every point is labelled.  Several classes are handled
    one-vs-rest (targets +1 / -1); :meth:`fit_targets` fits any real target columns with
    one shared solve.  With ``gamma_intrinsic=0`` it is kernel ridge regression on the
    labelled points with regularisation ``gamma_A l``.

    How the defaults were chosen: on two moons (400 points, noise 0.05) with **one** label
    per class, over 3 data seeds x 8 random label pairs, the unnormalised Laplacian with an
    RBF length scale of 1-2x the median distance to the 7th neighbour (about 0.085 there)
    classified every point correctly for gamma_I in [1e2, 1e4] and gamma_A = 1e-4, while
    the previous defaults (normalised Laplacian, median pairwise distance 1.15) got
    0.37-1.0 (mean 0.62).  The same settings were then checked on load_digits and the
    eight SSL-book sets (10 and 100 labels, 3 splits each) against the previous defaults
    (README, semi-supervised section): a trade-off with about the same mean accuracy, better
    where classes follow a manifold (load_digits 0.685 -> 0.856 at 10 labels, Digit1, COIL),
    worse on cluster-type sets (g241c 0.706 -> 0.555 at 100 labels, Text, g241n), where a
    wider kernel such as ``RBF(median pairwise distance)`` (the previous default) is better.

    Parameters
    ----------
    kernel : sklearn kernel, default=None
        ``None``: ``RBF`` with length scale ``LENGTH_SCALE_FACTOR`` (1.0) times the median
        distance from a training point to its ``n_neighbors``-th neighbour.
    gamma_ambient : float, default=1e-4
    gamma_intrinsic : float, default=1e3
        The defaults trust the graph much more than the ambient norm; tune both by
        cross-validation on real data.
    n_neighbors : int, default=7
        k of the symmetric k-NN graph (heat-kernel edge weights, width from the median
        squared edge length).
    laplacian : {"unnormalized", "normalized"}, default="unnormalized"
        ``D - W`` or ``I - D^{-1/2} W D^{-1/2}``.
    laplacian_power : int, default=1
        Use L^p (iterated Laplacians).
    n_jobs : int or None, default=None
        Threads of the k-NN search (scikit-learn's meaning).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    dual_coef_ : ndarray of shape (n_samples, n_columns)
        alpha; one column (binary) or one per class (or per target column).
    X_train_ : ndarray of shape (n_samples, n_features)
        The training points (the expansion's centres).
    transduction_ : ndarray of shape (n_samples,)
        Labels of the training points: the given label where there is one, else the
        prediction.
    kernel_ : Kernel
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.datasets import make_moons
    >>> from npml.semi_supervised import LaplacianRLS
    >>> X, y = make_moons(400, noise=0.05, random_state=0)
    >>> y_partial = np.full(400, -1)
    >>> y_partial[[0, 1]] = y[[0, 1]]  # one label per class
    >>> sorted(y[[0, 1]].tolist())
    [0, 1]
    >>> model = LaplacianRLS().fit(X, y_partial)
    >>> float((model.transduction_ == y).mean())
    1.0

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
        "n_jobs": [None, Integral],
    }

    def __init__(
        self,
        kernel=None,
        *,
        gamma_ambient=1e-4,
        gamma_intrinsic=1e3,
        n_neighbors=7,
        laplacian="unnormalized",
        laplacian_power=1,
        n_jobs=None,
    ):
        self.kernel = kernel
        self.gamma_ambient = gamma_ambient
        self.gamma_intrinsic = gamma_intrinsic
        self.n_neighbors = n_neighbors
        self.laplacian = laplacian
        self.laplacian_power = laplacian_power
        self.n_jobs = n_jobs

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
        lab, classes = check_partial_labels(y, "LaplacianRLS")
        if classes.size == 2:
            Y = np.where(y == classes[1], 1.0, -1.0)[:, None]
        else:
            Y = np.where(y[:, None] == classes[None, :], 1.0, -1.0)
        Y[~lab] = 0.0
        F = self._solve(X, Y, lab)
        pred = classes[(F[:, 0] > 0).astype(int)] if classes.size == 2 else classes[F.argmax(1)]
        self.classes_ = classes
        self.transduction_ = np.where(lab, y, pred)
        return self

    def fit_targets(self, X, Y, labelled):
        """Fit one LapRLS function per column of real targets, sharing one solve.

        The system depends on X and the labelled set only, so m binary (or real) problems
        on the same points cost one O(n^3) factorisation.  After it,
        :meth:`decision_function` returns shape (n_samples, m); ``predict`` and
        ``classes_`` belong to :meth:`fit` only.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        Y : array-like of shape (n_samples, m) or (n_samples,)
            Targets of the labelled rows (the unlabelled rows are ignored).
        labelled : array-like of bool, shape (n_samples,)
            Which rows carry a target (at least one).

        Returns
        -------
        self : LaplacianRLS
        """
        self._validate_params()
        X = validate_data(self, X, dtype=np.float64)
        lab = check_bool_array_arg(labelled, "labelled")
        # unlabelled rows of Y are ignored (they may hold NaN); the labelled ones are checked
        Y = check_array_arg(Y, "Y", ndim=(1, 2), finite=False)
        Y = Y[:, None] if Y.ndim == 1 else Y
        if Y.shape[0] != X.shape[0] or lab.shape[0] != X.shape[0]:
            raise ValueError(
                f"X, Y and labelled must have the same number of rows: X has {X.shape[0]}, "
                f"Y has shape {Y.shape}, labelled has shape {lab.shape}."
            )
        if not lab.any():
            raise ValueError("labelled has no True entry; mark at least one labelled row.")
        Y = Y.copy()
        Y[~lab] = 0.0
        check_array_arg(Y, "Y", ndim=2)
        self._solve(X, Y, lab)
        for attr in ("classes_", "transduction_"):
            self.__dict__.pop(attr, None)  # those of an earlier fit() no longer apply
        return self

    def _solve(self, X, Y, lab):
        """alpha for the target matrix Y (n, n_columns); returns the training outputs K alpha."""
        W = None
        if self.kernel is None or self.gamma_intrinsic > 0:
            # one neighbour search serves the graph and the default length scale
            W = knn_graph(X, self.n_neighbors, weights="rbf", n_jobs=self.n_jobs)
        if self.kernel is None:
            kernel = RBF(_median_kth_distance(W, X, self.n_neighbors))
        else:
            kernel = self.kernel
        n, n_lab = X.shape[0], int(lab.sum())
        K = kernel(X)
        M = K * lab[:, None] + self.gamma_ambient * n_lab * np.eye(n)
        if self.gamma_intrinsic > 0:
            L = graph_laplacian(W, normalized=self.laplacian == "normalized")
            L = np.linalg.matrix_power(L, self.laplacian_power)
            M += (self.gamma_intrinsic * n_lab / n**2) * (L @ K)
        alpha = solve(M, Y)
        self.dual_coef_ = alpha
        self.kernel_ = kernel
        self.X_train_ = X
        return K @ alpha

    @property
    def X_fit_(self):
        """Deprecated alias of ``X_train_`` (the semi-supervised family's one name)."""
        warnings.warn(
            "LaplacianRLS.X_fit_ is deprecated; use X_train_.", FutureWarning, stacklevel=2
        )
        return self.X_train_

    def decision_function(self, X):
        """``f(x)``: shape (n_samples,) for two classes, else (n_samples, n_columns)."""
        check_is_fitted(self, "dual_coef_")
        X = validate_data(self, X, reset=False)
        F = self.kernel_(X, self.X_train_) @ self.dual_coef_
        binary = getattr(self, "classes_", None) is not None and self.classes_.size == 2
        return F[:, 0] if binary else F

    def predict(self, X):
        """Class labels (after :meth:`fit`), shape (n_samples,)."""
        check_is_fitted(self, "classes_")
        F = self.decision_function(X)
        if F.ndim == 1:
            return self.classes_[(F > 0).astype(int)]
        return self.classes_[np.argmax(F, 1)]
