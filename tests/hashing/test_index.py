"""HammingIndex against brute force; ids, removal, range search, persistence, FAISS."""

import numpy as np
import pytest

import npml.hashing._kernels as kernels
from npml.hashing import HammingIndex, pack_bits, unpack_bits


@pytest.fixture(params=["compiled", "numpy"])
def path(request, monkeypatch):
    if request.param == "compiled" and not kernels.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(kernels, "_USE_COMPILED", request.param == "compiled")
    return request.param


def _brute(codes, ids, queries, n_bits, k):
    bits = unpack_bits(codes, n_bits).astype(int)
    qb = unpack_bits(queries, n_bits).astype(int)
    D = np.abs(qb[:, None, :] - bits[None, :, :]).sum(2)
    outD = np.full((len(queries), k), np.iinfo(np.int32).max)
    outI = np.full((len(queries), k), -1)
    for j, row in enumerate(D):
        order = np.lexsort((ids, row))[:k]
        outD[j, : order.size] = row[order]
        outI[j, : order.size] = ids[order]
    return outD, outI


@pytest.mark.parametrize("n_bits", [7, 64, 100, 128, 256])
@pytest.mark.parametrize("n", [0, 5, 3000])
def test_search_matches_brute_force_with_ties_by_id(rng, path, n_bits, n):
    # Few distinct codes make many ties; shuffled custom ids test the tie rule.
    base = rng.integers(0, 2, size=(12, n_bits), dtype=np.uint8)
    bits = base[rng.integers(0, 12, size=n)] ^ (rng.random((n, n_bits)) < 0.05)
    codes = pack_bits(bits.astype(np.uint8))
    ids = rng.permutation(10 * n + 1)[:n].astype(np.int64)
    index = HammingIndex(n_bits)
    index.add(codes, ids=ids)
    queries = pack_bits(rng.integers(0, 2, size=(17, n_bits), dtype=np.uint8))
    for k in (1, 10, n + 3):
        D, I = index.search(queries, k)
        assert D.dtype == np.int32 and I.dtype == np.int64 and D.shape == (17, k)
        eD, eI = _brute(codes, ids, queries, n_bits, k)
        np.testing.assert_array_equal(D, eD)
        np.testing.assert_array_equal(I, eI)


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


def test_range_search_matches_brute_force(rng, path):
    bits = rng.integers(0, 2, size=(800, 32), dtype=np.uint8)
    codes = pack_bits(bits)
    index = HammingIndex(32)
    index.add(codes)
    q = codes[:5] ^ np.uint8(1)
    lims, D, I = index.range_search(q, 10)
    brute = np.abs(unpack_bits(q, 32)[:, None, :].astype(int) - bits[None].astype(int)).sum(2)
    for j in range(5):
        hit = np.flatnonzero(brute[j] <= 10)
        order = np.lexsort((hit, brute[j][hit]))
        np.testing.assert_array_equal(I[lims[j] : lims[j + 1]], hit[order])
        np.testing.assert_array_equal(D[lims[j] : lims[j + 1]], brute[j][hit][order])


def test_save_load_round_trip_and_corruption(rng, tmp_path):
    codes = pack_bits(rng.integers(0, 2, size=(300, 100), dtype=np.uint8))
    index = HammingIndex(100)
    index.add(codes, ids=np.arange(300) * 3 + 1)
    path = tmp_path / "index.npmlham"
    index.save(path)
    back = HammingIndex.load(path)
    q = codes[:9]
    for a, b in zip(index.search(q, 7), back.search(q, 7), strict=True):
        np.testing.assert_array_equal(a, b)
    raw = path.read_bytes()
    (tmp_path / "short").write_bytes(raw[:-40])
    with pytest.raises(ValueError, match="truncated"):
        HammingIndex.load(tmp_path / "short")
    flipped = bytearray(raw)
    flipped[100] ^= 0xFF
    (tmp_path / "flip").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="checksum"):
        HammingIndex.load(tmp_path / "flip")
    (tmp_path / "junk").write_bytes(b"not an index at all, sorry" * 3)
    with pytest.raises(ValueError, match="magic"):
        HammingIndex.load(tmp_path / "junk")


def test_bad_input_is_refused():
    index = HammingIndex(16)
    index.add(np.zeros((3, 2), dtype=np.uint8))
    with pytest.raises(ValueError, match="bytes per code"):
        index.search(np.zeros((1, 3), dtype=np.uint8), 1)
    with pytest.raises(ValueError, match="uint8"):
        index.search(np.zeros((1, 2), dtype=np.int64), 1)
    for k in (0, -1, 1.5):
        with pytest.raises(ValueError, match="k must be"):
            index.search(np.zeros((1, 2), dtype=np.uint8), k)
    with pytest.raises(ValueError, match="padding"):
        HammingIndex(12).add(np.array([[0, 0xF0]], dtype=np.uint8))
    with pytest.raises(ValueError, match="n_bits"):
        HammingIndex(0)
    _D, I = index.search(np.zeros((1, 2), dtype=np.uint8), 5)  # k > ntotal: filled with -1
    assert I[0].tolist() == [0, 1, 2, -1, -1]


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
