"""``HammingIndex``: exact k-NN and range search over binary codes, with ids and a file format.

Bit order (the same end to end, and the same as FAISS binary indexes): bit j of a code is
bit ``j % 8`` (least significant first) of byte ``j // 8``, i.e. ``np.packbits(bits,
axis=1, bitorder="little")``.  Internally codes are zero-padded to whole 64-bit words.

The scan itself (blocking, vector popcount, threads) is in :mod:`npml.hashing._scan`; this
module holds the index contract shared with :class:`npml.hashing.HammingMultiIndex`:
validation of codes, ids, ``k`` and ``n_jobs``, and the atomic, checksummed file format.
"""

from __future__ import annotations

import hashlib
import os
import struct
import tempfile
import warnings
from numbers import Integral
from pathlib import Path

import numpy as np

from ..utils import effective_n_jobs
from . import _scan

__all__ = ["HammingIndex", "pack_bits", "unpack_bits"]

_MAGIC = b"NPMLHAM1"
_HEADER = struct.Struct("<8sIIQ")  # magic, version, n_bits, n_codes
_VERSION = 1
#: Largest id an index accepts: 2**63 - 1 is the internal "no id" sentinel.
MAX_ID = int(_scan.NO_ID) - 1
_DEPRECATED = "deprecated"


def pack_bits(bits: np.ndarray) -> np.ndarray:
    """Pack 0/1 bits of shape (n, n_bits) into codes of shape (n, ceil(n_bits / 8)), uint8."""
    return np.packbits(np.asarray(bits, dtype=np.uint8), axis=1, bitorder="little")


def unpack_bits(codes: np.ndarray, n_bits: int) -> np.ndarray:
    """Inverse of :func:`pack_bits`: codes (n, ceil(n_bits / 8)) -> bits (n, n_bits)."""
    return np.unpackbits(np.asarray(codes, dtype=np.uint8), axis=1, count=n_bits, bitorder="little")


def jobs_from_deprecated(n_jobs, n_threads, owner: str, stacklevel: int = 3):
    """``n_jobs``, taking the deprecated alias ``n_threads`` into account (FutureWarning).

    ``n_threads=None`` meant "all cores", so it maps to ``n_jobs=-1``.
    """
    if isinstance(n_threads, str) and n_threads == _DEPRECATED:
        return n_jobs
    warnings.warn(
        f"{owner}(n_threads=...) is deprecated and will be removed in a future release; use "
        "n_jobs (scikit-learn's meaning: None = 1 thread unless in a joblib context, -1 = all "
        "cores).",
        FutureWarning,
        stacklevel=stacklevel,
    )
    if n_jobs is not None:
        raise ValueError(f"{owner}: pass n_jobs only (n_threads is its deprecated alias).")
    return -1 if n_threads is None else n_threads


def check_n_jobs(n_jobs) -> int | None:
    """Validate ``n_jobs`` once (the messages of :func:`npml.utils.effective_n_jobs`)."""
    effective_n_jobs(n_jobs)
    return None if n_jobs is None else int(n_jobs)


def check_ids(ids, what: str = "ids", n: int | None = None) -> np.ndarray:
    """Ids as a 1-D int64 array: integers in [0, 2**63 - 2] (floats and bools refused)."""
    a = np.asarray(ids)
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise ValueError(f"{what} must be a 1-D sequence of integers; got shape {a.shape}.")
    if a.size == 0:
        a = a.astype(np.int64)
    if a.dtype == object:  # Python ints beyond int64, or mixed types
        if not all(isinstance(v, Integral) and not isinstance(v, bool) for v in a):
            raise ValueError(f"{what} must be integers; got {a[:5].tolist()!r}...")
        if any(v < 0 or v > MAX_ID for v in a):
            raise ValueError(f"{what} must lie in [0, 2**63 - 2] (2**63 - 1 is reserved).")
        a = a.astype(np.int64)
    if not np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
        hint = " (float ids would be truncated silently)" if a.dtype.kind == "f" else ""
        raise ValueError(f"{what} must be integers (int64); got dtype {a.dtype}{hint}.")
    if a.size:
        bad = (a > MAX_ID) if a.dtype.kind == "u" else (a < 0) | (a > MAX_ID)
        if bad.any():
            raise ValueError(
                f"{what} must lie in [0, 2**63 - 2]; got {a[bad][0]} (-1 marks a missing "
                "neighbour in results, 2**63 - 1 is the internal 'no id' marker)."
            )
    a = a.astype(np.int64, copy=False)
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{what} must hold {n} ids, one per row of codes; got {a.shape[0]}.")
    return a


