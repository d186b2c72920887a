"""HammingMultiIndex: the flat index's results (ties by id) on every path, and its contract."""

import os

import numpy as np
import pytest

import npml.hashing._multi_index as mih_module
from npml.hashing import (
    HammingIndex,
    HammingMultiIndex,
    RandomHyperplaneLSH,
    pack_bits,
    unpack_bits,
)

from .test_index import brute_knn, clustered_codes

pytest.importorskip("numba")


@pytest.fixture(params=["probe", "fallback", "normal"])
def budget(request, monkeypatch):
    """Tables from the first code; probing unlimited, always over budget, or as shipped."""
    monkeypatch.setattr(mih_module, "_MIN_TAIL", 0)
    if request.param == "probe":
        monkeypatch.setattr(mih_module, "_BUDGET_SCANS", 1e12)
    elif request.param == "fallback":
        monkeypatch.setattr(mih_module, "_BUDGET_SCANS", 0.0)
        monkeypatch.setattr(mih_module, "_BUDGET_FLOOR", 0)
    return request.param


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(x, y)


def brute_range(codes, ids, queries, n_bits, radius):
    bits = unpack_bits(codes, n_bits).astype(np.int16)
    lims, D, I = [0], [], []
    for qb in unpack_bits(queries, n_bits).astype(np.int16):
        d = np.abs(bits - qb).sum(1)
        hit = np.flatnonzero(d <= radius)
        order = np.lexsort((ids[hit], d[hit]))
        D.append(d[hit][order])
        I.append(ids[hit][order])
        lims.append(lims[-1] + hit.size)
    return np.array(lims), np.concatenate(D).astype(np.int32), np.concatenate(I)


