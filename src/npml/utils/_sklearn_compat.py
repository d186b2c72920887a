"""The scikit-learn private APIs npml relies on, in one place.

scikit-learn's declarative parameter validation (``Interval``, ``StrOptions``,
``HasMethods``, ``_fit_context``) is what every scikit-learn estimator uses, but it lives in
private modules that may move between releases; so do the target-normalisation constants of
a fitted ``GaussianProcessRegressor``.  npml imports it only from here, so an
upgrade of scikit-learn touches this file alone.  Tested by ``tests/utils``.
"""

from __future__ import annotations

from sklearn.base import _fit_context
from sklearn.utils._param_validation import (
    HasMethods,
    Interval,
    Options,
    RealNotInt,
    StrOptions,
    validate_parameter_constraints,
)

__all__ = [
    "HasMethods",
    "Interval",
    "Options",
    "RealNotInt",
    "StrOptions",
    "fit_context",
    "gpr_target_normalisation",
    "validate_params",
]

#: ``@fit_context(prefer_skip_nested_validation=True)`` around ``fit``: validates the
#: parameters once and skips re-validation in nested estimators (scikit-learn's
#: ``_fit_context``).
fit_context = _fit_context


def validate_params(estimator) -> None:
    """Check ``estimator``'s parameters against its ``_parameter_constraints``.

    The same check as scikit-learn's private ``BaseEstimator._validate_params``: an invalid
    value raises ``InvalidParameterError`` (a ``ValueError``) naming the parameter, the
    value and what is allowed.
    """
    validate_parameter_constraints(
        estimator._parameter_constraints,
        estimator.get_params(deep=False),
        caller_name=type(estimator).__name__,
    )


def gpr_target_normalisation(model):
    """``(y_std, y_mean)`` of a fitted ``GaussianProcessRegressor(normalize_y=True)``, or None.

    scikit-learn keeps them in the private attributes ``_y_train_std`` and
    ``_y_train_mean``; None when they are absent (a release that renamed them), so the
    caller can recover them from public predictions instead.
    """
    std = getattr(model, "_y_train_std", None)
    mean = getattr(model, "_y_train_mean", None)
    if std is None or mean is None:
        return None
    return std, mean
