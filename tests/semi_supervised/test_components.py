"""The compiled connected components against scipy's."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from npml.semi_supervised._components import HAVE_NUMBA, graph_components

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled paths need numba")


def _same_partition(a, b):
    # equal up to renumbering: every label of a maps to one label of b and back
    pairs = np.unique(np.stack([a, b], 1), axis=0)
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


@pytest.mark.parametrize("directed", [False, True])
def test_components_match_scipy(rng, directed):
    # several components of a chain-like graph, isolated points, one-way edges
    n = 500
    rows = rng.integers(0, n, 600)
    cols = np.clip(rows + rng.integers(-3, 4, 600), 0, n - 1)
    A = sp.csr_matrix((np.ones(600), (rows, cols)), shape=(n, n))
    if not directed:
        A = A.maximum(A.T).tocsr()
    n_comp, labels = graph_components(A)
    n_ref, ref = connected_components(A, directed=False)
    assert n_comp == n_ref
    assert _same_partition(labels, ref)
    assert labels.min() == 0 and labels.max() == n_comp - 1
    # numbered by first point, as scipy
    first = np.array([np.flatnonzero(labels == c)[0] for c in range(n_comp)])
    assert (np.diff(first) > 0).all()