def allocate_ids(ids, n: int, next_id: int, existing: np.ndarray) -> tuple[np.ndarray, bool]:
    """Ids for ``n`` new codes: checked ``ids``, or the default continuing from ``next_id``.

    Returns the int64 ids and whether they all come after every id given so far (strictly
    increasing from ``next_id``: the index then stays sorted by id).  Refuses ids that
    repeat or are already in ``existing``.
    """
    if ids is None:
        if next_id + n - 1 > MAX_ID:
            raise ValueError("default ids would pass 2**63 - 2; pass ids explicitly.")
        new_ids = np.arange(next_id, next_id + n, dtype=np.int64)
    else:
        new_ids = check_ids(ids, "ids", n)
    if n == 0:
        return new_ids, True
    later = bool(new_ids[0] >= next_id and np.all(np.diff(new_ids) > 0))
    if not later and (np.unique(new_ids).shape[0] != n or np.isin(new_ids, existing).any()):
        raise ValueError("ids must be unique within the index.")
    return new_ids, later


def check_k(k, ntotal: int) -> int:
    """``k`` validated and clamped to ``ntotal`` (the result has min(k, ntotal) columns)."""
    if isinstance(k, bool | np.bool_) or not isinstance(k, Integral | np.integer) or k <= 0:
        raise ValueError(f"k must be a positive integer; got {k!r}.")
    return min(int(k), ntotal)


def check_radius(radius) -> int:
    if (
        isinstance(radius, bool | np.bool_)
        or not isinstance(radius, Integral | np.integer)
        or radius < 0
    ):
        raise ValueError(f"radius must be a non-negative integer; got {radius!r}.")
    return int(radius)


def codes_to_words(codes, n_bits: int, what: str) -> np.ndarray:
    """Packed uint8 codes (m, ceil(n_bits / 8)) -> zero-padded words (m, n_words) uint64."""
    n_bytes = (n_bits + 7) // 8
    n_words = (n_bits + 63) // 64
    a = np.asarray(codes)
    if a.ndim == 1 and what == "queries":
        a = a[None, :]
    if a.ndim != 2:
        raise ValueError(f"{what} must be a 2-D array of packed codes; got shape {a.shape}.")
    if a.dtype != np.uint8:
        raise ValueError(
            f"{what} must be packed uint8 codes (use encoder.encode or pack_bits); got "
            f"dtype {a.dtype}."
        )
    if a.shape[1] != n_bytes:
        raise ValueError(
            f"{what} have {a.shape[1]} bytes per code but the index holds {n_bits}-bit "
            f"codes ({n_bytes} bytes)."
        )
    spare = n_bytes * 8 - n_bits
    if spare and a.shape[0] and np.any(a[:, -1] >> (8 - spare)):
        raise ValueError(f"{what} have bits set beyond bit {n_bits}; the padding must be zero.")
    if n_bytes == n_words * 8 and a.flags.c_contiguous:
        return a.view("<u8").astype(np.uint64, copy=False)
    padded = np.zeros((a.shape[0], n_words * 8), dtype=np.uint8)
    padded[:, :n_bytes] = a
    return padded.view("<u8").astype(np.uint64, copy=False)


def words_to_codes(words: np.ndarray, n_bits: int) -> np.ndarray:
    """Inverse of :func:`codes_to_words` for row-major words (m, n_words)."""
    n_bytes = (n_bits + 7) // 8
    return np.ascontiguousarray(words).astype("<u8").view(np.uint8)[:, :n_bytes].copy()


