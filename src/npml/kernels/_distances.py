"""Data-driven kernel scales."""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import pdist

from ..utils import check_array_arg

__all__ = ["median_pairwise_distance"]


def median_pairwise_distance(X) -> float:
    """Median of the non-zero pairwise Euclidean distances of ``X`` (1.0 if all coincide).

    The usual default length scale of an RBF kernel built from data.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)

    Returns
    -------
    float

    Examples
    --------
    >>> median_pairwise_distance([[0.0], [1.0], [3.0]])
    2.0
    """
    X = check_array_arg(X, "X", ndim=2)
    dist = pdist(X)
    return float(np.median(dist[dist > 0])) if np.any(dist > 0) else 1.0
