"""scikit-learn's parameter conventions for learners that do not learn from ``(X, y)``.

Value and policy-gradient learners read transitions, not ``(X, y)`` pairs, so they are not
scikit-learn estimators (the estimator checks would feed them ``(X, y)``).  They still
behave like one: parameters stored verbatim in ``__init__``, ``get_params``/``set_params``,
``sklearn.base.clone``, declared ``_parameter_constraints`` checked when learning starts,
and scikit-learn's readable ``repr``.  This mixin lends them scikit-learn's own methods.
"""

from __future__ import annotations

from sklearn.base import BaseEstimator

from ..utils._sklearn_compat import validate_parameter_constraints

__all__ = ["ParamsMixin"]


class ParamsMixin:
    """``get_params``, ``set_params``, ``clone`` support, ``repr`` and parameter validation."""

    _parameter_constraints: dict = {}  # noqa: RUF012 (overridden by each class)

    _get_param_names = classmethod(BaseEstimator._get_param_names.__func__)
    get_params = BaseEstimator.get_params
    set_params = BaseEstimator.set_params

    def __repr__(self) -> str:
        # scikit-learn's printer only formats BaseEstimator instances; this is its
        # print_changed_only form: the parameters that differ from their defaults
        import inspect

        defaults = {
            k: v.default
            for k, v in inspect.signature(type(self).__init__).parameters.items()
            if v.default is not inspect.Parameter.empty
        }
        parts = []
        for name, value in self.get_params(deep=False).items():
            default = defaults.get(name, inspect.Parameter.empty)
            same = value is default
            if not same:
                try:
                    same = bool(value == default)
                except Exception:  # arrays and the like: shown
                    same = False
            if not same:
                text = repr(value)
                parts.append(f"{name}={text if len(text) <= 60 else text[:57] + '...'}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def _validate_params(self) -> None:
        validate_parameter_constraints(
            self._parameter_constraints,
            self.get_params(deep=False),
            caller_name=self.__class__.__name__,
        )