def atomic_write(path, chunks) -> None:
    """Write byte chunks to ``path`` through a temporary file in the same folder + rename.

    A crash or a full disk leaves either the old file or none, never half a file; the
    SHA-256 of the chunks is appended.
    """
    path = Path(path)
    digest = hashlib.sha256()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in chunks:
                if isinstance(chunk, np.ndarray):
                    chunk = np.ascontiguousarray(chunk).reshape(-1).view(np.uint8)
                view = memoryview(chunk)
                digest.update(view)
                f.write(view)
            f.write(digest.digest())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def read_checked(path, magic: bytes, header: struct.Struct, kind: str) -> bytes:
    """The bytes of an npml index file, after checking magic, size floor and checksum."""
    raw = Path(path).read_bytes()
    if len(raw) < header.size + 32 or raw[:8] != magic:
        raise ValueError(f"{path} is not an npml {kind} file (bad magic or too short).")
    if hashlib.sha256(memoryview(raw)[:-32]).digest() != raw[-32:]:
        raise ValueError(f"{path} is corrupt or truncated: checksum mismatch.")
    return raw


class BinaryIndexBase:
    """What the Hamming indexes share: code width, ``n_jobs`` and argument checks."""

    def __init__(self, n_bits: int, *, n_jobs: int | None = None, n_threads=_DEPRECATED):
        if isinstance(n_bits, bool) or not isinstance(n_bits, Integral) or n_bits <= 0:
            raise ValueError(f"n_bits must be a positive integer; got {n_bits!r}.")
        self.n_bits = int(n_bits)
        self.n_jobs = check_n_jobs(jobs_from_deprecated(n_jobs, n_threads, type(self).__name__))
        self.n_bytes = (self.n_bits + 7) // 8
        self.n_words = (self.n_bits + 63) // 64

    @property
    def n_threads(self):
        """Deprecated alias of ``n_jobs``."""
        warnings.warn("n_threads is deprecated; use n_jobs.", FutureWarning, stacklevel=2)
        return self.n_jobs

    @n_threads.setter
    def n_threads(self, value):
        self.n_jobs = check_n_jobs(
            jobs_from_deprecated(None, value, type(self).__name__, stacklevel=3)
        )

    def _threads(self) -> int:
        return _scan.resolve_n_jobs(self.n_jobs)

    def _words(self, codes, what: str) -> np.ndarray:
        return codes_to_words(codes, self.n_bits, what)

    def __len__(self) -> int:
        return self.ntotal

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_bits={self.n_bits}, ntotal={self.ntotal})"


