"""Discovery of npml's public estimators, in the manner of ``sklearn.utils.all_estimators``."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

from sklearn.base import BaseEstimator

# Sub-packages that hold no estimators (and may need optional dependencies).
_SKIP = {"npml.experiments", "npml.cli", "npml.datasets", "npml.utils"}


def all_estimators() -> list[tuple[str, type]]:
    """Every public estimator class of npml.

    A class counts when it derives from :class:`sklearn.base.BaseEstimator`, is defined
    inside npml, has a public name and is exported by its sub-package (the names a user
    imports).

    Returns
    -------
    estimators : list of (name, class)
        Sorted by name.

    Examples
    --------
    >>> from npml.utils import all_estimators
    >>> ("SparseOnlineGPRegressor" in dict(all_estimators()))
    True
    """
    import npml

    found: dict[str, type] = {}
    for info in pkgutil.iter_modules(npml.__path__, prefix="npml."):
        if not info.ispkg or info.name in _SKIP:
            continue
        module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseEstimator)
                and obj.__module__.startswith("npml.")
                and not name.startswith("_")
                and not inspect.isabstract(obj)
            ):
                found[name] = obj
    return sorted(found.items())
