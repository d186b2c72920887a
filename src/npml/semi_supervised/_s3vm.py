"""Linear semi-supervised SVM by multi-switch transductive L2-SVM (Sindhwani & Keerthi 2006).

Written from the paper's description: the squared-hinge (L2-SVM) objective over labelled
points plus unlabelled points with guessed labels, alternated with label switching under a
class-balance constraint, and an annealed unlabelled weight.  No GPL code was consulted.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted, validate_data

from ._validation import check_partial_labels

__all__ = ["LinearS3VM", "l2svm_objective"]


def l2svm_objective(wb, X, t, c, alpha):
    """``alpha/2 ||w||^2 + sum_i c_i max(0, 1 - t_i (x_i w + b))^2`` and its gradient."""
    w, b = wb[:-1], wb[-1]
    o = X @ w + b
    m = np.maximum(0.0, 1.0 - t * o)
    f = 0.5 * alpha * w @ w + np.sum(c * m * m)
    g_o = -2.0 * c * t * m
    grad = np.empty_like(wb)
    grad[:-1] = alpha * w + X.T @ g_o
    grad[-1] = g_o.sum()
    return f, grad


#: Features up to which a Newton step forms the (d+1) x (d+1) Hessian; above, CG on
#: Hessian-vector products (sparse text has 10^4 features).
_DIRECT_FEATURES = 2000


def _line_search(r, a, c, alpha, w, dw, db_unused=None) -> float:
    """Exact minimiser s >= 0 of the piecewise-quadratic objective along a direction.

    With ``r_i = 1 - t_i o_i`` and ``a_i = t_i (X dw + db)_i``, term i is active while
    ``r_i - s a_i > 0``; the derivative ``A + B s`` is linear between the breakpoints
    ``r_i / a_i``, which are visited in increasing order with running sums.
    """
    act = (r > 0) | ((r == 0) & (a < 0))
    A = alpha * (w @ dw) - 2.0 * np.sum((c * r * a)[act])
    B = alpha * (dw @ dw) + 2.0 * np.sum((c * a * a)[act])
    with np.errstate(divide="ignore", invalid="ignore"):
        bp = np.where(a != 0, r / a, np.inf)
    cand = np.flatnonzero((bp > 0) & np.isfinite(bp))
    for i in cand[np.argsort(bp[cand], kind="stable")]:
        if B > 0 and -A / B <= bp[i]:
            return max(0.0, -A / B)
        sign = -1.0 if act[i] else 1.0  # a_i > 0: leaves the active set; a_i < 0: enters
        A += sign * (-2.0 * c[i] * r[i] * a[i])
        B += sign * (2.0 * c[i] * a[i] * a[i])
        act[i] = not act[i]
    return max(0.0, -A / B) if B > 0 else 0.0


def _train(X, t, c, alpha, wb0, max_iter):
    """Minimise ``l2svm_objective`` by finite Newton steps with exact line search.

    The squared-hinge objective is a convex piecewise quadratic: on the current active set
    (points with ``t_i o_i < 1`` and ``c_i > 0``) it is an ordinary regularised least-squares
    problem, whose minimiser gives the Newton direction (Keerthi & DeCoste 2005, the solver
    of Sindhwani & Keerthi 2006).  It stops at a stationary point (the gradient below 1e-10
    relative) or after ``max_iter`` steps, typically within 5-20 steps where L-BFGS needed
    its 200-iteration limit.  The bias is not regularised.
    """
    from scipy.linalg import cho_factor, cho_solve
    from scipy.sparse.linalg import LinearOperator, cg

    d = X.shape[1]
    wb = np.array(wb0, dtype=float)
    pos = c > 0
    f0, g = l2svm_objective(wb, X, t, c, alpha)
    scale = max(1.0, float(np.abs(g).max()))
    for _ in range(max_iter):
        o = X @ wb[:-1] + wb[-1]
        r = 1.0 - t * o
        act = pos & (r > 0)
        if np.abs(g).max() <= 1e-10 * scale:
            break
        ca = 2.0 * c[act]
        Xa = X[act]
        if d <= _DIRECT_FEATURES:
            H = np.empty((d + 1, d + 1))
            if sp.issparse(Xa):
                XtC = (Xa.T @ sp.diags(ca)).tocsr()
                H[:d, :d] = (XtC @ Xa).toarray()
            else:
                XtC = Xa.T * ca
                H[:d, :d] = XtC @ Xa
            H[:d, :d][np.diag_indices(d)] += alpha
            H[:d, d] = H[d, :d] = np.asarray(XtC.sum(1)).ravel()
            H[d, d] = ca.sum() + 1e-12  # no active point: the bias direction is flat
            step = -cho_solve(cho_factor(H), g)
        else:

            def hv(v, Xa=Xa, ca=ca):
                u = ca * (Xa @ v[:-1] + v[-1])
                out = np.empty(d + 1)
                out[:-1] = alpha * v[:-1] + Xa.T @ u
                out[-1] = u.sum() + 1e-12 * v[-1]
                return out

            op = LinearOperator((d + 1, d + 1), matvec=hv, dtype=float)
            step, _ = cg(op, -g, rtol=1e-12, maxiter=10 * (d + 1))
        dw, db = step[:-1], step[-1]
        a = t * (X @ dw + db)
        s = _line_search(np.where(pos, r, -1.0), a, c, alpha, wb[:-1], dw)
        if s == 0.0:
            break
        wb = wb + s * step
        f, g = l2svm_objective(wb, X, t, c, alpha)
        if f > f0 - 1e-15 * max(1.0, abs(f0)) and s < 1.0:
            break  # no further decrease: stationary up to round-off
        f0 = f
    return wb


class LinearS3VM(ClassifierMixin, BaseEstimator):
    """Linear semi-supervised SVM (transductive L2-SVM with multiple label switching).

    Minimises over w, b and the labels ŷ of the u unlabelled points

        alpha/2 ||w||^2 + 1/(2l) sum_L l2(y_i o_i) + lambda_u/(2u) sum_U l2(ŷ_j o_j),

    with ``l2(z) = max(0, 1 - z)^2`` and the balance constraint that a fraction ``r`` of the
    unlabelled points is positive.  Labels start from the supervised solution (top-r outputs
    positive); at each of ``n_anneal`` stages the unlabelled weight doubles towards
    ``lambda_u``, and within a stage the model is retrained after switching, at once, up to
    ``max_switches`` positive/negative pairs whose swap lowers the loss (which keeps the
    balance).  Several classes are handled one-vs-rest.  Works on dense or scipy.sparse X.

    Parameters
    ----------
    alpha : float, default=1e-2
        L2 regularisation of w.
    lambda_u : float, default=1.0
        Final weight of the unlabelled loss (0: the supervised L2-SVM).
    positive_fraction : float or None, default=None
        r; ``None`` uses the labelled class proportion (one-vs-rest: each class's).
    max_switches : int, default=10
        Pairs switched per retraining (the "multi-switch").
    n_anneal : int, default=5
        Annealing stages of the unlabelled weight.
    max_iter : int, default=200
        Finite-Newton steps per training (each an exact least-squares solve on the current
        active set and an exact line search; a training usually stops after 5-20).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    coef_ : ndarray of shape (n_columns, n_features)
    intercept_ : ndarray of shape (n_columns,)
    transduction_ : ndarray of shape (n_samples,)
        Labels given to the training points.
    n_switches_ : int
        Label pairs switched in total.
    n_iter_ : int
        Trainings of the L2-SVM (one per switching round, over all one-vs-rest columns).

    References
    ----------
    V. Sindhwani and S. S. Keerthi. Large scale semi-supervised linear SVMs. SIGIR 2006.
    """

    _parameter_constraints: ClassVar[dict] = {
        "alpha": [Interval(Real, 0, None, closed="neither")],
        "lambda_u": [Interval(Real, 0, None, closed="left")],
        "positive_fraction": [None, Interval(Real, 0, 1, closed="neither")],
        "max_switches": [Interval(Integral, 1, None, closed="left")],
        "n_anneal": [Interval(Integral, 1, None, closed="left")],
        "max_iter": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(
        self,
        *,
        alpha=1e-2,
        lambda_u=1.0,
        positive_fraction=None,
        max_switches=10,
        n_anneal=5,
        max_iter=200,
    ):
        self.alpha = alpha
        self.lambda_u = lambda_u
        self.positive_fraction = positive_fraction
        self.max_switches = max_switches
        self.n_anneal = n_anneal
        self.max_iter = max_iter

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True
        return tags

    def fit(self, X, y):
        """Fit on labelled (y != -1) and unlabelled (y == -1) rows of X (dense or sparse)."""
        self._validate_params()
        X, y = validate_data(self, X, y, accept_sparse="csr")
        lab, self.classes_ = check_partial_labels(y, "LinearS3VM")
        columns = [self.classes_[1]] if self.classes_.size == 2 else list(self.classes_)
        coefs, intercepts, outputs = [], [], []
        self.n_switches_ = 0
        self.n_iter_ = 0
        for cls in columns:
            t = np.where(y == cls, 1.0, -1.0)
            wb, o = self._fit_binary(X, t, lab)
            coefs.append(wb[:-1])
            intercepts.append(wb[-1])
            outputs.append(o)
        self.coef_ = np.array(coefs)
        self.intercept_ = np.array(intercepts)
        O = np.array(outputs).T
        pred = (
            self.classes_[(O[:, 0] > 0).astype(int)]
            if O.shape[1] == 1
            else self.classes_[np.argmax(O, 1)]
        )
        self.transduction_ = np.where(lab, y, pred)
        return self

    def _fit_binary(self, X, t, lab):
        n_lab, n_unl = int(lab.sum()), int((~lab).sum())
        c = np.where(lab, 1.0 / (2 * n_lab), 0.0)
        wb = _train(X, t, c, self.alpha, np.zeros(X.shape[1] + 1), self.max_iter)
        self.n_iter_ += 1
        o = X @ wb[:-1] + wb[-1]
        if n_unl == 0 or self.lambda_u == 0:
            return wb, o
        r = (
            self.positive_fraction
            if self.positive_fraction is not None
            else float(np.mean(t[lab] > 0))
        )
        U = np.flatnonzero(~lab)
        n_pos = round(r * n_unl)
        guess = -np.ones(n_unl)
        guess[np.argsort(-o[U])[:n_pos]] = 1.0  # the top-r outputs are positive
        t = t.copy()
        t[U] = guess
        weights = self.lambda_u / 2.0 ** np.arange(self.n_anneal - 1, -1, -1)
        for lam in weights:
            c[U] = lam / (2 * n_unl)
            for _ in range(10 * n_unl):  # bounded: every round strictly lowers the loss
                wb = _train(X, t, c, self.alpha, wb, self.max_iter)
                self.n_iter_ += 1
                o = X @ wb[:-1] + wb[-1]
                if not self._switch(t, o, U):
                    break
        return wb, o

    def _switch(self, t, o, U) -> bool:
        """Swap the labels of up to ``max_switches`` pairs whose swap lowers the loss."""
        ou, tu = o[U], t[U]

        def loss(z):
            return np.maximum(0.0, 1.0 - z) ** 2

        gain = loss(tu * ou) - loss(-tu * ou)  # > 0: this point prefers the other label
        pos = np.flatnonzero(tu > 0)
        neg = np.flatnonzero(tu < 0)
        pos = pos[np.argsort(-gain[pos])]
        neg = neg[np.argsort(-gain[neg])]
        k = 0
        while k < min(self.max_switches, pos.size, neg.size) and gain[pos[k]] + gain[neg[k]] > 0:
            k += 1
        if k == 0:
            return False
        t[U[pos[:k]]] = -1.0
        t[U[neg[:k]]] = 1.0
        self.n_switches_ += k
        return True

    def decision_function(self, X):
        """Signed distances: shape (n_samples,) for two classes, else (n_samples, n_classes)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, accept_sparse="csr")
        F = np.asarray(X @ self.coef_.T) + self.intercept_
        return F[:, 0] if F.shape[1] == 1 else F

    def predict(self, X):
        F = self.decision_function(X)
        if F.ndim == 1:
            return self.classes_[(F > 0).astype(int)]
        return self.classes_[np.argmax(F, 1)]
