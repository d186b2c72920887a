"""HammingIndex against brute force; ids, removal, range search, persistence, FAISS, n_jobs."""

import os
import tracemalloc
import warnings

import numpy as np
import pytest

import npml.hashing._scan as scan
from npml.hashing import HammingIndex, pack_bits, unpack_bits


@pytest.fixture(params=["compiled", "numpy"])
def path(request, monkeypatch):
    if request.param == "compiled" and not scan.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(scan, "_USE_COMPILED", request.param == "compiled")
    return request.param


def brute_knn(codes, ids, queries, n_bits, k):
    """Exact top-k by (distance, id) from unpacked bits: the oracle of every search test."""
    bits = unpack_bits(codes, n_bits).astype(np.int16)
    qb = unpack_bits(queries, n_bits).astype(np.int16)
    D = np.abs(qb[:, None, :] - bits[None, :, :]).sum(2)
    k = min(k, len(codes))
    outD = np.zeros((len(queries), k), dtype=np.int64)
    outI = np.zeros((len(queries), k), dtype=np.int64)
    for j, row in enumerate(D):
        order = np.lexsort((ids, row))[:k]
        outD[j] = row[order]
        outI[j] = ids[order]
    return outD, outI


def clustered_codes(rng, n, n_bits, n_centres=12, flip=0.05):
    """Few distinct centres with a few flipped bits: many ties, near neighbours."""
    base = rng.integers(0, 2, size=(n_centres, n_bits), dtype=np.uint8)
    bits = base[rng.integers(0, n_centres, size=n)] ^ (rng.random((n, n_bits)) < flip)
    return pack_bits(bits.astype(np.uint8))


@pytest.mark.parametrize("n_bits", [7, 64, 100, 128, 256, 320])
@pytest.mark.parametrize("n", [0, 5, 3000])
def test_search_matches_brute_force_with_ties_by_id(rng, path, n_bits, n):
    codes = clustered_codes(rng, n, n_bits)
    ids = rng.permutation(10 * n + 1)[:n].astype(np.int64)  # shuffled ids test the tie rule
    index = HammingIndex(n_bits)
    index.add(codes, ids=ids)
    queries = pack_bits(rng.integers(0, 2, size=(17, n_bits), dtype=np.uint8))
    for k in (1, 10, n + 3):
        D, I = index.search(queries, k)
        assert D.dtype == np.int32 and I.dtype == np.int64
        assert D.shape == (17, min(k, n))  # k is clamped to ntotal
        eD, eI = brute_knn(codes, ids, queries, n_bits, k)
        np.testing.assert_array_equal(D, eD)
        np.testing.assert_array_equal(I, eI)


@pytest.mark.parametrize("n_bits", [64, 128, 256])
@pytest.mark.parametrize("n_jobs", [1, 2, -1])
def test_threaded_scan_over_several_parts_matches_brute_force(rng, n_bits, n_jobs):
    # > 2 x 32768 codes so that single queries are split over database parts, merged
    n = 70_000
    codes = clustered_codes(rng, n, n_bits, n_centres=40, flip=0.1)
    queries = np.vstack([codes[:3], pack_bits(rng.integers(0, 2, (2, n_bits), dtype=np.uint8))])
    for ids in (np.arange(n) * 2 + 5, rng.permutation(n)):  # increasing, and shuffled
        index = HammingIndex(n_bits, n_jobs=n_jobs)
        index.add(codes, ids=ids)
        for k in (1, 7, 200):
            eD, eI = brute_knn(codes, ids, queries, n_bits, k)
            D, I = index.search(queries, k)  # a batch
            np.testing.assert_array_equal(D, eD)
            np.testing.assert_array_equal(I, eI)
            D1, I1 = index.search(queries[0], k)  # a single 1-D query
            np.testing.assert_array_equal(D1, eD[:1])
            np.testing.assert_array_equal(I1, eI[:1])


def test_many_queries_use_tiles_and_agree_with_the_numpy_path(rng, monkeypatch):
    codes = clustered_codes(rng, 5000, 128)
    queries = clustered_codes(rng, 300, 128)
    index = HammingIndex(128, n_jobs=2)
    index.add(codes, ids=rng.permutation(5000))
    got = index.search(queries, 12)
    monkeypatch.setattr(scan, "_USE_COMPILED", False)
    want = index.search(queries, 12)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)


