"""Hessian-corrected input-noise regression (report §4.1, eq. 19; Bócsi & Csató 2013)."""

from __future__ import annotations

from numbers import Real
from typing import ClassVar

import numpy as np
from sklearn.base import (
    BaseEstimator,
    MetaEstimatorMixin,
    MultiOutputMixin,
    RegressorMixin,
    clone,
)
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.utils._param_validation import HasMethods
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils import check_array_arg
from ._hessian_trace import _model_trace
from ._hessians import check_hessian_support, check_input_noise, power_of_two_scale

__all__ = ["HessianCorrectedRegressor", "default_gp"]


def default_gp() -> GaussianProcessRegressor:
    """The default base model: a GP with amplitude, ARD-free RBF and white noise, learned."""
    return GaussianProcessRegressor(
        C(1.0) * RBF(1.0) + WhiteKernel(0.1),
        normalize_y=True,
        n_restarts_optimizer=1,
        random_state=0,
    )


class HessianCorrectedRegressor(
    MultiOutputMixin, MetaEstimatorMixin, RegressorMixin, BaseEstimator
):
    """Second-order input-noise correction of a smooth regressor (report eq. 19).

    A smooth ``g`` fitted to inputs that carry noise ``eps ~ N(0, Sigma)`` estimates the
    noise-averaged function ``E[f(x + eps)] ~= f(x) + 1/2 tr(Sigma H_f(x))``.  Inverting to
    second order gives the prediction at a clean input::

        f(x) ~= g(x) - 1/2 tr(Sigma H_g(x)),

    with the exact Hessian ``H_g`` of the fitted model.  Only the trace is computed (see
    :func:`npml.input_noise.model_hessian_trace`): for a GP with a stationary kernel it is a
    kernel-weighted sum like the mean, so a corrected prediction costs a small multiple of
    a plain one.  The expansion assumes the noise is
    small against the scale on which ``g`` curves: a model that has fitted length scales
    below the noise level (for example a GP overfitting very noisy data) has huge Hessians,
    and the correction can then be far off.  The report writes
    ``sigma^T H sigma``; for a diagonal Sigma that is the same second-order term, and the
    trace form also covers correlated noise.

    Parameters
    ----------
    estimator : regressor, default=None
        The base model ``g``, cloned and fitted on the noisy inputs: a
        ``GaussianProcessRegressor``, an npml GP (e.g. ``SparseOnlineGPRegressor``), an
        ``MLPRegressor`` with a smooth activation (``tanh``, ``logistic``, ``identity``; any
        depth; its Hessian comes from the weights), or a ``Pipeline`` of ``StandardScaler``
        steps and one of these.  ``None`` means a GP with a learned RBF kernel.  A ReLU network
        is refused: its Hessian is zero almost everywhere.
    input_noise : float, array-like of shape (n_features,) or (n_features, n_features), \
default=0.0
        The input noise: a scalar standard deviation, per-feature standard deviations, or a
        full covariance matrix, in the units of ``X``.  0 means no correction.

    Attributes
    ----------
    estimator_ : regressor
        The fitted base model ``g``, fitted to ``y / target_scale_``.
    target_scale_ : float
        1.0, or for targets of extreme magnitude (beyond 1e100, whose squares overflow in
        most base models) the power of two they are divided by before the base model sees
        them; predictions are scaled back (exact, and the correction is linear in y).
    input_noise_cov_ : ndarray of shape (n_features, n_features)
        The noise covariance Sigma.
    n_outputs_ : int
        Number of targets.
    n_features_in_ : int

    References
    ----------
    B. Bócsi and L. Csató. Hessian corrected input noise models. ICANN 2013.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.gaussian_process import GaussianProcessRegressor
    >>> from npml.input_noise import HessianCorrectedRegressor
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(-3, 3, 200)
    >>> X_noisy = (x + 0.5 * rng.standard_normal(200))[:, None]
    >>> model = HessianCorrectedRegressor(input_noise=0.5).fit(X_noisy, np.sin(2 * x))
    >>> model.predict([[0.0]]).shape
    (1,)
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [None, HasMethods(["fit", "predict"])],
        "input_noise": ["array-like", Real],
    }

    def __init__(self, estimator=None, *, input_noise=0.0):
        self.estimator = estimator
        self.input_noise = input_noise

    def fit(self, X, y):
        """Fit the base model on the (noisy) inputs.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training inputs, as observed (with input noise).
        y : array-like of shape (n_samples,) or (n_samples, n_targets)

        Returns
        -------
        self : HessianCorrectedRegressor
        """
        self._validate_params()
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True)
        y = check_array_arg(y, "y", ndim=(1, 2))  # scikit-learn passes string arrays through
        S = check_input_noise(self.input_noise, X.shape[1])
        base = default_gp() if self.estimator is None else clone(self.estimator)
        check_hessian_support(base)  # refuse before a possibly slow fit, saying why
        scale = power_of_two_scale(y)
        fitted = base.fit(X, y / scale)
        # Only a successful fit changes the model.
        self.input_noise_cov_, self.target_scale_, self.estimator_ = S, scale, fitted
        self.n_outputs_ = 1 if y.ndim == 1 else y.shape[1]
        self._y_1d = self.n_outputs_ == 1
        return self

    def correction(self, X) -> np.ndarray:
        """The subtracted term ``1/2 tr(Sigma H_g(x))``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        c : ndarray of shape (n_samples,) or (n_samples, n_targets)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return self._correction(X)

    def _correction(self, X: np.ndarray) -> np.ndarray:
        S = self.input_noise_cov_
        if not np.any(S):
            # Shaped like the base model's prediction, for any number of targets.
            c = np.zeros((X.shape[0], self.n_outputs_))
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                c = 0.5 * self.target_scale_ * _model_trace(self.estimator_, X, S)
            if not np.all(np.isfinite(c)):
                raise ValueError(
                    "the input-noise correction overflows at some of these inputs: the base "
                    "model curves on a scale far below the input noise (for example GP length "
                    "scales at their bounds on data of extreme scale). Rescale X and "
                    "input_noise (for example to unit scale) or check the base model's fit."
                )
        return c[:, 0] if self._y_1d else c

    def predict(self, X, return_std=False):
        """Corrected prediction ``g(x) - 1/2 tr(Sigma H_g(x))`` at clean inputs.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False
            Also return the base model's predictive standard deviation (only for bases whose
            ``predict`` accepts ``return_std``, such as GPs); the correction shifts the mean
            and leaves the spread as the base model reports it.

        Returns
        -------
        y : ndarray of shape (n_samples,) or (n_samples, n_targets)
        std : ndarray, optional
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        c = self._correction(X)
        if return_std:
            try:
                mean, std = self.estimator_.predict(X, return_std=True)
            except TypeError:
                raise ValueError(
                    f"the base model {type(self.estimator_).__name__} gives no standard "
                    "deviation; call predict(X) without return_std."
                ) from None
            mean, std = mean * self.target_scale_, std * self.target_scale_
            return mean - np.reshape(c, np.shape(mean)), std
        mean = self.estimator_.predict(X) * self.target_scale_
        return mean - np.reshape(c, np.shape(mean))  # the base model's output shape
