"""Partially labelled data sets of several kinds, for label-propagation benchmarks and tests.

``make_propagation_workload(kind, n_samples)`` returns ``(X, y, y_partial)`` with a fraction
of the points labelled (at least one per class):

* ``"blobs"``: overlapping classes, ``make_blobs(centers=10, n_features=10,
  cluster_std=3)``;
* ``"mixture"``: 10 well-separated 10-D Gaussian classes (centres of scale 3, unit noise);
* ``"moons-10d"``: a manifold, two moons (noise 0.1) rotated into 10 dimensions with
  isotropic noise 0.02 off the plane;
* ``"swiss-roll"``: a 3-D manifold, the swiss roll (noise 0.3) cut into 4 classes along
  its length;
* ``"text"``: text-like sparse rows, a bag of 40 words from a 2000-word vocabulary drawn
  from one of 10 overlapping topics, tf-idf weighted and L2-normalised (CSR).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from sklearn.datasets import make_blobs, make_moons, make_swiss_roll
from sklearn.utils import check_random_state

from ..utils import check_int_arg, check_option, check_scalar_arg

__all__ = ["PROPAGATION_WORKLOADS", "make_propagation_workload"]

#: The kinds of :func:`make_propagation_workload`.
PROPAGATION_WORKLOADS = ("blobs", "mixture", "moons-10d", "swiss-roll", "text")


def _text(n: int, rng: np.random.RandomState, n_topics: int = 10, vocab: int = 2000):
    # Each topic favours its own 10% of the vocabulary (half of its word mass), the rest
    # is a Zipf-like background shared by all topics: classes overlap as real topics do.
    y = rng.randint(0, n_topics, n)
    background = 1.0 / np.arange(1, vocab + 1)
    background /= background.sum()
    own = vocab // n_topics
    probs = np.tile(0.5 * background, (n_topics, 1))
    for t in range(n_topics):
        probs[t, t * own : (t + 1) * own] += 0.5 / own
    words = 40
    cols = np.empty((n, words), dtype=np.int64)
    for t in range(n_topics):
        rows = np.flatnonzero(y == t)
        cols[rows] = rng.choice(vocab, size=(rows.size, words), p=probs[t])
    X = sp.csr_matrix(
        (np.ones(n * words), cols.ravel(), np.arange(0, n * words + 1, words)), shape=(n, vocab)
    )
    X.sum_duplicates()
    df = np.bincount(X.indices, minlength=vocab)
    X = X @ sp.diags(np.log((1 + n) / (1 + df)) + 1.0)  # tf-idf
    norms = np.sqrt(np.asarray(X.multiply(X).sum(1)).ravel())
    return (sp.diags(1.0 / norms) @ X).tocsr(), y


def make_propagation_workload(
    kind: str,
    n_samples: int,
    *,
    label_fraction: float = 0.01,
    random_state=0,
):
    """A partially labelled data set of the given ``kind`` (see the module docstring).

    Parameters
    ----------
    kind : {"blobs", "mixture", "moons-10d", "swiss-roll", "text"}
    n_samples : int
        >= 20.
    label_fraction : float, default=0.01
        Fraction of labelled points, in (0, 1]; every class gets at least one label.
    random_state : int, RandomState instance or None, default=0

    Returns
    -------
    X : ndarray of shape (n_samples, n_features), or CSR matrix for ``"text"``
    y : ndarray of shape (n_samples,)
        True classes 0..k-1.
    y_partial : ndarray of shape (n_samples,)
        ``y`` on the labelled points, -1 elsewhere.
    """
    kind = check_option(kind, "kind", PROPAGATION_WORKLOADS)
    n = check_int_arg(n_samples, "n_samples", low=20)
    frac = check_scalar_arg(label_fraction, "label_fraction", low=0.0, high=1.0, include_low=False)
    rng = check_random_state(random_state)
    seed = rng.randint(np.iinfo(np.int32).max)
    if kind == "blobs":
        X, y = make_blobs(n, n_features=10, centers=10, cluster_std=3.0, random_state=seed)
    elif kind == "mixture":
        centres = rng.normal(scale=3.0, size=(10, 10))
        y = rng.randint(0, 10, n)
        X = centres[y] + rng.normal(size=(n, 10))
    elif kind == "moons-10d":
        X2, y = make_moons(n, noise=0.1, random_state=seed)
        Q, _ = np.linalg.qr(rng.normal(size=(10, 10)))
        X = np.hstack([X2, 0.02 * rng.normal(size=(n, 8))]) @ Q
    elif kind == "swiss-roll":
        X, t = make_swiss_roll(n, noise=0.3, random_state=seed)
        y = np.digitize(t, np.quantile(t, [0.25, 0.5, 0.75]))
    else:
        X, y = _text(n, rng)
    lab = rng.random_sample(n) < frac
    for c in np.unique(y):  # at least one label per class
        lab[rng.choice(np.flatnonzero(y == c))] = True
    y_partial = np.where(lab, y, -1)
    return X, y, y_partial
