"""Simulation extrapolation (SIMEX) with Gaussian processes (report §4.2, eqs. 20–21).

SIMEX (Cook & Stefanski 1994) measures how an estimate degrades as *extra* input noise is
added, then extrapolates back to no noise.  Training inputs already carry noise of covariance
Sigma; adding ``sqrt(lambda) U`` with ``U ~ N(0, Sigma)`` gives total noise ``(1 + lambda)
Sigma``.  For each lambda of a grid, ``n_replicates`` noisy copies of the data are fitted and
their predictions averaged into ``phi_lambda(x)``; the curve ``lambda -> phi_lambda(x)`` is
fitted at every test point and evaluated at ``lambda = -1`` (total noise 0):
``phi_3, phi_2, phi_1, phi_0 -> phi_{-1}`` (eq. 21).  With a GP base the predictive variance
is extrapolated the same way (the report's probabilistic variant).
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin, clone
from sklearn.compose import TransformedTargetRegressor
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.pipeline import Pipeline
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ..kernels import has_kernel_expansion
from ..utils import check_array_arg, check_option, check_scalar_arg
from ._hessian_corrected import default_gp
from ._hessians import check_input_noise, power_of_two_scale

__all__ = ["SIMEXRegressor", "extrapolate"]

_RATIONAL_C = np.geomspace(2.0, 200.0, 80)  # c >= 2 keeps the pole >= 1 beyond lambda = -1


def _design(lambdas: np.ndarray, kind: str) -> np.ndarray:
    if kind == "linear":
        return np.stack([np.ones_like(lambdas), lambdas], axis=1)
    return np.stack([np.ones_like(lambdas), lambdas, lambdas**2], axis=1)


EXTRAPOLANTS = ("quadratic", "linear", "rational")


def extrapolate(lambdas, values, kind: str = "quadratic", at: float = -1.0) -> np.ndarray:
    """Fit ``values[i, :]`` as a function of ``lambdas[i]`` and evaluate it at ``at``.

    Parameters
    ----------
    lambdas : array-like of shape (n_lambdas,)
        Distinct, finite noise levels (at least 2 for ``"linear"``, 3 otherwise).
    values : array-like of shape (n_lambdas,) or (n_lambdas, n_points)
        One curve per column (for example one test point each); finite.
    kind : {"quadratic", "linear", "rational"}, default="quadratic"
        ``a + b l + c l^2``, ``a + b l`` (least squares), or ``a + b / (c + l)``: for the
        rational extrapolant ``c`` is profiled over a log-grid in [2, 200] with (a, b) solved
        by least squares for each candidate and the best ``c`` kept per curve (``c > 1``
        keeps the pole away from ``l = -1``).
    at : float, default=-1.0
        Where to evaluate the fitted curves (-1: no input noise).

    Returns
    -------
    extrapolated : ndarray of shape (n_points,) (a float for 1-D ``values``)

    Raises
    ------
    ValueError
        For an unknown ``kind``, NaN or infinite input, mismatched lengths or too few
        distinct lambdas.
    """
    kind = check_option(kind, "kind", EXTRAPOLANTS)
    lam = check_array_arg(lambdas, "lambdas", ndim=1)
    V = check_array_arg(values, "values", ndim=(1, 2))
    at = check_scalar_arg(at, "at")
    if V.shape[0] != lam.shape[0]:
        raise ValueError(
            f"values has {V.shape[0]} rows but lambdas has {lam.shape[0]} entries; give one "
            "row of values per lambda."
        )
    need = 2 if kind == "linear" else 3
    if np.unique(lam).size < need:
        raise ValueError(
            f"the {kind} extrapolant needs at least {need} distinct lambdas; got "
            f"{np.unique(lam).tolist()}."
        )
    if kind == "rational" and (np.any(lam <= -min(_RATIONAL_C)) or at <= -min(_RATIONAL_C)):
        raise ValueError(
            f"the rational extrapolant a + b / (c + lambda) has c >= {min(_RATIONAL_C):g}; "
            "lambdas and at must be above its pole."
        )
    squeeze = V.ndim == 1
    V = V[:, None] if squeeze else V
    # Fit in units of the largest value: values of extreme scale (near 1e300) would
    # overflow the least-squares sums of squares.
    scale = float(np.max(np.abs(V))) or 1.0
    V = V / scale
    if kind in ("linear", "quadratic"):
        # lambda in units of an exact power of two: the same least-squares fit, without
        # lambda**2 overflowing for lambdas or at of extreme scale
        span = max(float(np.max(np.abs(lam))), abs(at))
        unit = 2.0 ** np.ceil(np.log2(span)) if span > 0 else 1.0
        A = _design(lam / unit, kind)
        coef, *_ = np.linalg.lstsq(A, V, rcond=None)
        out = _design(np.array([at / unit]), kind)[0] @ coef
    else:
        # rational: profile least squares over c
        best_err = np.full(V.shape[1], np.inf)
        out = np.zeros(V.shape[1])
        for c in _RATIONAL_C:
            A = np.stack([np.ones_like(lam), 1.0 / (c + lam)], axis=1)
            coef, *_ = np.linalg.lstsq(A, V, rcond=None)
            err = np.sum((A @ coef - V) ** 2, axis=0)
            better = err < best_err
            best_err[better] = err[better]
            out[better] = coef[0, better] + coef[1, better] / (c + at)
    with np.errstate(over="ignore", invalid="ignore"):
        out = out * scale
    if not np.all(np.isfinite(out)):
        raise ValueError(
            f"at={at!r} extrapolates the curves beyond the float64 range; evaluate closer to "
            "the lambdas (at=-1 is the noise-free point) or rescale the values."
        )
    return float(out[0]) if squeeze else out


def _final_estimator(model):
    """The innermost fitted model of a Pipeline / TransformedTargetRegressor chain."""
    if isinstance(model, Pipeline):
        return _final_estimator(model.steps[-1][1])
    if isinstance(model, TransformedTargetRegressor):
        return _final_estimator(
            model.regressor_ if hasattr(model, "regressor_") else model.regressor
        )
    return model


def _gp_param_path(model) -> str | None:
    """``set_params`` path to a GaussianProcessRegressor inside ``model`` ("" for itself)."""
    if isinstance(model, GaussianProcessRegressor):
        return ""
    if isinstance(model, Pipeline):
        name, last = model.steps[-1]
        inner = _gp_param_path(last)
        return None if inner is None else (f"{name}__{inner}" if inner else name)
    return None


def _get_nested(model, path: str):
    for part in filter(None, path.split("__")):
        model = model.named_steps[part] if isinstance(model, Pipeline) else getattr(model, part)
    return model


class SIMEXRegressor(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Simulation-extrapolation regression for inputs with known noise (report §4.2).

    Parameters
    ----------
    estimator : regressor, default=None
        Base model, cloned for every replicate.  ``None`` means a GP with a learned RBF
        kernel (the report's choice).
    input_noise : float, array-like of shape (n_features,) or (n_features, n_features), \
default=0.0
        Noise already present in the training inputs: scalar standard deviation, per-feature
        standard deviations, or a covariance matrix.
    lambdas : array-like of float, default=(0.5, 1.0, 1.5, 2.0)
        Extra-noise levels (>= 0, in units of ``input_noise``'s variance); 0 (the data as
        given) is always added.  -1 is the extrapolation target and cannot be in the grid.
    n_replicates : int, default=5
        Noisy copies of the data per lambda (B).
    extrapolation : {"quadratic", "linear", "rational"}, default="quadratic"
        The extrapolant in lambda (see :func:`extrapolate`).
    refit_hyperparameters : bool, default=False
        For a ``GaussianProcessRegressor`` base (alone or as the last step of a
        ``Pipeline``): relearn the kernel hyperparameters on every
        replicate (slow), or learn them once on the data as given and reuse them (default; the
        per-lambda fits then differ only in their data).
    random_state : int, RandomState instance or None, default=None
        Seeds the simulated noise.

    Attributes
    ----------
    lambdas_ : ndarray of shape (n_lambdas,)
        The grid actually used, sorted, starting with 0.
    models_ : list of list of regressors
        ``models_[i][b]`` is the model of replicate ``b`` at ``lambdas_[i]``, fitted to
        ``y / target_scale_``.
    target_scale_ : float
        1.0, or for targets of extreme magnitude (beyond 1e100, whose squares overflow) the
        power of two they are divided by before the base models see them (exact).
    input_noise_cov_ : ndarray of shape (n_features, n_features)
    n_features_in_ : int

    References
    ----------
    B. Bócsi, H. Jakab and L. Csató. Simulation extrapolation Gaussian processes for input
    noise modeling. SYNASC 2014.  J. R. Cook and L. A. Stefanski. Simulation-extrapolation
    estimation in parametric measurement error models. JASA 89, 1994.

    Examples
    --------
    >>> import numpy as np
    >>> from npml.input_noise import SIMEXRegressor
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(-4, 4, 150)
    >>> X = (x + 0.5 * rng.standard_normal(150))[:, None]
    >>> model = SIMEXRegressor(input_noise=0.5, n_replicates=2, random_state=0)
    >>> model.fit(X, np.sinc(x / np.pi)).predict([[0.0]]).shape
    (1,)
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [None, HasMethods(["fit", "predict"])],
        "input_noise": ["array-like", Real],
        "lambdas": ["array-like"],
        "n_replicates": [Interval(Integral, 1, None, closed="left")],
        "extrapolation": [StrOptions({"quadratic", "linear", "rational"})],
        "refit_hyperparameters": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        estimator=None,
        *,
        input_noise=0.0,
        lambdas=(0.5, 1.0, 1.5, 2.0),
        n_replicates=5,
        extrapolation="quadratic",
        refit_hyperparameters=False,
        random_state=None,
    ):
        self.estimator = estimator
        self.input_noise = input_noise
        self.lambdas = lambdas
        self.n_replicates = n_replicates
        self.extrapolation = extrapolation
        self.refit_hyperparameters = refit_hyperparameters
        self.random_state = random_state

    def _check_lambdas(self) -> np.ndarray:
        lam = np.asarray(self.lambdas, dtype=float).ravel()
        if lam.size == 0:
            raise ValueError("lambdas is empty; give at least one extra-noise level >= 0.")
        if not np.all(np.isfinite(lam)):
            raise ValueError("lambdas contains NaN or infinity.")
        if np.any(lam == -1.0):
            raise ValueError(
                "lambdas contains -1, the extrapolation target (no noise); it cannot be "
                "simulated. Use levels >= 0."
            )
        if np.any(lam < 0):
            raise ValueError(f"lambdas must be >= 0 (extra noise); got {lam[lam < 0]}.")
        grid = np.unique(np.concatenate([[0.0], lam]))
        need = 2 if self.extrapolation == "linear" else 3
        if grid.size < need:
            raise ValueError(
                f"the {self.extrapolation} extrapolant needs at least {need} distinct lambdas "
                f"including 0; got {grid.tolist()}."
            )
        return grid

    def fit(self, X, y):
        """Fit one model per (lambda, replicate) on inputs with simulated extra noise.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training inputs as observed (with input noise ``input_noise``).
        y : array-like of shape (n_samples,) or (n_samples, n_targets)
            Several targets need a base model that predicts several targets.

        Returns
        -------
        self : SIMEXRegressor
        """
        self._validate_params()
        X, y = validate_data(self, X, y, y_numeric=True, multi_output=True)
        y = check_array_arg(y, "y", ndim=(1, 2))  # scikit-learn passes string arrays through
        if y.ndim == 2 and y.shape[1] == 1:
            y = y[:, 0]
        target_scale = power_of_two_scale(y)
        y = y / target_scale
        grid = self._check_lambdas()
        S = check_input_noise(self.input_noise, X.shape[1])
        rng = check_random_state(self.random_state)
        w, V = np.linalg.eigh(S)
        root = V * np.sqrt(np.clip(w, 0.0, None))  # root @ root.T == Sigma
        base = default_gp() if self.estimator is None else clone(self.estimator)
        first = clone(base).fit(X, y)
        template = base
        gp_path = _gp_param_path(first)
        if gp_path is not None and not self.refit_hyperparameters:
            fitted_gp = _get_nested(first, gp_path)
            prefix = f"{gp_path}__" if gp_path else ""
            template = clone(base).set_params(
                **{f"{prefix}kernel": fitted_gp.kernel_, f"{prefix}optimizer": None}
            )
        models = [[first]]
        for lam in grid[1:]:
            row = []
            for _ in range(self.n_replicates):
                noise = rng.standard_normal(X.shape) @ root.T
                row.append(clone(template).fit(X + np.sqrt(lam) * noise, y))
            models.append(row)
        self.lambdas_ = grid
        self.models_ = models
        self.target_scale_ = target_scale
        self.input_noise_cov_ = S
        final = _final_estimator(first)
        self._probabilistic = has_kernel_expansion(final)
        return self

    def predict_curves(self, X, return_std=False):
        """``phi_lambda(x)`` for every lambda of the grid (Figure 7, left).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False
            Also return the per-lambda predictive standard deviation: the replicates' mean
            predictive variance plus the variance between replicates (GP bases only).

        Returns
        -------
        curves : ndarray of shape (n_lambdas, n_samples) or (n_lambdas, n_samples, n_targets)
        std : ndarray of the same shape, optional
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        means, stds = [], []
        for row in self.models_:
            if return_std:
                if not self._probabilistic:
                    raise ValueError("return_std needs a probabilistic (GP) base model.")
                out = [m.predict(X, return_std=True) for m in row]
                mu = np.array([o[0] for o in out])
                var = np.array([o[1] ** 2 for o in out])
                means.append(mu.mean(0))
                stds.append(np.sqrt(var.mean(0) + mu.var(0)))
            else:
                means.append(np.mean([m.predict(X) for m in row], axis=0))
        c = self.target_scale_
        if return_std:
            return np.array(means) * c, np.array(stds) * c
        return np.array(means) * c

    def predict(self, X, return_std=False):
        """The prediction extrapolated to lambda = -1 (no input noise).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False
            Also return the extrapolated predictive standard deviation (GP bases): the
            per-lambda variances are extrapolated with the same extrapolant and floored at 0.

        Returns
        -------
        y : ndarray of shape (n_samples,) or (n_samples, n_targets)
        std : ndarray of the same shape, optional
        """

        def ext(values):
            flat = values.reshape(values.shape[0], -1)
            return extrapolate(self.lambdas_, flat, self.extrapolation).reshape(values.shape[1:])

        if return_std:
            curves, stds = self.predict_curves(X, return_std=True)
            # Extrapolate the variances in units of the largest std: squares of stds of
            # extreme scale would overflow.
            unit = float(np.max(stds)) or 1.0
            var = np.clip(ext((stds / unit) ** 2), 0.0, None)
            return ext(curves), np.sqrt(var) * unit
        return ext(self.predict_curves(X))