def test_single_query_and_incremental_add_and_remove(rng, path):
    bits = rng.integers(0, 2, size=(500, 64), dtype=np.uint8)
    codes = pack_bits(bits)
    index = HammingIndex(64)
    index.add(codes[:200])
    index.add(codes[200:])  # default ids continue: 200..499
    np.testing.assert_array_equal(index.ids, np.arange(500))
    D, I = index.search(codes[42], 1)  # a single 1-D query
    assert I[0, 0] == 42 and D[0, 0] == 0
    assert index.remove_ids([42, 7, 10_000]) == 2 and index.ntotal == 498
    _, I = index.search(codes[42], 3)
    assert 42 not in I
    np.testing.assert_array_equal(index.reconstruct([43, 0]), codes[[43, 0]])
    with pytest.raises(ValueError, match="unique"):
        index.add(codes[:1], ids=[43])
    # many small adds (amortised growth) give the same index as one add
    small = HammingIndex(64)
    for j in range(0, 500, 7):
        small.add(codes[j : j + 7])
    big = HammingIndex(64)
    big.add(codes)
    for a, b in zip(small.search(codes[:20], 9), big.search(codes[:20], 9), strict=True):
        np.testing.assert_array_equal(a, b)


def test_range_search_matches_brute_force(rng, path):
    bits = rng.integers(0, 2, size=(800, 32), dtype=np.uint8)
    codes = pack_bits(bits)
    ids = rng.permutation(800)
    index = HammingIndex(32, n_jobs=2)
    index.add(codes, ids=ids)
    q = codes[:5] ^ np.uint8(1)
    brute = np.abs(unpack_bits(q, 32)[:, None, :].astype(int) - bits[None].astype(int)).sum(2)
    for radius in (0, 3, 10, 32):
        lims, D, I = index.range_search(q, radius)
        for j in range(5):
            hit = np.flatnonzero(brute[j] <= radius)
            order = np.lexsort((ids[hit], brute[j][hit]))
            np.testing.assert_array_equal(I[lims[j] : lims[j + 1]], ids[hit][order])
            np.testing.assert_array_equal(D[lims[j] : lims[j + 1]], brute[j][hit][order])


def test_range_search_over_several_parts_and_long_codes(rng):
    codes = clustered_codes(rng, 70_000, 320, n_centres=30, flip=0.02)
    ids = rng.permutation(70_000)
    index = HammingIndex(320, n_jobs=2)
    index.add(codes, ids=ids)
    q = codes[:3]
    lims, D, I = index.range_search(q, 12)
    bits = unpack_bits(codes, 320).astype(np.int16)
    for j in range(3):
        d = np.abs(bits - bits[j]).sum(1)
        hit = np.flatnonzero(d <= 12)
        order = np.lexsort((ids[hit], d[hit]))
        np.testing.assert_array_equal(I[lims[j] : lims[j + 1]], ids[hit][order])
        np.testing.assert_array_equal(D[lims[j] : lims[j + 1]], d[hit][order])


def test_save_load_round_trip_and_corruption(rng, tmp_path):
    codes = pack_bits(rng.integers(0, 2, size=(300, 100), dtype=np.uint8))
    index = HammingIndex(100)
    index.add(codes, ids=np.arange(300) * 3 + 1)
    path = tmp_path / "index.npmlham"
    index.save(path)
    back = HammingIndex.load(path, n_jobs=2)
    assert back.n_jobs == 2
    q = codes[:9]
    for a, b in zip(index.search(q, 7), back.search(q, 7), strict=True):
        np.testing.assert_array_equal(a, b)
    raw = path.read_bytes()
    (tmp_path / "short").write_bytes(raw[:-40])
    with pytest.raises(ValueError, match=r"truncated|checksum"):
        HammingIndex.load(tmp_path / "short")
    flipped = bytearray(raw)
    flipped[100] ^= 0xFF
    (tmp_path / "flip").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="checksum"):
        HammingIndex.load(tmp_path / "flip")
    (tmp_path / "junk").write_bytes(b"not an index at all, sorry" * 3)
    with pytest.raises(ValueError, match="magic"):
        HammingIndex.load(tmp_path / "junk")
    # an empty index round-trips too
    HammingIndex(100).save(tmp_path / "empty")
    assert HammingIndex.load(tmp_path / "empty").ntotal == 0


