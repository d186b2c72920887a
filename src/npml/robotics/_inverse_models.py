"""Learned inverse kinematics by energy minimisation (report §3.2, eqs. 12-16).

Every model learns an energy ``E(x, q)`` from pairs of end-effector positions ``x`` and joint
configurations ``q`` and answers ``f^{-1}(x) = argmin_q E(x, q)`` (eq. 12) by a bounded
quasi-Newton search *started from the current posture*, so that among the many postures of a
redundant arm that reach ``x`` it returns one close to where the arm is (the report's rule
for smooth, safe motion).  Predicting a trajectory chains the searches: row ``i`` starts
from the answer of row ``i - 1``.

* :class:`JointKernelSupportIK` (JKSE, Bócsi et al. 2011b): ``E = -w^T phi(x, q)``, the
  decision function of a one-class SVM on the joint data (eq. 13).
* :class:`StructuredOutputGPIK` (Bócsi et al. 2011a): ``E = -mu(x, q)``, the posterior mean
  of a GP on the joint data with every output equal to one (eq. 14).
* :class:`ForwardModelIK` (FWGP, Bócsi et al. 2012): ``E = ||x - f(q)||^2`` with ``f`` a GP
  model of the forward kinematics (eqs. 15-16); with a
  :class:`~npml.gaussian_process.SparseOnlineGPRegressor` it learns on line
  (``partial_fit``).

All gradients are analytic.  The joint models work in standardised coordinates (each task
and joint coordinate scaled to unit variance on the training data).
"""

from __future__ import annotations

from contextlib import contextmanager
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin, clone
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Product, WhiteKernel
from sklearn.svm import OneClassSVM
from sklearn.utils._available_if import available_if
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted, validate_data

from ..gaussian_process import (
    check_supported_kernel,
    kernel_derivatives,
    kernel_expansion,
    predict_gradient,
)
from ..utils import check_array_arg, check_same_length

__all__ = ["ForwardModelIK", "JointKernelSupportIK", "StructuredOutputGPIK"]


#: Largest magnitude accepted in training data: squares and variances must not overflow.
_MAX_ABS = 1e150


def _check_magnitude(A: np.ndarray, name: str) -> None:
    big = float(np.max(np.abs(A))) if A.size else 0.0
    if big > _MAX_ABS:
        raise ValueError(
            f"{name} has entries of magnitude {big:.3g}, above {_MAX_ABS:.0e}, where the "
            "variances and kernels would overflow; rescale the data (positions in metres, "
            "joint angles in radians)."
        )


@contextmanager
def _atomic(model):
    """Restore the model's state if the block raises (a failed fit changes nothing)."""
    saved = dict(model.__dict__)
    try:
        yield
    except BaseException:
        model.__dict__.clear()
        model.__dict__.update(saved)
        raise


