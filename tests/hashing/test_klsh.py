"""Kernel LSH and its pre-image variants (report §5.1) against the report's equation, the
linear-kernel closed form, exact kernel neighbours and kernel-evaluation counts."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, DotProduct

from npml.hashing import KernelLSH


def clustered(n: int, d: int = 16, n_clusters: int = 40, offset: float = 20.0, seed: int = 0):
    """Gaussian clusters away from the origin (as most real data are)."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=3.0, size=(n_clusters, d))
    labels = rng.integers(0, n_clusters, size=n)
    return centres[labels] + rng.normal(size=(n, d)) + offset


def ring_mixture(n: int, seed: int = 0):
    """Non-negative 10-D data on noisy rings (a non-Gaussian, curved support)."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, n)
    ring = rng.integers(0, 4, n)
    base = np.column_stack([np.cos(angle), np.sin(angle)]) * (1.0 + ring[:, None])
    lift = rng.normal(size=(2, 10))
    return np.abs(base @ lift + 0.15 * rng.normal(size=(n, 10))) + 1.0


def kernel_recall(enc, X_db, X_q, kernel, k: int = 10, depth: int = 100) -> float:
    """Share of each query's k true kernel neighbours among its `depth` nearest codes."""
    truth = np.argsort(-kernel(X_q, X_db), axis=1)[:, :k]
    C_db, C_q = enc.encode(X_db), enc.encode(X_q)
    ham = np.bitwise_count(C_q[:, None, :] ^ C_db[None, :, :]).sum(2, dtype=np.int64)
    found = np.argsort(ham, axis=1, kind="stable")[:, :depth]
    return float(np.mean([len(set(a) & set(b)) / k for a, b in zip(truth, found, strict=True)]))


def report_equation(X_sample, kernel, subsets, t):
    """The report's §5.1 formula, computed directly: for bit i and coordinate j,
    z_ij = (1/sqrt t) X_j . K^{-3/2} sum_{k in S_i} k_{x_k}, K the centred kernel matrix
    (K^{-3/2} on its range: KLSH drops the null and negative eigenvalues)."""
    K = kernel(X_sample)
    p = K.shape[0]
    H = np.eye(p) - 1.0 / p
    Kc = H @ K @ H
    ev, V = np.linalg.eigh(Kc)
    keep = ev > 1e-10 * ev.max()
    K_m32 = (V[:, keep] * ev[keep] ** -1.5) @ V[:, keep].T
    Z = np.empty((len(subsets), X_sample.shape[1]))
    for i, S in enumerate(subsets):
        col_sum = Kc[:, S].sum(axis=1)  # sum_{k in S_i} k_{x_k}
        coef = K_m32 @ col_sum
        for j in range(X_sample.shape[1]):
            Z[i, j] = X_sample[:, j] @ coef / np.sqrt(t)
    return Z


def test_literal_preimages_are_the_report_equation(rng):
    X = rng.normal(size=(150, 5)) + 3.0
    enc = KernelLSH(12, kernel=RBF(2.0), n_samples=60, preimage="literal", random_state=3).fit(X)
    assert enc.preimage_ == "literal" and enc.subsets_.shape == (12, 15)
    expected = report_equation(enc.sample_, enc.kernel_, enc.subsets_, enc.subset_size_)
    np.testing.assert_allclose(enc.preimages_, expected, rtol=1e-7, atol=1e-9)
    # The weights are zero-sum (K is centred): z is a direction, not a point of the data.
    np.testing.assert_allclose(enc.weights_.sum(0), 0.0, atol=1e-8)
    assert enc.kernel_evaluations_per_point_ == 12
    np.testing.assert_allclose(enc.transform(enc.sample_).mean(0), 0.5, atol=0.02)


def test_literal_preimage_is_exact_for_a_linear_kernel(rng):
    # <phi(x), r> = x^T X^T w for the linear kernel, so KLSH's projection is an affine
    # function of k(x, z): sqrt(t) (k(x, z) - mean^T z) with the literal pre-image z.
    X = rng.normal(size=(90, 4))
    kern = DotProduct(sigma_0=0.0)
    lit = KernelLSH(10, kernel=kern, n_samples=40, preimage="literal", random_state=0).fit(X)
    klsh = KernelLSH(10, kernel=kern, n_samples=40, random_state=0).fit(X)
    Xt = rng.normal(size=(25, 4))
    z = lit.preimages_
    expected = np.sqrt(lit.subset_size_) * (Xt @ z.T - lit.sample_.mean(0) @ z.T)
    np.testing.assert_allclose(klsh.project(Xt), expected, rtol=1e-8, atol=1e-8)