@pytest.mark.parametrize("n_bits", [16, 32, 64, 100, 128])
@pytest.mark.parametrize("kind", ["random", "clustered"])
def test_search_and_range_search_equal_brute_force(rng, budget, n_bits, kind):
    n = 2500
    if kind == "random":
        codes = pack_bits(rng.integers(0, 2, size=(n, n_bits), dtype=np.uint8))
    else:  # many exact ties, several substrings shared: the duplicate rule matters
        codes = clustered_codes(rng, n, n_bits, n_centres=15, flip=0.04)
    ids = rng.permutation(4 * n)[:n]
    queries = np.vstack([codes[:6], clustered_codes(rng, 6, n_bits, n_centres=15, flip=0.1)])
    # auto, short substrings (many tables), and long ones (few, large tables; <= 64 bits
    # only: unlimited probing of 25-bit tables at large radii is slow by design)
    tables = [None, n_bits // 8] + ([max(2, -(-n_bits // 26))] if n_bits <= 64 else [])
    for n_tables in tables:
        index = HammingMultiIndex(n_bits, n_tables, n_jobs=2)
        index.add(codes, ids=ids)
        assert index.n_tables_ >= 1
        for k in (1, 5, 37, n):
            D, I = index.search(queries, k)
            eD, eI = brute_knn(codes, ids, queries, n_bits, k)
            assert D.dtype == np.int32 and I.dtype == np.int64
            np.testing.assert_array_equal(D, eD)
            np.testing.assert_array_equal(I, eI)
        for radius in (0, 2, n_bits // 8, n_bits // 3 if kind == "clustered" else 1):
            assert_same(
                index.range_search(queries, radius),
                brute_range(codes, ids, queries, n_bits, radius),
            )
        if budget == "fallback":
            assert index.fallback_queries_ == len(queries)
        if budget == "probe":
            assert index.fallback_queries_ == 0


def test_lsh_codes_of_clustered_data_are_searched_by_probing(rng):
    """The case the index exists for: near neighbours, answered without the scan."""
    centres = rng.normal(size=(200, 16))
    X = centres[rng.integers(0, 200, 30_000)] + 0.1 * rng.normal(size=(30_000, 16))
    enc = RandomHyperplaneLSH(64, center=True, random_state=0).fit(X)
    codes = enc.encode(X)
    queries = enc.encode(centres[rng.integers(0, 200, 40)] + 0.1 * rng.normal(size=(40, 16)))
    flat, mih = HammingIndex(64, n_jobs=2), HammingMultiIndex(64, n_jobs=2)
    flat.add(codes)
    mih.add(codes)
    assert mih.n_tables_ == 4  # round(64 / log2(30000))
    for k in (1, 10, 100):
        assert_same(mih.search(queries, k), flat.search(queries, k))
        assert mih.fallback_queries_ == 0
        for j in (0, 7):  # single queries too
            assert_same(mih.search(queries[j], k), flat.search(queries[j], k))
    assert_same(mih.range_search(queries, 6), flat.range_search(queries, 6))
    # bounded memory: m tables of (code copy + int32 row) per code, plus the offsets
    per_code = 4 * (8 + 4) + 8 + 8
    assert mih.nbytes < 1.6 * per_code * len(codes) + 4 * 4 * (2**16 + 1)


def test_incremental_add_tail_and_rebuild(rng, monkeypatch):
    monkeypatch.setattr(mih_module, "_MIN_TAIL", 100)
    codes = clustered_codes(rng, 6000, 64, n_centres=30, flip=0.06)
    ids = rng.permutation(10**6)[:6000]
    mih, flat = HammingMultiIndex(64), HammingIndex(64)
    q = np.vstack([codes[::500], clustered_codes(rng, 4, 64)])
    rebuilt = set()
    for a in range(0, 6000, 700):
        mih.add(codes[a : a + 700], ids=ids[a : a + 700])
        flat.add(codes[a : a + 700], ids=ids[a : a + 700])
        rebuilt.add(mih._n_idx)
        assert mih._n_idx <= mih.ntotal  # a tail may be waiting for the next rebuild
        for k in (1, 10, 250):
            assert_same(mih.search(q, k), flat.search(q, k))
        assert_same(mih.range_search(q, 9), flat.range_search(q, 9))
    assert len(rebuilt) > 2  # several rebuilds happened along the way
    mih.add(codes[:1] ^ np.uint8(1))  # default ids continue after the largest id
    flat.add(codes[:1] ^ np.uint8(1))
    assert mih.ids[-1] == flat.ids[-1] == ids.max() + 1
    assert_same(mih.search(q, 7), flat.search(q, 7))


def test_remove_ids_then_search(rng, budget):
    codes = clustered_codes(rng, 3000, 64, n_centres=20, flip=0.05)
    mih, flat = HammingMultiIndex(64), HammingIndex(64)
    mih.add(codes)
    flat.add(codes)
    gone = rng.choice(3000, size=900, replace=False)
    assert mih.remove_ids(np.append(gone, 10**9)) == flat.remove_ids(gone) == 900
    assert mih.ntotal == 2100
    q = codes[gone[:8]]  # their own codes are gone: the answers must not return them
    for k in (1, 10, 2100, 10**9):
        D, I = mih.search(q, k)
        assert_same((D, I), flat.search(q, k))
        assert not np.isin(I, gone).any()
    assert_same(mih.range_search(q, 5), flat.range_search(q, 5))
    with pytest.raises(ValueError, match="not in the index"):
        mih.reconstruct(gone[:1])
    np.testing.assert_array_equal(mih.reconstruct(mih.ids[:5]), flat.reconstruct(mih.ids[:5]))
    mih.reset()
    assert mih.ntotal == 0 and mih.search(q, 3)[0].shape == (8, 0)


def test_save_load_round_trip_corruption_and_atomicity(rng, tmp_path, monkeypatch):
    codes = clustered_codes(rng, 20_000, 100, n_centres=40, flip=0.05)
    ids = rng.permutation(10**5)[:20_000]
    mih = HammingMultiIndex(100, 5, n_jobs=2)
    mih.add(codes, ids=ids)
    path = tmp_path / "codes.npmlmih"
    mih.save(path)
    back = HammingMultiIndex.load(path)
    assert back.n_tables == 5 and back.ntotal == 20_000 and back.n_jobs is None
    q = codes[:20]
    assert_same(back.search(q, 11), mih.search(q, 11))
    assert_same(back.range_search(q, 8), mih.range_search(q, 8))
    raw = path.read_bytes()
    for name, data in (("short", raw[:-50]), ("flip", raw[:60] + b"\x00" + raw[61:])):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match=r"truncated|checksum"):
            HammingMultiIndex.load(tmp_path / name)
    HammingIndex(100).save(tmp_path / "flat")
    with pytest.raises(ValueError, match="magic"):
        HammingMultiIndex.load(tmp_path / "flat")  # the flat format is not this one

    def crash(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", crash)
    other = HammingMultiIndex(100)
    other.add(codes[:10])
    with pytest.raises(OSError, match="disk full"):
        other.save(path)
    assert path.read_bytes() == raw  # the old file is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["codes.npmlmih", "flat", "flip", "short"]


def test_contract_checks(rng):
    index = HammingMultiIndex(64)
    codes = pack_bits(rng.integers(0, 2, size=(10, 64), dtype=np.uint8))
    sentinel = np.iinfo(np.int64).max
    for bad in ([sentinel] * 10, np.arange(10) + 0.5, [-1] * 10):
        with pytest.raises(ValueError, match=r"2\*\*63|integers"):
            index.add(codes, ids=bad)
    assert index.ntotal == 0
    index.add(codes)
    with pytest.raises(ValueError, match="unique"):
        index.add(codes[:1], ids=[3])
    for bad in ([1.7], [sentinel], [True]):
        with pytest.raises(ValueError, match=r"2\*\*63|integers"):
            index.remove_ids(bad)
        with pytest.raises(ValueError, match=r"2\*\*63|integers"):
            index.reconstruct(bad)
    assert index.ntotal == 10
    D, I = index.search(codes[:2], 10**8)  # k clamped to ntotal
    assert D.shape == (2, 10)
    eD, eI = brute_knn(codes, np.arange(10), codes[:2], 64, 10)
    assert_same((D, I), (eD.astype(np.int32), eI))
    for k in (0, -2, 2.0):
        with pytest.raises(ValueError, match="k must be"):
            index.search(codes[:1], k)
    with pytest.raises(ValueError, match="radius"):
        index.range_search(codes[:1], -1)
    with pytest.raises(ValueError, match="bytes per code"):
        index.search(np.zeros((1, 4), np.uint8), 1)
    for bad in (0, 2, 65, 1.5):  # 64 bits need >= 3 tables of <= 26 bits
        with pytest.raises(ValueError, match="n_tables"):
            HammingMultiIndex(64, bad)
    with pytest.raises(ValueError, match="n_jobs"):
        HammingMultiIndex(64, n_jobs=0)
    with pytest.warns(FutureWarning, match="n_threads"):
        assert HammingMultiIndex(64, n_threads=2).n_jobs == 2


def test_threads_give_the_same_answers(rng, monkeypatch):
    monkeypatch.setattr(mih_module, "_MIN_TAIL", 0)
    codes = clustered_codes(rng, 4000, 128, n_centres=25, flip=0.05)
    q = clustered_codes(rng, 61, 128, n_centres=25, flip=0.08)
    out = []
    for n_jobs in (1, 2, -1):
        index = HammingMultiIndex(128, n_jobs=n_jobs)
        index.add(codes)
        out.append((index.search(q, 9), index.range_search(q, 20)))
    for a in out[1:]:
        assert_same(a[0], out[0][0])
        assert_same(a[1], out[0][1])
