from sklearn.base import BaseEstimator

import npml.gaussian_process
from npml.utils import all_estimators


def test_all_estimators_lists_public_npml_estimators_sorted():
    found = all_estimators()
    names = [n for n, _ in found]
    assert names == sorted(names) and len(names) == len(set(names))
    assert dict(found)["SparseOnlineGPRegressor"] is npml.gaussian_process.SparseOnlineGPRegressor
    for name, cls in found:
        assert issubclass(cls, BaseEstimator)
        assert cls.__module__.startswith("npml.") and not name.startswith("_")