def _vector(value, name: str) -> np.ndarray:
    """One row as a flat float vector (a (1, d) row is accepted), with cheap checks only:
    the control loop calls this once per tick."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers; got {value!r:.60}.") from None
    if v.ndim > 2 or (v.ndim == 2 and v.shape[0] != 1):
        raise ValueError(f"{name} must be one row of shape (d,) or (1, d); got {v.shape}.")
    v = v.reshape(-1)
    if v.size and float(np.max(np.abs(v))) > _MAX_ABS:  # NaN: callers check finiteness
        raise ValueError(f"{name} has entries above {_MAX_ABS:.0e} in magnitude; rescale the data.")
    return v


def _scale(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = A.mean(0)
    std = A.std(0)
    return mean, np.where(std > 0, std, 1.0)


class _EnergyIK(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Shared fitting, bounds and chained minimisation; subclasses define the energy.

    Subclasses implement ``_fit_energy(X, Q)`` and ``_energy_grad(x, v)`` returning the
    energy at task position ``x`` (raw units) and standardised joints ``v`` and its gradient
    with respect to ``v``.
    """

    _parameter_constraints: ClassVar[dict] = {
        "joint_bounds": ["array-like", None],
        "q_start": ["array-like", None],
        "max_search_iter": [Interval(Integral, 1, None, closed="left")],
    }

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        tags.regressor_tags.poor_score = True  # random test data has no kinematic structure
        return tags

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y):
        """Learn the energy from end-effector positions and the postures that reach them.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_task_dims)
            End-effector positions.
        y : array-like of shape (n_samples, n_joints) or (n_samples,)
            Joint configurations.

        Returns
        -------
        self
        """
        with _atomic(self):
            self._validate_params()
            X, y = validate_data(self, X, y, multi_output=True, y_numeric=True)
            _check_magnitude(X, "X")
            y = check_array_arg(y, "y", ndim=(1, 2), max_abs=_MAX_ABS)
            self._y_1d = y.ndim == 1
            Q = y.reshape(y.shape[0], -1).astype(float)
            self.n_joints_ = Q.shape[1]
            self.x_mean_, self.x_scale_ = _scale(X)
            self.q_mean_, self.q_scale_ = _scale(Q)
            self.bounds_ = self._check_bounds(Q)
            self._fit_energy(X, Q)
            self._check_fitted_energy()
            self.X_train_, self.Q_train_ = X, Q
        return self

    def _check_fitted_energy(self) -> None:
        weights = getattr(self, "weights_", None)
        if weights is not None and not np.all(np.isfinite(weights)):
            raise ValueError(
                "the fitted energy has non-finite weights (numerical breakdown); the model is "
                "unchanged. Rescale the data or change the kernel width."
            )

    def _check_bounds(self, Q: np.ndarray) -> np.ndarray | None:
        if self.joint_bounds is None:
            return None
        b = np.asarray(self.joint_bounds, dtype=float)
        if b.shape != (Q.shape[1], 2) or not np.all(b[:, 0] < b[:, 1]):
            raise ValueError(
                f"joint_bounds must have shape ({Q.shape[1]}, 2) with lower < upper in every "
                f"row; got shape {b.shape}."
            )
        return b

    # ------------------------------------------------------------------ energy
    def energy(self, X, Q) -> np.ndarray:
        """The learned energy ``E(x, q)`` of eq. (12), lower is better.

        Parameters
        ----------
        X : array-like of shape (n, n_task_dims)
        Q : array-like of shape (n, n_joints)

        Returns
        -------
        E : ndarray of shape (n,)
        """
        X, Q = self._check_pairs(X, Q)
        V = (Q - self.q_mean_) / self.q_scale_
        return np.array([self._energy_grad(x, v)[0] for x, v in zip(X, V, strict=True)])

    def _check_pairs(self, X, Q) -> tuple[np.ndarray, np.ndarray]:
        """Validated positions ``X`` (n, d) and postures ``Q`` (n, n_joints), row-paired."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        Q = check_array_arg(Q, "Q", shape=(None, self.n_joints_), max_abs=_MAX_ABS)
        _check_magnitude(X, "X")
        check_same_length(X=X, Q=Q)
        return X, Q

    def energy_gradient(self, X, Q) -> np.ndarray:
        """Gradient of :meth:`energy` with respect to the joints, shape (n, n_joints)."""
        X, Q = self._check_pairs(X, Q)
        V = (Q - self.q_mean_) / self.q_scale_
        G = np.array([self._energy_grad(x, v)[1] for x, v in zip(X, V, strict=True)])
        return G / self.q_scale_

    # ------------------------------------------------------------------ prediction
    def predict(self, X, q_start=None):
        """Postures reaching the positions ``X``, every row searched independently.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_task_dims)
            Target positions.
        q_start : array-like of shape (n_joints,) or None
            Posture every search starts from. ``None`` uses the ``q_start`` parameter, else,
            row by row, the training posture whose position is closest to the target.

        Returns
        -------
        Q : ndarray of shape (n_samples, n_joints) (or (n_samples,) for 1-D training y)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        _check_magnitude(X, "X")
        start = self.q_start if q_start is None else q_start
        if start is None:
            starts = self._nearest_postures(X)
        else:
            starts = np.broadcast_to(self._check_start(start), (X.shape[0], self.n_joints_))
        out = np.array([self._search(x, q) for x, q in zip(X, starts, strict=True)])
        return out.reshape(X.shape[0], self.n_joints_).ravel() if self._y_1d else out

    def predict_trajectory(self, X, q_start=None):
        """Track the positions ``X`` in order: each search starts from the previous answer.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_task_dims)
            Target positions, in the order the arm visits them.
        q_start : array-like of shape (n_joints,) or None
            The current posture. ``None`` uses the ``q_start`` parameter, else the training
            posture whose position is closest to ``X[0]``.

        Returns
        -------
        Q : ndarray of shape (n_samples, n_joints) (or (n_samples,) for 1-D training y)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        _check_magnitude(X, "X")
        start = self.q_start if q_start is None else q_start
        if start is None:
            start = self._nearest_postures(X[:1])[0]
        q = self._check_start(start)
        out = np.empty((X.shape[0], self.n_joints_))
        for i, x in enumerate(X):
            q = out[i] = self._search(x, q)
        return out.ravel() if self._y_1d else out

    def solve(self, x, q_start, *, max_iter: int | None = None) -> np.ndarray:
        """One target from one posture: ``argmin_q E(x, q)`` searched from ``q_start``.

        The control loop's hot path (one call per control tick): the same search as
        :meth:`predict_trajectory`, with only cheap checks.

        Parameters
        ----------
        x : array-like of shape (n_task_dims,)
            Target position.
        q_start : array-like of shape (n_joints,)
            The current posture (or the previous joint target).
        max_iter : int or None, default=None
            Iterations of the search; ``None`` uses ``max_search_iter``.

        Returns
        -------
        q : ndarray of shape (n_joints,)
        """
        check_is_fitted(self)
        x = _vector(x, "x")
        q = _vector(q_start, "q_start")
        if x.size != self.n_features_in_ or not np.all(np.isfinite(x)):
            raise ValueError(
                f"x must hold {self.n_features_in_} finite task coordinates; got shape "
                f"{np.shape(x)}."
            )
        if q.size != self.n_joints_ or not np.all(np.isfinite(q)):
            raise ValueError(
                f"q_start must hold {self.n_joints_} finite joint angles; got shape {q.shape}."
            )
        if max_iter is not None and (not isinstance(max_iter, Integral) or max_iter < 1):
            raise ValueError(f"max_iter must be a positive integer or None; got {max_iter!r}.")
        return self._search(x, q, max_iter)

    def _nearest_postures(self, X: np.ndarray) -> np.ndarray:
        """The training posture whose position is closest to each row of X."""
        d2 = (X**2).sum(1)[:, None] - 2 * X @ self.X_train_.T + (self.X_train_**2).sum(1)[None, :]
        return self.Q_train_[np.argmin(d2, axis=1)]

    def _check_start(self, q_start) -> np.ndarray:
        q = _vector(q_start, "q_start")
        if q.size != self.n_joints_ or not np.all(np.isfinite(q)):
            raise ValueError(
                f"q_start must hold {self.n_joints_} finite joint angles; got {q_start!r}."
            )
        return q

    def _search(self, x: np.ndarray, q: np.ndarray, max_iter: int | None = None) -> np.ndarray:
        """argmin_q E(x, q) by L-BFGS-B from q (within the joint bounds)."""
        bounds = None
        if self.bounds_ is not None:
            q = np.clip(q, self.bounds_[:, 0], self.bounds_[:, 1])
            lo = (self.bounds_[:, 0] - self.q_mean_) / self.q_scale_
            hi = (self.bounds_[:, 1] - self.q_mean_) / self.q_scale_
            bounds = list(zip(lo, hi, strict=True))
        res = minimize(
            lambda v: self._energy_grad(x, v),
            (q - self.q_mean_) / self.q_scale_,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": self.max_search_iter if max_iter is None else max_iter},
        )
        return self.q_mean_ + self.q_scale_ * res.x


class _JointDataIK(_EnergyIK):
    """Models of the joint data z = (x, q), standardised (JKSE and the structured-output GP)."""

    def _z(self, X: np.ndarray, Q: np.ndarray) -> np.ndarray:
        return np.hstack([(X - self.x_mean_) / self.x_scale_, (Q - self.q_mean_) / self.q_scale_])

    def _rbf_energy_grad(self, x, v, inv_len2: float):
        u = (x - self.x_mean_) / self.x_scale_
        du = self.centres_[:, : u.size] - u
        dv = v - self.centres_[:, u.size :]
        k = np.exp(-0.5 * inv_len2 * ((du**2).sum(1) + (dv**2).sum(1)))
        wk = self.weights_ * k
        return -wk.sum(), inv_len2 * (wk @ dv)


class JointKernelSupportIK(_JointDataIK):
    """Joint kernel support estimation (JKSE): inverse kinematics from a one-class SVM.

    A one-class SVM with the RBF kernel ``exp(-gamma ||z - z'||^2)`` estimates the support
    of the joint data ``z = (x, q)`` (standardised); ``f^{-1}(x)`` maximises its decision
    function ``w^T phi(x, q)`` over q from the current posture (report eq. 13).

    Parameters
    ----------
    gamma : float, default=2.0
        RBF width in standardised coordinates.
    nu : float, default=0.1
        The one-class SVM's bound on the fraction of outliers.
    joint_bounds : array-like of shape (n_joints, 2) or None, default=None
        Joint limits for the search.
    q_start : array-like of shape (n_joints,) or None, default=None
        Default starting posture of :meth:`predict`.
    max_search_iter : int, default=200
        Iterations of each L-BFGS-B search (of :meth:`predict`, not of fitting).

    Attributes
    ----------
    svm_ : OneClassSVM
    centres_ : ndarray of shape (n_support, n_task_dims + n_joints)
        Standardised support vectors.
    weights_ : ndarray of shape (n_support,)
        Their dual coefficients.
    n_features_in_, n_joints_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        **_EnergyIK._parameter_constraints,
        "gamma": [Interval(Real, 0, None, closed="neither")],
        "nu": [Interval(Real, 0, 1, closed="right")],
    }

    def __init__(self, gamma=2.0, nu=0.1, *, joint_bounds=None, q_start=None, max_search_iter=200):
        self.gamma = gamma
        self.nu = nu
        self.joint_bounds = joint_bounds
        self.q_start = q_start
        self.max_search_iter = max_search_iter

    def _fit_energy(self, X, Q):
        Z = self._z(X, Q)
        self.svm_ = OneClassSVM(kernel="rbf", gamma=self.gamma, nu=self.nu).fit(Z)
        self.centres_ = self.svm_.support_vectors_
        self.weights_ = self.svm_.dual_coef_.ravel()

    def _energy_grad(self, x, v):
        # exp(-gamma r^2) = exp(-0.5 * (2 gamma) r^2)
        return self._rbf_energy_grad(x, v, 2.0 * self.gamma)


