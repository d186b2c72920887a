"""Dask paths on a 2-worker LocalCluster give the single-machine results exactly."""

import numpy as np
import pytest

da = pytest.importorskip("dask.array")
distributed = pytest.importorskip("distributed")

from npml.hashing import (  # noqa: E402
    ITQ,
    HammingIndex,
    KernelLSH,
    LinearSpectralHashing,
    PCAHashing,
    RandomHyperplaneLSH,
)
from npml.hashing._dask import sharded_search  # noqa: E402


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


@pytest.mark.parametrize(
    "enc",
    [
        RandomHyperplaneLSH(24, center=True, random_state=0),
        LinearSpectralHashing(24),
        PCAHashing(24),
        ITQ(24, n_iter=20, random_state=0),
    ],
    ids=lambda e: type(e).__name__,
)
def test_fit_and_encode_from_dask_match_numpy(client, enc):
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(6000, 30))
    Xd = da.from_array(X, chunks=(1500, 30))
    local = type(enc)(**enc.get_params()).fit(X)
    dist = type(enc)(**enc.get_params()).fit(Xd)
    codes = dist.encode(Xd)
    assert isinstance(codes, da.Array)
    np.testing.assert_array_equal(codes.compute(), local.encode(X))
    np.testing.assert_array_equal(dist.transform(Xd).compute(), local.transform(X))


def test_sharded_search_matches_one_index(client):
    rng = np.random.default_rng(1)
    codes = rng.integers(0, 4, size=(9000, 8), dtype=np.uint8)  # many ties
    ids = rng.permutation(20000)[:9000]
    index = HammingIndex(64)
    index.add(codes, ids=ids)
    q = codes[:25]
    D, I = index.search(q, 12)
    Ds, Is = sharded_search(da.from_array(codes, chunks=(2000, 8)), q, 12, n_bits=64, ids=ids)
    np.testing.assert_array_equal(Ds, D)
    np.testing.assert_array_equal(Is, I)
    # shards smaller than k, threads inside each shard, k clamped to the number of codes
    D, I = index.search(q, 700)
    small = da.from_array(codes, chunks=(500, 8))
    Ds, Is = sharded_search(small, q, 700, n_bits=64, ids=ids, n_jobs=2)
    np.testing.assert_array_equal(Ds, D)
    np.testing.assert_array_equal(Is, I)
    Ds, Is = sharded_search(small[:30], q, 10**9, n_bits=64, ids=ids[:30])
    assert Ds.shape == Is.shape == (25, 30)
    with pytest.raises(ValueError, match="2\\*\\*63"):
        sharded_search(small[:2], q, 1, n_bits=64, ids=[1, 2**63 - 1])


def test_dask_refusals(client):
    Xd = da.from_array(np.random.default_rng(0).uniform(size=(100, 5)), chunks=(50, 5))
    with pytest.raises(ValueError, match="cannot be fitted from a dask array"):
        KernelLSH(4).fit(Xd)
    bad = Xd.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        PCAHashing(2).fit(bad)
    with pytest.raises(ValueError, match="positive degrees"):
        LinearSpectralHashing(2).fit(Xd - 0.5)  # mixed signs: some degrees are negative
