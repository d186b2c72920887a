"""Label propagation, both variants of report §6.2 (Algorithm 2), iteration and closed form.

Notation: affinities W (no self-loops), degrees ``D = diag(W 1)``, ``P = D^{-1} W``; L and U
index the labelled and unlabelled points; Y_L holds one-hot labels.  Algorithm 2 repeats
``Y <- T Y``, optionally row-normalises Y, and clamps Y_L.

* ``variant="zhu"`` (Zhu 2005): T = P.  With or without the row normalisation the
  iteration converges to the harmonic solution
  ``Y_U = (I - P_UU)^{-1} P_UL Y_L = (D_U - W_UU)^{-1} W_UL Y_L = A Y_L``:
  P is row-stochastic, so the rows of the fixed point already sum to one.
* ``variant="zhu-ghahramani"`` (2002): T = P^T.  Without normalisation the fixed point is
  ``Y_U = (I - P^T_UU)^{-1} P^T_UL Y_L = D_U A D_L^{-1} Y_L`` — row by row a positive
  multiple of the report's ``A D_L^{-1} Y_L``, hence the same labels.  *With* the
  normalisation the iteration converges elsewhere: at a fixed point every row of Y_U sums to
  one, so the normaliser is the constant vector ``s = P^T_U 1`` (the column sums of P over
  the unlabelled points) and the fixed point is the linear solution
  ``Y_U = (diag(s) - P^T_UU)^{-1} P^T_UL Y_L``.  Its labels can differ from the unnormalised
  ones (on a two-Gaussian test about one point in ten does).

npml solves each closed form with a sparse factorisation (``method="closed-form"``,
default) or runs Algorithm 2 (``method="iterative"``); tests check that each iteration
converges to the closed form stated above.  Points in a connected component without any
labelled point are reported as unknown: -1 in ``transduction_`` and an all-zero row of
``label_distributions_``, never silently class 0.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import bicgstab, cg, splu
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ._graphs import affinity_matrix, rbf_graph
from ._validation import check_partial_labels

__all__ = ["LabelPropagation"]

#: Unlabelled points up to which the closed form uses a sparse LU factorisation.
_DIRECT_MAX = 20_000


class LabelPropagation(ClassifierMixin, BaseEstimator):
    """Graph label propagation with the Zhu (T = P) or Zhu–Ghahramani (T = P^T) transition.

    Parameters
    ----------
    kernel : {"knn", "rbf"} or callable, default="knn"
        Affinity: a symmetric k-NN graph (sparse, O(n k)), dense RBF affinities, or a
        callable ``(X, Y) -> affinity matrix`` (dense or sparse).
    variant : {"zhu", "zhu-ghahramani"}, default="zhu"
        T = P (Zhu 2005) or T = P^T (Zhu & Ghahramani 2002).
    method : {"closed-form", "iterative"}, default="closed-form"
        Solve the fixed point directly, or run Algorithm 2.
    normalize : bool, default=True
        The parenthesised row-normalisation of Algorithm 2 (see the module docstring for
        what it changes); it also decides which closed form ``method="closed-form"`` solves.
    class_mass_normalization : bool, default=False
        Rescale each class's column so that the predicted class masses match the labelled
        class proportions (Zhu, Ghahramani & Lafferty 2003) before taking the argmax.
    n_neighbors : int, default=7
    gamma : float, default=20.0
        RBF width for ``kernel="rbf"``.
    max_iter : int, default=1000
    tol : float, default=1e-6
        Convergence threshold of the iteration (max absolute change).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    label_distributions_ : ndarray of shape (n_samples, n_classes)
        Rows sum to one, except all-zero rows of unknown points.
    transduction_ : ndarray of shape (n_samples,)
        Labels of the training points (-1 for unknown).
    n_iter_ : int
        Iterations run (1 for the closed form: one direct sparse solve).
    X_train_ : ndarray of shape (n_samples, n_features)
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.datasets import make_moons
    >>> from npml.semi_supervised import LabelPropagation
    >>> X, y = make_moons(200, noise=0.05, random_state=0)
    >>> y_partial = np.full(200, -1)
    >>> y_partial[:10] = y[:10]
    >>> lp = LabelPropagation(n_neighbors=10).fit(X, y_partial)
    >>> float((lp.transduction_ == y).mean()) > 0.95
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "kernel": [StrOptions({"knn", "rbf"}), callable],
        "variant": [StrOptions({"zhu", "zhu-ghahramani"})],
        "method": [StrOptions({"closed-form", "iterative"})],
        "normalize": ["boolean"],
        "class_mass_normalization": ["boolean"],
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "gamma": [Interval(Real, 0, None, closed="neither")],
        "max_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
    }

    def __init__(
        self,
        kernel="knn",
        *,
        variant="zhu",
        method="closed-form",
        normalize=True,
        class_mass_normalization=False,
        n_neighbors=7,
        gamma=20.0,
        max_iter=1000,
        tol=1e-6,
    ):
        self.kernel = kernel
        self.variant = variant
        self.method = method
        self.normalize = normalize
        self.class_mass_normalization = class_mass_normalization
        self.n_neighbors = n_neighbors
        self.gamma = gamma
        self.max_iter = max_iter
        self.tol = tol

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = False
        return tags

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y):
        """Propagate the labels of ``y`` (-1 = unlabelled) over the graph of ``X``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
            Class labels, -1 for unlabelled points.

        Returns
        -------
        self : LabelPropagation
        """
        self._validate_params()
        X, y = validate_data(self, X, y)
        labelled, self.classes_ = check_partial_labels(y, "LabelPropagation", min_classes=1)
        W = affinity_matrix(X, self.kernel, n_neighbors=self.n_neighbors, gamma=self.gamma)
        Y_L = (y[labelled][:, None] == self.classes_[None, :]).astype(float)
        F = np.zeros((X.shape[0], self.classes_.size))
        F[labelled] = Y_L
        # Components without a labelled point cannot receive labels: leave them at zero.
        _, comp = connected_components(W, directed=False)
        reachable = np.isin(comp, np.unique(comp[labelled]))
        U = ~labelled & reachable
        if U.any():
            if self.method == "closed-form":
                F[U] = self._closed_form(W, labelled, U, Y_L)
                self.n_iter_ = 1
            else:
                F[U], self.n_iter_ = self._iterate(W, labelled, U, Y_L)
        else:
            self.n_iter_ = 1
        sums = F.sum(1, keepdims=True)
        dist = np.divide(F, sums, out=np.zeros_like(F), where=sums > 0)
        self.label_distributions_ = dist
        scores = dist
        if self.class_mass_normalization:
            prior = Y_L.mean(0)
            mass = dist[~labelled].sum(0)
            scores = dist * np.divide(prior, mass, out=np.ones_like(prior), where=mass > 0)
        known = dist.sum(1) > 0
        self.transduction_ = np.where(known, self.classes_[np.argmax(scores, 1)], -1)
        self.transduction_[labelled] = y[labelled]
        self.X_train_ = X
        return self

    def _transition(self, W):
        d = np.asarray(W.sum(1)).ravel()
        inv = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
        P = sp.diags(inv) @ W
        return (P if self.variant == "zhu" else P.T).tocsr()

    def _closed_form(self, W, L, U, Y_L):
        T = self._transition(W)
        T_UU = T[U][:, U]
        T_UL = T[U][:, L]
        if self.variant == "zhu-ghahramani" and self.normalize:
            diag = np.asarray(T[U].sum(1)).ravel()  # s = P^T_U 1
        else:
            diag = np.ones(int(U.sum()))
        M = (sp.diags(diag) - T_UU).tocsr()
        rhs = np.asarray(T_UL @ Y_L)
        if M.shape[0] <= _DIRECT_MAX:
            return splu(M.tocsc()).solve(rhs)
        # Large graphs: a direct factorisation fills in badly; M is a (weighted) Laplacian
        # block, well suited to preconditioned conjugate gradients (Jacobi), one per class.
        # (For T = P^T, M is not symmetric: BiCGSTAB.)
        pre = sp.diags(1.0 / M.diagonal())
        solver = cg if self.variant == "zhu" else bicgstab
        out = np.empty_like(rhs)
        for c in range(rhs.shape[1]):
            out[:, c], info = solver(M, rhs[:, c], rtol=1e-10, maxiter=10_000, M=pre)
            if info != 0:
                raise RuntimeError(f"the iterative solver did not converge (info={info}).")
        return out

    def _iterate(self, W, L, U, Y_L):
        T = self._transition(W)
        T_UU = T[U][:, U]
        B = np.asarray(T[U][:, L] @ Y_L)
        F = np.zeros((int(U.sum()), Y_L.shape[1]))
        it = 0
        while it < self.max_iter:
            it += 1
            new = T_UU @ F + B
            if self.normalize:
                s = new.sum(1, keepdims=True)
                new = np.divide(new, s, out=np.zeros_like(new), where=s > 0)
            change = np.abs(new - F).max()
            F = new
            if change < self.tol:
                break
        return F, it

    # ------------------------------------------------------------------ prediction
    def predict_proba(self, X):
        """Class distributions of new points from the affinities to the training points.

        Uses the training label distributions, weighted by the k-NN (``kernel="knn"``) or
        RBF/callable affinities of each new point; rows with no affinity to any training
        point are all zero.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        if self.kernel == "knn":
            from sklearn.neighbors import NearestNeighbors

            k = min(self.n_neighbors, self.X_train_.shape[0])
            ind = (
                NearestNeighbors(n_neighbors=k)
                .fit(self.X_train_)
                .kneighbors(X, return_distance=False)
            )
            P = self.label_distributions_[ind].sum(1)
        else:
            Wx = (
                rbf_graph(X, self.gamma, self.X_train_)
                if self.kernel == "rbf"
                else self.kernel(X, self.X_train_)
            )
            P = np.asarray(Wx @ self.label_distributions_)
        s = P.sum(1, keepdims=True)
        return np.divide(P, s, out=np.zeros_like(P), where=s > 0)

    def predict(self, X):
        """Labels of new points (-1 where no training point is related)."""
        P = self.predict_proba(X)
        return np.where(P.sum(1) > 0, self.classes_[np.argmax(P, 1)], -1)