class HammingIndex(BinaryIndexBase):
    """Exact nearest-neighbour search in Hamming space over packed binary codes.

    A flat (exhaustive) index, the counterpart of FAISS's ``IndexBinaryFlat`` inside an
    ``IndexBinaryIDMap``: every query is compared with every stored code, by a compiled,
    vectorised, multi-threaded scan (see :mod:`npml.hashing._scan`).

    Parameters
    ----------
    n_bits : int
        Code length; codes are arrays of ``ceil(n_bits / 8)`` bytes (see the module
        docstring for the bit order).
    n_jobs : int or None, default=None
        Threads of a search, with scikit-learn's meaning: ``None`` is 1 unless inside
        ``joblib.parallel_config(n_jobs=...)``, ``-1`` is every core; an active
        ``threadpoolctl.threadpool_limits`` on OpenMP caps it.
    n_threads : int or None
        Deprecated alias of ``n_jobs`` (``n_threads=None`` meant all cores).

    Attributes
    ----------
    ntotal : int
        Number of stored codes.
    ids : ndarray of shape (ntotal,), int64
        The stored ids in storage order.

    See Also
    --------
    HammingMultiIndex : the same contract and results, sub-linear on codes whose
        neighbours are near (multi-index hashing).

    Examples
    --------
    >>> import numpy as np
    >>> from npml.hashing import HammingIndex
    >>> codes = np.array([[0b0000], [0b0011], [0b0111]], dtype=np.uint8)
    >>> index = HammingIndex(4)
    >>> index.add(codes, ids=[10, 20, 30])
    >>> D, I = index.search(np.array([[0b0001]], dtype=np.uint8), k=2)
    >>> D.tolist(), I.tolist()
    ([[1, 1]], [[10, 20]])
    """

    def __init__(self, n_bits: int, *, n_jobs: int | None = None, n_threads=_DEPRECATED):
        super().__init__(n_bits, n_jobs=n_jobs, n_threads=n_threads)
        # word-major storage (n_words, capacity): word w of every code is one contiguous
        # row, so the scan is a stride-1 vector loop; spare capacity makes add amortised O(1)
        self._db = np.zeros((self.n_words, 0), dtype=np.uint64)
        self._id_buf = np.zeros(0, dtype=np.int64)
        self._n = 0
        self._next_id = 0
        self._increasing = True  # ids strictly increase along storage (the default ids)

    # ------------------------------------------------------------------ helpers
    @property
    def ntotal(self) -> int:
        return self._n

    @property
    def ids(self) -> np.ndarray:
        """The stored ids, in storage order (a copy)."""
        return self._id_buf[: self._n].copy()

    def _reserve(self, n: int) -> None:
        if n <= self._db.shape[1]:
            return
        cap = max(n, int(self._db.shape[1] * 1.5) + 1024)
        db = np.zeros((self.n_words, cap), dtype=np.uint64)
        db[:, : self._n] = self._db[:, : self._n]
        ids = np.zeros(cap, dtype=np.int64)
        ids[: self._n] = self._id_buf[: self._n]
        self._db, self._id_buf = db, ids

    # ------------------------------------------------------------------ building
    def add(self, codes, ids=None) -> None:
        """Add codes (n, n_bytes) uint8, with int64 ids (default: continuing 0, 1, 2, ...).

        Adding is incremental (amortised O(n) for n new codes, no rebuild).  Ids must be
        unique across the index and lie in [0, 2**63 - 2]; nothing is added if any check
        fails.
        """
        words = self._words(codes, "codes")
        n = words.shape[0]
        new_ids, later = allocate_ids(ids, n, self._next_id, self._id_buf[: self._n])
        if n == 0:
            return
        self._reserve(self._n + n)
        self._db[:, self._n : self._n + n] = words.T
        self._id_buf[self._n : self._n + n] = new_ids
        self._n += n
        self._increasing = self._increasing and later
        self._next_id = max(self._next_id, int(new_ids.max()) + 1)

    def remove_ids(self, ids) -> int:
        """Remove the codes with these ids (unknown ids are ignored); returns how many."""
        ids = check_ids(ids, "ids")
        keep = ~np.isin(self._id_buf[: self._n], ids)
        removed = int(self._n - keep.sum())
        if removed:
            self._db = np.ascontiguousarray(self._db[:, : self._n][:, keep])
            self._id_buf = np.ascontiguousarray(self._id_buf[: self._n][keep])
            self._n = int(self._id_buf.shape[0])
        return removed

    def reset(self) -> None:
        """Remove every code."""
        self._db = np.zeros((self.n_words, 0), dtype=np.uint64)
        self._id_buf = np.zeros(0, dtype=np.int64)
        self._n = 0
        self._increasing = True

    def reconstruct(self, ids) -> np.ndarray:
        """The stored codes (len(ids), n_bytes) of the given ids (ValueError if missing)."""
        ids = check_ids(ids, "ids")
        stored = self._id_buf[: self._n]
        order = np.argsort(stored, kind="stable")
        pos = np.searchsorted(stored[order], ids)
        if ids.size and (
            self._n == 0
            or np.any(pos >= self._n)
            or np.any(stored[order][np.minimum(pos, self._n - 1)] != ids)
        ):
            raise ValueError("some ids are not in the index.")
        rows = order[pos]
        return words_to_codes(self._db[:, rows].T, self.n_bits)

    # ------------------------------------------------------------------ search
    def search(self, queries, k: int):
        """The k nearest stored codes of each query.

        Parameters
        ----------
        queries : ndarray of shape (n_queries, n_bytes) or (n_bytes,), uint8
        k : int
            Number of neighbours (> 0).  Clamped to ``ntotal``: the result never has more
            columns than there are codes (so a huge ``k`` allocates nothing large).

        Returns
        -------
        D : ndarray of shape (n_queries, min(k, ntotal)), int32
            Hamming distances, ascending; ties are broken by the smaller id.
        I : ndarray of shape (n_queries, min(k, ntotal)), int64
            Ids of the neighbours.
        """
        q = self._words(queries, "queries")
        return self._search(q, check_k(k, self._n), self._threads())

    def _search(self, q: np.ndarray, k: int, n_threads: int):
        return _scan.topk_search(
            self._db, self._id_buf, self._n, q, k, n_threads, ids_increasing=self._increasing
        )

    def range_search(self, queries, radius: int):
        """All stored codes within Hamming distance ``radius`` (inclusive) of each query.

        Returns
        -------
        lims : ndarray of shape (n_queries + 1,), int64
        D : ndarray, int32
        I : ndarray, int64
            Query j's results are ``D[lims[j]:lims[j + 1]]`` and ``I[...]``, sorted by
            (distance, id), as FAISS's ``range_search`` layout.
        """
        radius = check_radius(radius)
        q = self._words(queries, "queries")
        return _scan.range_search(
            self._db, self._id_buf, self._n, q, radius, self._threads(), self.n_bits
        )

    # ------------------------------------------------------------------ persistence
    def save(self, path) -> None:
        """Write the index to ``path`` (a documented binary format, no pickle).

        Layout: header ``<8sIIQ`` (magic ``NPMLHAM1``, format version, n_bits, n_codes);
        the codes as ``n_codes * n_words`` little-endian uint64 (code-major); the ids as
        ``n_codes`` little-endian int64; then the SHA-256 of everything before it (32
        bytes).  The file is written to a temporary name and renamed, so an interrupted
        save never leaves half a file.
        """
        atomic_write(
            path,
            [
                _HEADER.pack(_MAGIC, _VERSION, self.n_bits, self._n),
                np.ascontiguousarray(self._db[:, : self._n].T).astype("<u8"),
                self._id_buf[: self._n].astype("<i8"),
            ],
        )

    @classmethod
    def load(cls, path, *, n_jobs: int | None = None, n_threads=_DEPRECATED) -> HammingIndex:
        """Read an index written by :meth:`save`; refuses a corrupt or truncated file."""
        raw = read_checked(path, _MAGIC, _HEADER, "HammingIndex")
        _magic, version, n_bits, n = _HEADER.unpack_from(raw)
        if version != _VERSION:
            raise ValueError(f"{path}: unsupported HammingIndex format version {version}.")
        if n_bits <= 0:
            raise ValueError(f"{path} is corrupt: n_bits = {n_bits}.")
        n_words = (n_bits + 63) // 64
        expected = _HEADER.size + n * n_words * 8 + n * 8 + 32
        if len(raw) != expected:
            raise ValueError(
                f"{path} is truncated or corrupt: {len(raw)} bytes, expected {expected} for "
                f"{n} codes of {n_bits} bits."
            )
        index = cls(
            int(n_bits), n_jobs=jobs_from_deprecated(n_jobs, n_threads, "HammingIndex.load")
        )
        off = _HEADER.size
        words = np.frombuffer(raw, dtype="<u8", count=n * n_words, offset=off)
        ids = np.frombuffer(raw, dtype="<i8", count=n, offset=off + n * n_words * 8)
        index._db = np.ascontiguousarray(words.reshape(n, n_words).T.astype(np.uint64))
        index._id_buf = ids.astype(np.int64)
        if n and (ids.min() < 0 or ids.max() > MAX_ID or np.unique(ids).size != n):
            raise ValueError(f"{path} is corrupt: invalid or repeated ids.")
        index._n = int(n)
        index._next_id = int(ids.max()) + 1 if n else 0
        index._increasing = bool(np.all(np.diff(ids) > 0))
        return index

    # ------------------------------------------------------------------ FAISS interop
    def to_faiss(self):
        """A ``faiss.IndexBinaryIDMap(IndexBinaryFlat)`` holding the same codes and ids."""
        import faiss

        index = faiss.IndexBinaryIDMap(faiss.IndexBinaryFlat(self.n_bytes * 8))
        codes = words_to_codes(self._db[:, : self._n].T, self.n_bits)
        index.add_with_ids(codes, self._id_buf[: self._n].copy())
        return index

    @classmethod
    def from_faiss(cls, index, n_bits: int | None = None, *, n_jobs=None) -> HammingIndex:
        """Copy the codes (and ids, for an ``IndexBinaryIDMap``) of a FAISS binary index."""
        import faiss

        ids = None
        inner = index
        if isinstance(index, faiss.IndexBinaryIDMap):
            ids = faiss.vector_to_array(index.id_map).astype(np.int64)
            inner = faiss.downcast_IndexBinary(index.index)
        if not isinstance(inner, faiss.IndexBinaryFlat):
            raise ValueError(
                "only IndexBinaryFlat (optionally in an IndexBinaryIDMap) is supported."
            )
        codes = faiss.vector_to_array(inner.xb).reshape(inner.ntotal, inner.code_size)
        out = cls(n_bits or inner.d, n_jobs=n_jobs)
        out.add(codes[:, : out.n_bytes], ids=ids)
        return out