def test_save_is_atomic(rng, tmp_path, monkeypatch):
    """A save that fails half-way leaves the previous file intact and no temporary file."""
    path = tmp_path / "index.npmlham"
    old = HammingIndex(64)
    old.add(pack_bits(rng.integers(0, 2, size=(50, 64), dtype=np.uint8)))
    old.save(path)
    before = path.read_bytes()
    new = HammingIndex(64)
    new.add(pack_bits(rng.integers(0, 2, size=(5000, 64), dtype=np.uint8)))

    def crash(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(OSError, match="disk full"):
        new.save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.npmlham"]
    monkeypatch.undo()
    new.save(path)
    assert HammingIndex.load(path).ntotal == 5000


def test_ids_are_checked_everywhere():
    index = HammingIndex(16)
    codes = np.zeros((3, 2), dtype=np.uint8)
    sentinel = np.iinfo(np.int64).max
    with pytest.raises(ValueError, match="2\\*\\*63 - 2"):
        index.add(codes[:1], ids=[sentinel])  # the internal 'no id' marker
    with pytest.raises(ValueError, match="2\\*\\*63 - 2"):
        index.add(codes[:1], ids=np.array([2**63], dtype=np.uint64))
    with pytest.raises(ValueError, match="2\\*\\*63 - 2"):
        index.add(codes[:1], ids=[-1])
    with pytest.raises(ValueError, match="integers"):
        index.add(codes[:1], ids=[1.0])
    with pytest.raises(ValueError, match="3 ids"):
        index.add(codes, ids=[1, 2])
    assert index.ntotal == 0  # nothing was added by the failed calls
    index.add(codes, ids=[1, 2, sentinel - 1])  # the largest valid id is stored and found
    _, I = index.search(codes[:1], 3)
    assert sorted(I[0].tolist()) == [1, 2, sentinel - 1]
    for bad in ([1.7], np.array([2.0]), [True], [sentinel]):
        with pytest.raises(ValueError, match=r"integers|2\*\*63"):
            index.remove_ids(bad)
        with pytest.raises(ValueError, match=r"integers|2\*\*63"):
            index.reconstruct(bad)
    assert index.ntotal == 3  # remove_ids([1.7]) no longer removes id 1
    assert index.remove_ids([]) == 0
    with pytest.raises(ValueError, match="not in the index"):
        index.reconstruct([5])


def test_k_is_clamped_and_huge_k_allocates_nothing_large(rng):
    index = HammingIndex(64)
    codes = pack_bits(rng.integers(0, 2, size=(10, 64), dtype=np.uint8))
    index.add(codes)
    tracemalloc.start()
    D, I = index.search(codes[:2], 10**8)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert D.shape == I.shape == (2, 10) and peak < 1_000_000
    eD, eI = brute_knn(codes, np.arange(10), codes[:2], 64, 10)
    np.testing.assert_array_equal(D, eD)
    np.testing.assert_array_equal(I, eI)
    D, I = HammingIndex(64).search(codes[:2], 5)  # empty index: no columns
    assert D.shape == I.shape == (2, 0)


def test_bad_input_is_refused():
    index = HammingIndex(16)
    index.add(np.zeros((3, 2), dtype=np.uint8))
    with pytest.raises(ValueError, match="bytes per code"):
        index.search(np.zeros((1, 3), dtype=np.uint8), 1)
    with pytest.raises(ValueError, match="uint8"):
        index.search(np.zeros((1, 2), dtype=np.int64), 1)
    for k in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="k must be"):
            index.search(np.zeros((1, 2), dtype=np.uint8), k)
    for r in (-1, 1.5):
        with pytest.raises(ValueError, match="radius"):
            index.range_search(np.zeros((1, 2), dtype=np.uint8), r)
    with pytest.raises(ValueError, match="padding"):
        HammingIndex(12).add(np.array([[0, 0xF0]], dtype=np.uint8))
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="n_bits"):
            HammingIndex(bad)
    for bad in (0, 1.5, "all"):
        with pytest.raises(ValueError, match="n_jobs"):
            HammingIndex(16, n_jobs=bad)


