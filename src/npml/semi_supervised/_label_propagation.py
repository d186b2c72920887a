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

npml solves each closed form (``method="closed-form"``, default) as one symmetric positive
definite system per graph component that holds several classes (see
``harmonic_solution``), by sparse LU or preconditioned block CG (``_solvers``: symmetric SOR
with Eisenstat's trick up to 4 class columns, Jacobi above; for
T = P one class column fewer, since the rows of the solution sum to one), or
runs Algorithm 2 (``method="iterative"``); tests check that each iteration converges to the
closed form stated above.  Points in a connected component without any
labelled point are reported as unknown: -1 in ``transduction_`` and an all-zero row of
``label_distributions_``, never silently class 0.
"""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.neighbors import NearestNeighbors
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils import effective_n_jobs
from ..utils._sklearn_compat import Interval, StrOptions, validate_params
from ._components import graph_components
from ._graphs import KNN_ALGORITHMS, affinity_matrix, callable_affinity, rbf_graph
from ._solvers import _REORDER_MIN, block_pcg
from ._validation import check_partial_labels

__all__ = ["LabelPropagation", "harmonic_solution"]

#: Unlabelled points up to which the closed form uses a sparse LU factorisation.
_DIRECT_MAX = 20_000
#: Relative residual (per class column) at which conjugate gradients stop.  Measured at 10^5
#: points, 1% labels, 10-NN graphs, against a solve to 1e-10: blobs, mixture, moons-10d and
#: swiss roll give every label of the tight solve and label distributions within 2.3e-5
#: (worst: swiss roll) at 1e-5, in 41 / 47 / 76 / 95 iterations (60 / 60 / 105 / 131 at
#: 1e-7, with distributions within 3.4e-7); at 1e-4 one swiss-roll label in 10^5 flips.
_CG_RTOL = 1e-5


def harmonic_solution(
    W: sp.csr_matrix,
    labelled: np.ndarray,
    U: np.ndarray,
    Y_L: np.ndarray,
    comp: np.ndarray,
    *,
    variant: str = "zhu",
    normalize: bool = True,
    max_iter: int = 1000,
) -> tuple[np.ndarray, int]:
    """Closed-form fixed point of Algorithm 2 on the unlabelled points ``U``.

    Every case is one symmetric positive definite solve ``A G = R`` with
    ``A = diag(a) - W_UU`` (substituting ``F_U = D_U G`` for T = P^T):

    * ``zhu``: ``a = d_U``, ``R = W_UL Y_L``, ``F_U = G``;
    * ``zhu-ghahramani``: ``R = W_UL D_L^{-1} Y_L``, ``F_U = D_U G`` and ``a = d_U`` without
      the row normalisation, ``a = s * d_U`` with it (``s = P^T_U 1``).  ``diag(s) - P^T_UU``
      is a nonsingular M-matrix (row-diagonally dominant, strictly where a row has a labelled
      neighbour), so its column scaling A is a symmetric M-matrix: positive definite.

    A is block diagonal over the graph's connected components, and a component whose
    labelled points all carry one class gets that class exactly (its other columns are zero),
    so only components holding several classes are solved, and only for their classes.

    Parameters
    ----------
    W : sparse matrix of shape (n, n)
        Symmetric affinities without self-loops.
    labelled, U : ndarray of bool, shape (n,)
        Labelled points, and the unlabelled points to solve for (all in components with a
        labelled point).
    Y_L : ndarray of shape (n_labelled, n_classes)
        One-hot labels.
    comp : ndarray of int, shape (n,)
        Connected-component label of every point.
    max_iter : int, default=1000
        Iteration limit of conjugate gradients (used above ``_DIRECT_MAX`` unknowns).

    Returns
    -------
    F_U : ndarray of shape (U.sum(), n_classes)
        Unnormalised class scores (positive multiples of each row's distribution).
    n_iter : int
        Conjugate-gradient iterations (0 for the sparse LU, or when nothing is solved).
    """
    n_comp = int(comp.max()) + 1
    n_classes = Y_L.shape[1]
    counts = np.zeros((n_comp, n_classes))
    np.add.at(counts, comp[labelled], Y_L)
    present = counts > 0
    single = present.sum(1) == 1
    F = np.zeros((int(U.sum()), n_classes))
    comp_U = comp[U]
    one = single[comp_U]
    F[one] = present[comp_U[one]]
    solve = ~one
    if not solve.any():
        return F, 0
    idx_U = np.flatnonzero(U)[solve]
    direct = idx_U.size <= _DIRECT_MAX
    if not direct and idx_U.size >= _REORDER_MIN:
        # Renumber the unknowns once, by reverse Cuthill-McKee of the whole graph restricted
        # to them, before slicing (memory locality of the CG products; one slicing instead
        # of slicing, then permuting the slice).
        member = np.zeros(W.shape[0], dtype=bool)
        member[idx_U] = True
        order = reverse_cuthill_mckee(W, symmetric_mode=True)
        idx_U = order[member[order]]
    row_in_F = np.empty(W.shape[0], dtype=np.intp)
    row_in_F[np.flatnonzero(U)] = np.arange(F.shape[0])
    idx_L = np.flatnonzero(labelled)
    cols = np.flatnonzero(present[~single].any(0))
    d = np.asarray(W.sum(1)).ravel()
    W_U = W[idx_U]
    W_UU = W_U[:, idx_U]
    W_UL = W_U[:, idx_L]
    rhs_L = Y_L[:, cols]
    if variant == "zhu-ghahramani":
        rhs_L = rhs_L / d[idx_L, None]
    R = np.asarray(W_UL @ rhs_L)
    a = d[idx_U]
    if variant == "zhu-ghahramani" and normalize:
        # s_i = sum_j P_ji over all j: the row sums of P^T on the unlabelled rows
        s = np.asarray(W_U @ (1.0 / np.where(d > 0, d, 1.0))).ravel()
        a = s * a
    n_iter = 0
    if direct:
        # A = diag(a) - W_UU is symmetric positive definite: no pivoting, and a
        # minimum-degree ordering of A + A^T (measured 40% faster than the default COLAMD
        # on the digits graph, with 40% less fill).
        A = (sp.diags(a) - W_UU).tocsc()
        lu = splu(
            A,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
        G = lu.solve(R)
    else:
        # A direct factorisation of a large k-NN Laplacian fills in badly; CG on the SPD
        # block needs only sweeps over, or products with, W_UU (SSOR or Jacobi).
        def cg(rhs):
            return block_pcg(W_UU, rhs, a, _CG_RTOL, max_iter, reorder=False, off_diagonal=True)

        if variant == "zhu" and cols.size > 1:
            # For T = P the rows of G sum to one exactly (A 1 = W_UL 1 = R 1: a solved
            # row's neighbours are labelled with a class of ``cols`` or solved themselves),
            # so one column fewer is solved and the last is the complement (2 classes: half
            # the sparse-product work).
            G = np.empty((R.shape[0], cols.size))
            G[:, :-1], n_iter = cg(R[:, :-1])
            # (clipped: where the last class is absent, CG's rounding must not go below 0)
            G[:, -1] = np.maximum(1.0 - G[:, :-1].sum(1), 0.0)
        else:
            G, n_iter = cg(R)
    if variant == "zhu-ghahramani":
        G *= d[idx_U, None]  # F_U = D_U G
    F[np.ix_(row_in_F[idx_U], cols)] = G
    return F, n_iter


def _predict_index(X, n_jobs: int):
    """The neighbour index of the training points that ``predict`` queries.

    A ``cKDTree`` (unbalanced, without compacted nodes: 0.02 s to build for 10^5 points in
    10-D against 0.11 s for scikit-learn's KD-tree, a visible share of a 1.5 s fit) for
    dense data of up to 16 features; scikit-learn's ``NearestNeighbors`` otherwise (brute
    force for sparse rows).
    """
    if not sp.issparse(X) and X.shape[1] <= 16:
        return cKDTree(X, balanced_tree=False, compact_nodes=False)
    return NearestNeighbors(algorithm="brute" if sp.issparse(X) else "auto", n_jobs=n_jobs).fit(X)


class LabelPropagation(ClassifierMixin, BaseEstimator):
    """Graph label propagation with the Zhu (T = P) or Zhu–Ghahramani (T = P^T) transition.

    Parameters
    ----------
    kernel : {"knn", "rbf"} or callable, default="knn"
        Affinity: a symmetric k-NN graph (sparse, O(n k)), dense RBF affinities, or a
        callable ``(X, Y) -> affinity matrix`` of shape (len(X), len(Y)), dense or sparse,
        any float dtype.  As in scikit-learn, prediction calls ``kernel(X_train_, X_new)``
        and uses its transpose.
    variant : {"zhu", "zhu-ghahramani"}, default="zhu"
        T = P (Zhu 2005) or T = P^T (Zhu & Ghahramani 2002).
    method : {"closed-form", "iterative"}, default="closed-form"
        Solve the fixed point directly (sparse LU up to 20,000 unlabelled points, block
        conjugate gradients above), or run Algorithm 2.
    normalize : bool, default=True
        The parenthesised row-normalisation of Algorithm 2 (see the module docstring for
        what it changes); it also decides which closed form ``method="closed-form"`` solves.
    class_mass_normalization : bool, default=False
        Rescale each class's column so that the predicted class masses match the labelled
        class proportions (Zhu, Ghahramani & Lafferty 2003) before taking the argmax.
    n_neighbors : int, default=7
    knn_algorithm : {"auto", "kd_tree", "ball_tree", "brute", "nn_descent", "rp_forest"}, \
default="auto"
        Neighbour search of ``kernel="knn"`` (see :func:`knn_graph`): ``"auto"`` is exact
        below 30,000 points or 6 features and NN-descent (approximate, the measured faster
        choice) above; sparse rows are searched exactly up to a measured cost per row
        (:func:`sparse_exact_cost`), by npml's random-projection forest (approximate)
        above.
    random_state : int, RandomState instance or None, default=None
        Seed of the approximate searches; unused by the exact ones.
    gamma : float, default=20.0
        RBF width for ``kernel="rbf"``.
    max_iter : int, default=1000
        Iteration limit of Algorithm 2 (``method="iterative"``) and of conjugate gradients;
        reaching it issues a ``ConvergenceWarning``.
    tol : float, default=1e-6
        Convergence threshold of the iteration (max absolute change).
    n_jobs : int or None, default=None
        Threads of the neighbour searches (scikit-learn's meaning: None = 1 unless in a
        joblib context, -1 = all cores).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    label_distributions_ : ndarray of shape (n_samples, n_classes)
        Rows sum to one, except all-zero rows of unknown points.
    transduction_ : ndarray of shape (n_samples,)
        Labels of the training points (-1 for unknown).
    n_iter_ : int
        Iterations run: of Algorithm 2, or of conjugate gradients (1 for a direct solve).
    X_train_ : ndarray or sparse matrix of shape (n_samples, n_features)
        The training points.
    nn_index_ : scipy.spatial.cKDTree, NearestNeighbors or None
        The neighbour index of the training points used by ``predict`` (``kernel="knn"``),
        built once in ``fit``: a ``cKDTree`` for dense data of up to 16 features, else a
        ``NearestNeighbors``.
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
        "knn_algorithm": [StrOptions(set(KNN_ALGORITHMS))],
        "random_state": ["random_state"],
        "gamma": [Interval(Real, 0, None, closed="neither")],
        "max_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
        "n_jobs": [None, Integral],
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
        knn_algorithm="auto",
        random_state=None,
        gamma=20.0,
        max_iter=1000,
        tol=1e-6,
        n_jobs=None,
    ):
        self.kernel = kernel
        self.variant = variant
        self.method = method
        self.normalize = normalize
        self.class_mass_normalization = class_mass_normalization
        self.n_neighbors = n_neighbors
        self.knn_algorithm = knn_algorithm
        self.random_state = random_state
        self.gamma = gamma
        self.max_iter = max_iter
        self.tol = tol
        self.n_jobs = n_jobs

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True  # the k-NN and callable kernels take CSR rows
        return tags

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y):
        """Propagate the labels of ``y`` (-1 = unlabelled) over the graph of ``X``.

        Parameters
        ----------
        X : array-like or sparse matrix of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
            Class labels, -1 for unlabelled points.

        Returns
        -------
        self : LabelPropagation
        """
        validate_params(self)
        n_jobs = effective_n_jobs(self.n_jobs)
        X, y = validate_data(self, X, y, accept_sparse="csr", dtype=np.float64)
        labelled, classes = check_partial_labels(y, "LabelPropagation", min_classes=1)
        W = affinity_matrix(
            X,
            self.kernel,
            n_neighbors=self.n_neighbors,
            gamma=self.gamma,
            knn_algorithm=self.knn_algorithm,
            random_state=self.random_state,
            n_jobs=n_jobs,
        )
        Y_L = (y[labelled][:, None] == classes[None, :]).astype(float)
        F = np.zeros((X.shape[0], classes.size))
        F[labelled] = Y_L
        # Components without a labelled point cannot receive labels: leave them at zero.
        _, comp = graph_components(W)
        reachable = np.isin(comp, np.unique(comp[labelled]))
        U = ~labelled & reachable
        n_iter = 0
        if U.any():
            if self.method == "closed-form":
                F[U], n_iter = harmonic_solution(
                    W,
                    labelled,
                    U,
                    Y_L,
                    comp,
                    variant=self.variant,
                    normalize=self.normalize,
                    max_iter=self.max_iter,
                )
            else:
                F[U], n_iter = self._iterate(W, labelled, U, Y_L)
        sums = F.sum(1, keepdims=True)
        dist = np.divide(F, sums, out=np.zeros_like(F), where=sums > 0)
        scores = dist
        if self.class_mass_normalization:
            prior = Y_L.mean(0)
            mass = dist[~labelled].sum(0)
            scores = dist * np.divide(prior, mass, out=np.ones_like(prior), where=mass > 0)
        known = dist.sum(1) > 0
        transduction = np.where(known, classes[np.argmax(scores, 1)], -1)
        transduction[labelled] = y[labelled]
        nn_index = None
        if self.kernel == "knn":
            nn_index = _predict_index(X, n_jobs)  # built once here, not on every predict
        # every fitted attribute at once: a failed fit leaves the model as it was
        self.classes_ = classes
        self.label_distributions_ = dist
        self.transduction_ = transduction
        self.n_iter_ = max(1, n_iter)  # a direct solve counts as one iteration
        self.X_train_ = X
        self.nn_index_ = nn_index
        return self

    def _transition(self, W):
        d = np.asarray(W.sum(1)).ravel()
        inv = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
        P = sp.diags(inv) @ W
        return (P if self.variant == "zhu" else P.T).tocsr()

    def _iterate(self, W, L, U, Y_L):
        T = self._transition(W)
        T_UU = T[U][:, U]
        B = np.asarray(T[U][:, L] @ Y_L)
        F = np.zeros((int(U.sum()), Y_L.shape[1]))
        it = 0
        change = np.inf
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
        if change >= self.tol:
            warnings.warn(
                f"LabelPropagation(method='iterative') stopped at max_iter={self.max_iter} "
                f"with a last change of {change:.3g} above tol={self.tol:g}; raise max_iter "
                "or use method='closed-form'.",
                ConvergenceWarning,
                stacklevel=3,
            )
        return F, it

    # ------------------------------------------------------------------ prediction
    def predict_proba(self, X):
        """Class distributions of new points from the affinities to the training points.

        Uses the training label distributions, summed over the ``n_neighbors`` nearest
        training points (``kernel="knn"``, the index built in ``fit``) or weighted by the
        RBF/callable affinities ``kernel(X_train_, X).T``; rows with no affinity to any
        training point are all zero.

        Parameters
        ----------
        X : array-like or sparse matrix of shape (n_queries, n_features)

        Returns
        -------
        proba : ndarray of shape (n_queries, n_classes)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, accept_sparse="csr", dtype=np.float64)
        if self.kernel == "knn":
            k = min(self.n_neighbors, self.X_train_.shape[0])
            if hasattr(self.nn_index_, "kneighbors"):  # NearestNeighbors
                ind = self.nn_index_.kneighbors(X, k, return_distance=False)
            else:  # cKDTree
                _, ind = self.nn_index_.query(X, k=k, workers=effective_n_jobs(self.n_jobs))
                ind = ind.reshape(X.shape[0], k)
            P = self.label_distributions_[ind].sum(1)
        elif self.kernel == "rbf":
            P = rbf_graph(X, self.gamma, self.X_train_) @ self.label_distributions_
        else:
            Wx = callable_affinity(self.kernel, self.X_train_, X)  # scikit-learn's order
            P = np.asarray(Wx.T @ self.label_distributions_)
        s = P.sum(1, keepdims=True)
        return np.divide(P, s, out=np.zeros_like(P), where=s > 0)

    def predict(self, X):
        """Labels of new points (-1 where no training point is related), (n_queries,)."""
        P = self.predict_proba(X)
        return np.where(P.sum(1) > 0, self.classes_[np.argmax(P, 1)], -1)
