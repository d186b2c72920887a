"""Binary encoders against closed forms and peers."""

import numpy as np
import pytest
from sklearn.datasets import load_digits
from sklearn.decomposition import PCA
from sklearn.gaussian_process.kernels import DotProduct

from npml.hashing import (
    ITQ,
    KernelLSH,
    LinearSpectralHashing,
    PCAHashing,
    RandomHyperplaneLSH,
    SpectralHashing,
    pack_bits,
)

ENCODERS = [
    RandomHyperplaneLSH(24, center=True, random_state=0),
    KernelLSH(24, n_samples=100, random_state=0),
    KernelLSH(24, n_samples=100, preimage=True, random_state=0),
    KernelLSH(24, n_samples=100, preimage="literal", random_state=0),
    SpectralHashing(24),
    LinearSpectralHashing(24),
    PCAHashing(24),
    ITQ(24, random_state=0),
]


@pytest.mark.parametrize("enc", ENCODERS, ids=lambda e: repr(e))
def test_encode_packs_transform_and_codes_are_deterministic(enc):
    X = load_digits().data[:400]
    bits = enc.fit(X).transform(X)
    assert bits.dtype == np.uint8 and bits.shape == (400, 24) and set(np.unique(bits)) <= {0, 1}
    np.testing.assert_array_equal(enc.encode(X), pack_bits(bits))
    assert enc.encode(X).shape == (400, 3)
    # Refitting with the same seed gives the same codes.
    np.testing.assert_array_equal(type(enc)(**enc.get_params()).fit(X).transform(X), bits)
    # No bit is constant on this data (every hash function splits it).
    assert np.all(bits.mean(0) > 0.01) and np.all(bits.mean(0) < 0.99)


def test_random_hyperplane_collision_probability_is_one_minus_angle_over_pi(rng):
    theta = np.array([0.3, 1.0, 2.0])
    X = np.zeros((6, 3))
    X[::2, 0] = 1.0
    X[1::2, 0], X[1::2, 1] = np.cos(theta), np.sin(theta)
    bits = RandomHyperplaneLSH(20000, random_state=0).fit(X).transform(X)
    agree = (bits[::2] == bits[1::2]).mean(1)
    np.testing.assert_allclose(agree, 1 - theta / np.pi, atol=0.015)


def test_klsh_with_a_linear_kernel_is_a_centred_linear_projection(rng):
    X = rng.normal(size=(80, 5))
    enc = KernelLSH(16, kernel=DotProduct(sigma_0=0.0), n_samples=40, random_state=0).fit(X)
    mu = enc.sample_.mean(0)
    Xt = rng.normal(size=(10, 5))
    expected = (Xt - mu) @ (enc.sample_ - mu).T @ enc.weights_
    np.testing.assert_allclose(enc.project(Xt), expected, rtol=1e-9, atol=1e-9)
    assert enc.kernel_evaluations_per_point_ == 40


def test_spectral_hashing_modes_and_first_bit_halves_uniform_data(rng):
    X = np.column_stack([rng.uniform(0, 10, 2000), rng.uniform(0, 1, 2000)])
    enc = SpectralHashing(3).fit(X)
    # The long direction (range 10) carries the three lowest modes m = 1, 2, 3.
    assert enc.modes_.tolist() == [[0, 1], [0, 2], [0, 3]]
    first = enc.transform(X)[:, 0]
    assert abs(first.mean() - 0.5) < 0.03


def test_linear_spectral_hashing_equals_the_n_by_n_spectral_problem(rng):
    X = rng.uniform(0, 1, size=(60, 6))
    enc = LinearSpectralHashing(3).fit(X)
    deg = X @ X.sum(0)
    A = (X / np.sqrt(deg)[:, None]) @ (X / np.sqrt(deg)[:, None]).T
    w, V = np.linalg.eigh(A)
    order = np.argsort(w)[::-1]
    np.testing.assert_allclose(enc.eigenvalues_, w[order][:4], rtol=1e-9, atol=1e-12)
    assert abs(enc.eigenvalues_[0] - 1.0) < 1e-9  # the trivial eigenvector is dropped
    bits = enc.transform(X)
    for i in range(3):
        v = V[:, order[i + 1]]
        same = np.mean(bits[:, i] == (v >= 0))
        assert same in (0.0, 1.0)  # equal up to the global sign of the eigenvector


def test_linear_spectral_hashing_refuses_non_positive_degrees(rng):
    X = rng.normal(size=(50, 4))
    with pytest.raises(ValueError, match="positive degrees"):
        LinearSpectralHashing(2).fit(X)
    enc = LinearSpectralHashing(2, shift="min").fit(X)
    assert enc.transform(X).shape == (50, 2)
    with pytest.raises(ValueError, match="at most 3 bits"):
        LinearSpectralHashing(4).fit(np.abs(X))


def test_pca_hashing_and_itq(rng):
    X = load_digits().data
    pca = PCA(8).fit(X)
    enc = PCAHashing(8).fit(X)
    np.testing.assert_allclose(
        np.abs(enc.project(X)), np.abs(pca.transform(X)), rtol=1e-6, atol=1e-6
    )
    itq = ITQ(8, random_state=0).fit(X)
    np.testing.assert_allclose(itq.rotation_ @ itq.rotation_.T, np.eye(8), atol=1e-10)
    loss = np.array(itq.quantization_loss_)
    assert np.all(np.diff(loss) <= 1e-9 * loss[0])
    with pytest.raises(ValueError, match="at most 64 bits"):
        PCAHashing(65).fit(X)


def test_encoders_refuse_nan(rng):
    X = rng.uniform(size=(20, 4))
    X[3, 1] = np.nan
    for enc in ENCODERS:
        with pytest.raises(ValueError, match="NaN"):
            type(enc)(**{**enc.get_params(), "n_bits": 2}).fit(X)


def test_itq_equals_the_plain_gong_lazebnik_iteration(rng):
    # An independent, plainly written ITQ (dense V^T B every iteration) as the oracle of the
    # sparse sign-flip updates.
    X = rng.normal(size=(3000, 12)) @ rng.normal(size=(12, 12)) + 3.0
    itq = ITQ(10, n_iter=35, random_state=7).fit(X)
    np.testing.assert_allclose(  # the PCA step against numpy's covariance
        np.abs(itq.components_.T @ np.cov(X.T, bias=True) @ itq.components_),
        np.diag(np.sort(np.linalg.eigvalsh(np.cov(X.T, bias=True)))[::-1][:10]),
        atol=1e-8,
    )
    V = (X - itq.mean_) @ itq.components_
    R, _ = np.linalg.qr(np.random.RandomState(7).standard_normal((10, 10)))
    for _ in range(35):
        B = np.where(V @ R >= 0, 1.0, -1.0)
        Us, _, Wt = np.linalg.svd(V.T @ B)
        R = Us @ Wt
    np.testing.assert_allclose(itq.rotation_, R, atol=1e-9)
    np.testing.assert_array_equal(itq.transform(X), (V @ R >= 0).astype(np.uint8))
    # the loss after each update: the iteration's B against the updated rotation
    loss = np.mean(np.sum((B - V @ R) ** 2, axis=1))
    assert itq.quantization_loss_[-1] == pytest.approx(loss, rel=1e-9)