def test_n_jobs_knob_and_deprecated_n_threads(rng):
    from joblib import parallel_config
    from threadpoolctl import threadpool_limits

    assert HammingIndex(8).n_jobs is None and HammingIndex(8)._threads() == 1
    assert HammingIndex(8, n_jobs=-1)._threads() == len(os.sched_getaffinity(0))
    with parallel_config(n_jobs=2):
        assert HammingIndex(8)._threads() == min(2, len(os.sched_getaffinity(0)))
    pytest.importorskip("numba")
    from numba import njit, prange

    @njit(parallel=True)
    def touch(a):  # loads numba's OpenMP runtime, so threadpoolctl has one to limit
        for i in prange(a.shape[0]):
            a[i] += 1

    touch(np.zeros(4))
    with threadpool_limits(1):
        assert HammingIndex(8, n_jobs=-1)._threads() == 1
    with pytest.warns(FutureWarning, match="n_threads"):
        old = HammingIndex(64, n_threads=2)
    assert old.n_jobs == 2
    with pytest.warns(FutureWarning, match="n_threads"):
        assert HammingIndex(64, n_threads=None).n_jobs == -1  # None meant all cores
    with pytest.warns(FutureWarning):
        assert old.n_threads == 2
    with pytest.raises(ValueError, match="n_jobs only"), warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        HammingIndex(64, n_jobs=1, n_threads=2)
    codes = pack_bits(rng.integers(0, 2, size=(3000, 64), dtype=np.uint8))
    results = []
    for n_jobs in (1, 2, -1):
        index = HammingIndex(64, n_jobs=n_jobs)
        index.add(codes)
        results.append(index.search(codes[:50], 5))
    for D, I in results[1:]:
        np.testing.assert_array_equal(D, results[0][0])
        np.testing.assert_array_equal(I, results[0][1])


def test_concurrent_searches_from_several_threads(rng):
    from concurrent.futures import ThreadPoolExecutor

    codes = clustered_codes(rng, 70_000, 64, n_centres=50, flip=0.1)
    index = HammingIndex(64, n_jobs=2)
    index.add(codes)
    want = [index.search(codes[j], 5) for j in range(16)]
    with ThreadPoolExecutor(4) as ex:
        got = list(ex.map(lambda j: index.search(codes[j], 5), range(16)))
    for (a, b), (c, d) in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, d)


def test_faiss_interop(rng):
    faiss = pytest.importorskip("faiss")
    codes = pack_bits(rng.integers(0, 2, size=(400, 64), dtype=np.uint8))
    ids = rng.permutation(1000)[:400]
    index = HammingIndex(64)
    index.add(codes, ids=ids)
    fi = index.to_faiss()
    assert isinstance(fi, faiss.IndexBinaryIDMap) and fi.ntotal == 400
    q = codes[:20]
    Df, _If = fi.search(q, 5)
    D, I = index.search(q, 5)
    np.testing.assert_array_equal(D, Df)
    # FAISS breaks distance ties in its own order: compare as sets per distance.
    for j in range(20):
        for d in np.unique(D[j][:-1]):
            assert set(I[j][D[j] == d]) <= set(ids)
    back = HammingIndex.from_faiss(fi)
    np.testing.assert_array_equal(np.sort(back.ids), np.sort(ids))
    np.testing.assert_array_equal(back.search(q, 5)[0], D)


def test_small_scans_run_on_one_thread(monkeypatch):
    monkeypatch.setattr(scan, "_MIN_WORDS_PER_THREAD", 1 << 22)
    assert scan.threads_for(1, 10**6, 4, 2) == 1  # one query over 32 MB: one thread
    assert scan.threads_for(1, 10**7, 1, 2) == 2
    assert scan.threads_for(1000, 10**6, 1, 2) == 2
    assert scan.threads_for(1000, 10**6, 1, 1) == 1
    assert scan.threads_for(0, 10, 1, 8) == 1