def test_anchored_preimages_lie_on_the_report_direction_from_the_sample_mean(rng):
    X = rng.normal(size=(200, 6)) + 5.0
    enc = KernelLSH(16, n_samples=80, preimage=True, random_state=1).fit(X)
    assert enc.preimage_ == "anchored" and enc.kernel_evaluations_per_point_ == 16
    direction = enc.weights_.T @ enc.sample_ / np.sqrt(enc.subset_size_)
    np.testing.assert_allclose(
        enc.preimages_, enc.sample_.mean(0) + enc.preimage_scales_[:, None] * direction
    )
    assert np.all(enc.preimage_scales_ > 0)
    same = KernelLSH(16, n_samples=80, preimage="anchored", random_state=1).fit(X)
    np.testing.assert_array_equal(same.transform(X), enc.transform(X))


def test_anchored_codes_are_translation_invariant_and_the_literal_ones_are_not():
    # A stationary kernel sees only differences: shifting the data must not change the codes.
    X = clustered(400, d=8, offset=0.0)
    kern = RBF(4.0)
    shifted = X + 25.0
    for pre, invariant in ((False, True), ("anchored", True), ("literal", False)):
        a = KernelLSH(32, kernel=kern, preimage=pre, random_state=0).fit(X)
        b = KernelLSH(32, kernel=kern, preimage=pre, random_state=0).fit(shifted)
        differ = np.mean(a.transform(X) != b.transform(shifted))
        if invariant:
            assert differ < 1e-3, (pre, differ)
        else:
            assert differ > 0.2, (pre, differ)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("data", ["clustered", "rings"])
def test_anchored_keeps_klsh_quality_and_the_literal_formula_collapses(data, seed):
    X = clustered(2100, seed=seed) if data == "clustered" else ring_mixture(2100, seed=seed)
    X_q, X_db = X[:100], X[100:]
    kern = RBF(4.0) if data == "clustered" else None
    recall = {}
    for pre in (False, "anchored", "literal"):
        enc = KernelLSH(64, kernel=kern, preimage=pre, random_state=seed).fit(X_db)
        recall[pre] = kernel_recall(enc, X_db, X_q, enc.kernel_)
    assert recall[False] > 0.3  # the task can show an effect at all
    assert recall["anchored"] >= 0.8 * recall[False], recall
    assert recall["literal"] < 0.5 * recall[False], recall


class CountingRBF(RBF):
    """RBF that counts the kernel values it computes (pairs of points)."""

    pairs = 0

    def __call__(self, X, Y=None, eval_gradient=False):
        CountingRBF.pairs += X.shape[0] * (X.shape[0] if Y is None else Y.shape[0])
        return super().__call__(X, Y, eval_gradient)


@pytest.mark.parametrize("pre", [False, "anchored", "literal"])
def test_encoding_costs_p_kernel_values_per_point_or_one_per_bit(rng, pre):
    X = rng.normal(size=(500, 3))
    enc = KernelLSH(24, kernel=CountingRBF(1.5), n_samples=120, preimage=pre, random_state=0)
    enc.fit(X)
    CountingRBF.pairs = 0
    enc.encode(X[:200])
    per_point = CountingRBF.pairs / 200
    assert per_point == (120 if pre is False else 24) == enc.kernel_evaluations_per_point_


def test_small_and_degenerate_samples(rng):
    X = np.repeat(rng.normal(size=(1, 3)), 40, axis=0)  # every point the same
    for pre in (False, "anchored", "literal"):
        bits = KernelLSH(8, preimage=pre, random_state=0).fit(X).transform(X)
        assert np.all(bits == bits[0])  # identical points, identical codes
    with pytest.raises(ValueError, match="at least 2 samples"):
        KernelLSH(4).fit(X[:1])


class SubclassedRBF(RBF):
    """Same kernel; a subclass is evaluated by RBF.__call__ (cdist), not the BLAS path."""


@pytest.mark.parametrize("pre", [False, "anchored"])
def test_the_blas_rbf_path_gives_the_kernel_values_of_sklearn_rbf(rng, pre):
    X = rng.normal(size=(600, 7)) * [1, 2, 3, 1, 1, 5, 1]
    fast = KernelLSH(32, kernel=RBF(2.5), preimage=pre, random_state=4).fit(X)
    plain = KernelLSH(32, kernel=SubclassedRBF(2.5), preimage=pre, random_state=4).fit(X)
    np.testing.assert_allclose(fast.project(X), plain.project(X), rtol=1e-8, atol=1e-10)
    ard = RBF(np.array([1.0, 2, 3, 1, 1, 5, 1]))
    a = KernelLSH(16, kernel=ard, random_state=0).fit(X)
    b = KernelLSH(16, kernel=SubclassedRBF(ard.length_scale), random_state=0).fit(X)
    np.testing.assert_allclose(a.project(X), b.project(X), rtol=1e-8, atol=1e-10)