class StructuredOutputGPIK(_JointDataIK):
    """Structured-output GP inverse kinematics: maximise a GP mean fitted to all-ones outputs.

    A GP with the RBF kernel on the joint data ``z = (x, q)`` (standardised) and every target
    equal to one has the posterior mean ``mu(z) = k(z)^T (K + sigma^2 I)^{-1} 1``, high where
    the data are; ``f^{-1}(x)`` maximises it over q from the current posture (eq. 14).

    Parameters
    ----------
    length_scale : float, default=1.0
        RBF length scale in standardised coordinates (1.0 measured best of 0.1-1.5 on the
        figure-eight task of ``npml reproduce robotics``).
    alpha : float, default=1e-2
        Noise variance ``sigma^2``.
    joint_bounds, q_start, max_search_iter
        As in :class:`JointKernelSupportIK`.

    Attributes
    ----------
    centres_ : ndarray of shape (n_samples, n_task_dims + n_joints)
    weights_ : ndarray of shape (n_samples,)
        ``(K + sigma^2 I)^{-1} 1``.
    n_features_in_, n_joints_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        **_EnergyIK._parameter_constraints,
        "length_scale": [Interval(Real, 0, None, closed="neither")],
        "alpha": [Interval(Real, 0, None, closed="neither")],
    }

    def __init__(
        self, length_scale=1.0, alpha=1e-2, *, joint_bounds=None, q_start=None, max_search_iter=200
    ):
        self.length_scale = length_scale
        self.alpha = alpha
        self.joint_bounds = joint_bounds
        self.q_start = q_start
        self.max_search_iter = max_search_iter

    def _fit_energy(self, X, Q):
        Z = self._z(X, Q)
        sq = ((Z[:, None, :] - Z[None, :, :]) ** 2).sum(-1)
        K = np.exp(-0.5 * sq / self.length_scale**2)
        K[np.diag_indices_from(K)] += self.alpha
        self.centres_ = Z
        self.weights_ = cho_solve(cho_factor(K, lower=True), np.ones(Z.shape[0]))

    def _energy_grad(self, x, v):
        return self._rbf_energy_grad(x, v, 1.0 / self.length_scale**2)


def _rbf_parameters(kernel) -> tuple[float, np.ndarray] | None:
    """(amplitude, length scales) of ``RBF``, ``c * RBF`` or ``RBF * c``; else None."""
    amp, k = 1.0, kernel
    if isinstance(k, Product):
        a, b = k.k1, k.k2
        if isinstance(a, ConstantKernel) and isinstance(b, RBF):
            amp, k = float(a.constant_value), b
        elif isinstance(b, ConstantKernel) and isinstance(a, RBF):
            amp, k = float(b.constant_value), a
        else:
            return None
    if not isinstance(k, RBF):
        return None
    return amp, np.atleast_1d(np.asarray(k.length_scale, dtype=float))


def _default_forward_gp(n_joints: int) -> GaussianProcessRegressor:
    kernel = ConstantKernel(0.1, (1e-4, 1e2)) * RBF(np.ones(n_joints), (1e-2, 1e2)) + WhiteKernel(
        1e-6, (1e-8, 1e-2)
    )
    return GaussianProcessRegressor(
        kernel, normalize_y=True, n_restarts_optimizer=2, random_state=0
    )


class ForwardModelIK(_EnergyIK):
    """FWGP: inverse kinematics through a learned forward model, ``E = ||x - f(q)||^2``.

    ``f`` is a GP regression of the end-effector position on the joints (eq. 16); its mean's
    Jacobian ``df/dq`` comes from :func:`npml.gaussian_process.predict_gradient`, so the
    energy gradient ``-2 (x - f(q))^T df/dq`` is exact.  With
    :class:`~npml.gaussian_process.SparseOnlineGPRegressor` as ``regressor`` the model learns
    on line through :meth:`partial_fit`.

    Parameters
    ----------
    regressor : GaussianProcessRegressor, SparseOnlineGPRegressor or None, default=None
        Forward model (cloned). ``None``: a GP with an ARD RBF kernel plus white noise,
        hyperparameters by marginal likelihood.
    joint_bounds, q_start, max_search_iter
        As in :class:`JointKernelSupportIK`.

    Attributes
    ----------
    forward_model_ : fitted regressor of ``X - x_mean_`` on y
        The forward model learns positions relative to the (first) training batch's mean
        ``x_mean_``, so that a zero-mean GP prior suits any workspace.
    n_features_in_, n_joints_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        **_EnergyIK._parameter_constraints,
        "regressor": "no_validation",
    }

    def __init__(self, regressor=None, *, joint_bounds=None, q_start=None, max_search_iter=200):
        self.regressor = regressor
        self.joint_bounds = joint_bounds
        self.q_start = q_start
        self.max_search_iter = max_search_iter

    def _fit_energy(self, X, Q):
        base = self.regressor if self.regressor is not None else _default_forward_gp(Q.shape[1])
        self.forward_model_ = clone(base).fit(Q, X - self.x_mean_)
        self._refresh_expansion()

    def _has_online_regressor(self):
        return hasattr(self.regressor, "partial_fit")

    @available_if(_has_online_regressor)
    def partial_fit(self, X, y):
        """Add position/posture pairs to an on-line forward model (a model with ``partial_fit``).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_task_dims)
        y : array-like of shape (n_samples, n_joints)

        Returns
        -------
        self
        """
        with _atomic(self):
            first = not hasattr(self, "forward_model_")
            if first:
                self._validate_params()
            X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, reset=first)
            _check_magnitude(X, "X")
            y = check_array_arg(y, "y", ndim=(1, 2), max_abs=_MAX_ABS)
            Q = y.reshape(y.shape[0], -1).astype(float)
            if first:
                # a fixed scaling and offset (the first batch's) keep searches comparable
                self.x_mean_, self.x_scale_ = _scale(X)
                self.q_mean_, self.q_scale_ = _scale(Q)
                model = clone(self.regressor).partial_fit(Q, X - self.x_mean_)
                self._y_1d = y.ndim == 1
                self.n_joints_ = Q.shape[1]
                self.bounds_ = self._check_bounds(Q)
                self.forward_model_ = model
                self.X_train_, self.Q_train_ = X, Q
                self._refresh_expansion()
                return self
            if Q.shape[1] != self.n_joints_:
                raise ValueError(
                    f"y has {Q.shape[1]} joints; the model was fitted with {self.n_joints_}."
                )
            self.forward_model_.partial_fit(Q, X - self.x_mean_)  # atomic itself
            # the default start of predict searches the latest batch only (O(1) per update)
            self.X_train_, self.Q_train_ = X, Q
            self._refresh_expansion()
        return self

    def _refresh_expansion(self) -> None:
        # The forward model's mean as a kernel expansion, read whenever the model changes
        # (fit, partial_fit): one kernel evaluation then gives f(q) and df/dq.
        self._expansion = None
        self._rbf = None
        try:
            e = kernel_expansion(self.forward_model_)  # a npml.kernels.KernelExpansion
            check_supported_kernel(e.kernel)
        except (TypeError, ValueError):
            return
        expansion = (e.kernel, e.centres, e.weights, e.y_scale, e.y_offset, e.squeeze)
        self._expansion = expansion
        kernel, centres, w, scale, offset, _ = expansion
        rbf = _rbf_parameters(kernel)
        if rbf is not None:
            # the loop's hot path: the (amplitude * RBF) expansion in closed form, with the
            # output scale folded into the weights
            amp, ls = rbf
            self._rbf = (centres / ls, ls, amp * w * scale, self.x_mean_ + offset)

    def position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The forward model's mean ``f(q)`` and its Jacobian ``df/dq`` at one posture.

        What a local inversion of the energy (for example
        :class:`npml.sim.DampedLeastSquaresIK`) needs; exact derivatives of the GP mean.

        Parameters
        ----------
        q : array-like of shape (n_joints,)

        Returns
        -------
        x : ndarray of shape (n_task_dims,)
        J : ndarray of shape (n_task_dims, n_joints)
        """
        check_is_fitted(self)
        q = _vector(q, "q")
        if q.size != self.n_joints_ or not np.all(np.isfinite(q)):
            raise ValueError(
                f"q must hold {self.n_joints_} finite joint angles; got shape {np.shape(q)}."
            )
        return self._forward(q[None, :])

    def _forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean (n_task,) and Jacobian (n_task, n_joints) at one posture of shape (1, n)."""
        rbf = getattr(self, "_rbf", None)
        if rbf is not None:
            C, ls, W, base = rbf
            D = q[0] / ls - C  # (m, n) scaled differences
            k = np.exp(-0.5 * np.einsum("ij,ij->i", D, D))  # (m,)
            kw = k[:, None] * W  # (m, n_task)
            # d k / d q = -k (q - c) / ls^2
            return base + kw.sum(0), -(kw.T @ D) / ls
        expansion = getattr(self, "_expansion", None)
        if expansion is not None:
            kernel, centres, w, scale, offset, _ = expansion
            K, G, _ = kernel_derivatives(kernel, q, centres, order=1)
            f = self.x_mean_ + scale * (K[0] @ w) + offset  # (n_task,)
            J = scale[:, None] * (w.T @ G[0])  # (n_task, n_joints)
            return f, J
        f = self.x_mean_ + self.forward_model_.predict(q).reshape(-1)
        g = predict_gradient(self.forward_model_, q)[0]  # (n_joints,) or (n_joints, n_task)
        return f, g.reshape(g.shape[0], -1).T

    def _energy_grad(self, x, v):
        q = (self.q_mean_ + self.q_scale_ * v)[None, :]
        f, J = self._forward(q)
        r = x - f
        return float(r @ r), -2.0 * (J.T @ r) * self.q_scale_
