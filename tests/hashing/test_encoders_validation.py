"""Bad and extreme input to every public encoder and to pack_bits / unpack_bits: a clear
ValueError naming the argument, or correct codes (overflow- and underflow-scale data)."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, DotProduct

from npml.hashing import (
    ITQ,
    KernelLSH,
    LinearSpectralHashing,
    PCAHashing,
    RandomHyperplaneLSH,
    SpectralHashing,
    pack_bits,
    unpack_bits,
)

ENCODERS = [
    RandomHyperplaneLSH(12, random_state=0),
    RandomHyperplaneLSH(12, center=True, random_state=0),
    KernelLSH(12, n_samples=60, random_state=0),
    KernelLSH(12, n_samples=60, preimage=True, random_state=0),
    KernelLSH(12, n_samples=60, preimage="literal", random_state=0),
    SpectralHashing(12),
    LinearSpectralHashing(7),
    PCAHashing(8),
    ITQ(8, random_state=0),
]


def fresh(enc):
    return type(enc)(**enc.get_params())


@pytest.fixture
def X(rng):
    return rng.uniform(0.1, 1.0, size=(150, 8))


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
@pytest.mark.parametrize("exponent", [990, 500, -990, -1060])
def test_codes_are_invariant_to_power_of_two_rescaling_at_any_magnitude(enc, X, exponent):
    # 2^990 ~ 1e298 (squares overflow), 2^-990 ~ 1e-298 and 2^-1060 (subnormal: squares
    # underflow).  Every encoder's bits are invariant to rescaling the data, so the codes of
    # the rescaled data must be exactly those of the original.
    ref = fresh(enc).fit(X).transform(X)
    Xs = np.ldexp(X, exponent)
    if exponent == -1060:
        Xs = np.ldexp(np.round(np.ldexp(X, 20)), -1080)  # exactly representable subnormals
        ref = fresh(enc).fit(np.ldexp(Xs, 1080)).transform(np.ldexp(Xs, 1080))
    with np.errstate(all="raise"):  # no overflow, invalid value or division by zero inside
        enc2 = fresh(enc).fit(Xs)
        bits = enc2.transform(Xs)
    np.testing.assert_array_equal(bits, ref)
    assert np.all(np.isfinite(enc2.project(Xs)))


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
def test_values_near_1e300_work(enc, X):
    ref = fresh(enc).fit(X).transform(X)
    bits = fresh(enc).fit(X * 1e300).transform(X * 1e300)
    assert np.mean(bits == ref) > 0.98  # 1e300 is no power of two: rounding may flip a tie


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
def test_huge_rows_at_transform_give_finite_scores_never_nan(enc, X):
    model = fresh(enc).fit(X)
    Xt = X[:5].copy()
    Xt[0, :] = 1e308
    Xt[1, ::2], Xt[1, 1::2] = 1e308, -1e308
    Xt[2, 0] = -1e300
    if isinstance(enc, SpectralHashing):
        # Sinusoids cannot be evaluated where the principal coordinates overflow: refused.
        with pytest.raises(ValueError, match="bounding box"):
            model.project(Xt[:2])
        Xt = Xt[2:]
    scores = model.project(Xt)
    assert not np.any(np.isnan(scores))
    if not isinstance(enc, KernelLSH | SpectralHashing):
        # affine encoders: the sign is exact (computed on the row divided by a power of two)
        W = {
            RandomHyperplaneLSH: lambda m: (m.mean_, m.hyperplanes_),
            PCAHashing: lambda m: (m.mean_, m.components_),
            ITQ: lambda m: (m.mean_, m.components_ @ m.rotation_),
            LinearSpectralHashing: lambda m: (m.offset_, m.projections_),
        }[type(enc)](model)
        s = 2.0**-1000
        np.testing.assert_array_equal(scores >= 0, ((Xt * s - W[0] * s) @ W[1]) >= 0)


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_is_refused_at_fit_and_transform(enc, X, bad):
    Xb = X.copy()
    Xb[4, 2] = bad
    with pytest.raises(ValueError, match=r"NaN|infinity"):
        fresh(enc).fit(Xb)
    model = fresh(enc).fit(X)
    for method in (model.transform, model.encode, model.project):
        with pytest.raises(ValueError, match=r"NaN|infinity"):
            method(Xb)


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
def test_wrong_shapes_are_refused(enc, X):
    with pytest.raises(ValueError, match=r"2D array|Expected 2D"):
        fresh(enc).fit(X[:, 0])
    model = fresh(enc).fit(X)
    with pytest.raises(ValueError, match="features"):
        model.transform(X[:, :5])
    with pytest.raises(ValueError, match="0 sample"):
        fresh(enc).fit(X[:0])


@pytest.mark.parametrize("enc", ENCODERS, ids=repr)
def test_a_failed_fit_leaves_the_encoder_as_it_was(enc, X):
    model = fresh(enc).fit(X)
    before = model.transform(X)
    state = {k: v for k, v in vars(model).items() if k.endswith("_")}
    Xb = X.copy()
    Xb[0, 0] = np.nan
    with pytest.raises(ValueError):
        model.fit(Xb)
    with pytest.raises(ValueError):
        model.fit(X[:, :3] - 5.0 if isinstance(enc, LinearSpectralHashing) else X[:0])
    assert {k for k in vars(model) if k.endswith("_")} == set(state)
    assert model.n_features_in_ == 8
    np.testing.assert_array_equal(model.transform(X), before)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: RandomHyperplaneLSH(0), "n_bits"),
        (lambda: RandomHyperplaneLSH(8, center="yes"), "center"),
        (lambda: KernelLSH(8, n_samples=1), "n_samples"),
        (lambda: KernelLSH(8, subset_size=0), "subset_size"),
        (lambda: KernelLSH(8, preimage="literl"), "preimage"),
        (lambda: KernelLSH(8, preimage="anchor"), "preimage"),
        (lambda: KernelLSH(8, kernel="rbf"), "kernel"),
        (lambda: KernelLSH(8, random_state="x"), "random_state"),
        (lambda: SpectralHashing(-3), "n_bits"),
        (lambda: SpectralHashing(2.5), "n_bits"),
        (lambda: LinearSpectralHashing(4, shift="mn"), "shift"),
        (lambda: PCAHashing(None), "n_bits"),
        (lambda: ITQ(4, n_iter=-1), "n_iter"),
    ],
)
def test_misspelt_and_out_of_range_parameters_name_the_parameter(X, make, name):
    with pytest.raises(ValueError, match=f"'{name}' parameter"):
        make().fit(X)


def test_too_many_bits_for_the_data(X):
    for enc, limit in ((PCAHashing(9), 8), (ITQ(9), 8), (LinearSpectralHashing(8), 7)):
        with pytest.raises(ValueError, match=f"at most {limit} bits.*n_bits=9|n_bits=8"):
            enc.fit(X)


def test_kernel_lsh_with_a_kernel_that_overflows_on_x_is_refused(X):
    # A user's kernel keeps its own units (no rescaling); where it overflows, say so.
    with pytest.raises(ValueError, match=r"kernel .* not finite"):
        KernelLSH(8, kernel=DotProduct(sigma_0=1.0), n_samples=40).fit(X * 1e300)
    model = KernelLSH(8, kernel=DotProduct(sigma_0=1.0), n_samples=40, random_state=0).fit(X)
    with pytest.raises(ValueError, match=r"kernel .* not finite"):
        model.transform(np.full((2, 8), 1e308))
    # a stationary kernel far from the data is 0 there: finite, so it works
    rbf = KernelLSH(8, kernel=RBF(1.0), n_samples=40, preimage=True, random_state=0).fit(X)
    assert rbf.transform(np.full((2, 8), 1e300)).shape == (2, 8)


def test_pack_and_unpack_bits_round_trip_and_validate(rng):
    bits = rng.integers(0, 2, size=(7, 21)).astype(np.uint8)
    codes = pack_bits(bits)
    assert codes.shape == (7, 3) and codes.dtype == np.uint8
    np.testing.assert_array_equal(unpack_bits(codes, 21), bits)
    np.testing.assert_array_equal(pack_bits(bits.astype(bool)), codes)
    assert bits[0, 0] == (codes[0, 0] & 1)  # least significant bit first
    assert pack_bits(np.zeros((0, 5))).shape == (0, 1)
    with pytest.raises(ValueError, match="bits must hold only 0 and 1"):
        pack_bits(bits * 2)
    with pytest.raises(ValueError, match="bits must hold only 0 and 1"):
        pack_bits(rng.normal(size=(3, 8)))
    with pytest.raises(ValueError, match="bits must be 2-D"):
        pack_bits(bits[0])
    with pytest.raises(ValueError, match="bits contains NaN"):
        pack_bits(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="bits must hold 0/1 numbers"):
        pack_bits(np.array([["a", "b"]]))
    with pytest.raises(ValueError, match="n_bits=25 needs 4 bytes"):
        unpack_bits(codes, 25)
    with pytest.raises(ValueError, match="n_bits must be an integer in"):
        unpack_bits(codes, 0)
    with pytest.raises(ValueError, match="n_bits must be an integer;"):
        unpack_bits(codes, 8.0)
    with pytest.raises(ValueError, match="codes must be packed bytes"):
        unpack_bits(codes.astype(np.int64) - 1, 8)
    with pytest.raises(ValueError, match="codes must be packed bytes"):
        unpack_bits(codes.astype(float), 8)
    with pytest.raises(ValueError, match="codes must be 2-D"):
        unpack_bits(codes[0], 8)
