"""``HammingIndex``: exact k-NN and range search over binary codes, with ids and a file format.

Bit order (the same end to end, and the same as FAISS binary indexes): bit j of a code is
bit ``j % 8`` (least significant first) of byte ``j // 8``, i.e. ``np.packbits(bits,
axis=1, bitorder="little")``.  Internally codes are zero-padded to whole 64-bit words.
"""

from __future__ import annotations

import hashlib
import os
import struct
from pathlib import Path

import numpy as np

from . import _kernels

__all__ = ["HammingIndex", "pack_bits", "unpack_bits"]

_MAGIC = b"NPMLHAM1"
_HEADER = struct.Struct("<8sIIQ")  # magic, version, n_bits, n_codes
_VERSION = 1


def pack_bits(bits: np.ndarray) -> np.ndarray:
    """Pack 0/1 bits of shape (n, n_bits) into codes of shape (n, ceil(n_bits / 8)), uint8."""
    return np.packbits(np.asarray(bits, dtype=np.uint8), axis=1, bitorder="little")


def unpack_bits(codes: np.ndarray, n_bits: int) -> np.ndarray:
    """Inverse of :func:`pack_bits`: codes (n, ceil(n_bits / 8)) -> bits (n, n_bits)."""
    return np.unpackbits(np.asarray(codes, dtype=np.uint8), axis=1, count=n_bits, bitorder="little")


class HammingIndex:
    """Exact nearest-neighbour search in Hamming space over packed binary codes.

    Parameters
    ----------
    n_bits : int
        Code length; codes are arrays of ``ceil(n_bits / 8)`` bytes (see the module
        docstring for the bit order).
    n_threads : int or None, default=None
        Cores to use (``None``: all available).

    Attributes
    ----------
    ntotal : int
        Number of stored codes.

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

    def __init__(self, n_bits: int, *, n_threads: int | None = None):
        if not isinstance(n_bits, int | np.integer) or n_bits <= 0:
            raise ValueError(f"n_bits must be a positive integer; got {n_bits!r}.")
        self.n_bits = int(n_bits)
        self.n_threads = n_threads
        self.n_bytes = (self.n_bits + 7) // 8
        self.n_words = (self.n_bits + 63) // 64
        # word-major storage (n_words, n): contiguous words vectorise the popcount loop
        self._codes = np.zeros((self.n_words, 0), dtype=np.uint64)
        self._ids = np.zeros(0, dtype=np.int64)
        self._next_id = 0

    # ------------------------------------------------------------------ helpers
    @property
    def ntotal(self) -> int:
        return int(self._ids.shape[0])

    def __len__(self) -> int:
        return self.ntotal

    def __repr__(self) -> str:
        return f"HammingIndex(n_bits={self.n_bits}, ntotal={self.ntotal})"

    def _threads(self) -> int:
        if self.n_threads:
            return int(self.n_threads)
        try:
            return len(os.sched_getaffinity(0))
        except AttributeError:  # pragma: no cover - not Linux
            return os.cpu_count() or 1

    def _words(self, codes, what: str) -> np.ndarray:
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
        if a.shape[1] != self.n_bytes:
            raise ValueError(
                f"{what} have {a.shape[1]} bytes per code but the index holds {self.n_bits}-bit "
                f"codes ({self.n_bytes} bytes)."
            )
        spare = self.n_bytes * 8 - self.n_bits
        if spare and np.any(a[:, -1] >> (8 - spare)):
            raise ValueError(
                f"{what} have bits set beyond bit {self.n_bits}; the padding must be zero."
            )
        padded = np.zeros((a.shape[0], self.n_words * 8), dtype=np.uint8)
        padded[:, : self.n_bytes] = a
        return padded.view("<u8").astype(np.uint64, copy=False)

    # ------------------------------------------------------------------ building
    def add(self, codes, ids=None) -> None:
        """Add codes (n, n_bytes) uint8, with int64 ids (default: 0, 1, 2, ... continuing).

        Adding is incremental (no rebuild).  Ids must be unique across the index.
        """
        words = self._words(codes, "codes")
        n = words.shape[0]
        if ids is None:
            new_ids = np.arange(self._next_id, self._next_id + n, dtype=np.int64)
        else:
            new_ids = np.asarray(ids)
            if new_ids.shape != (n,) or not np.issubdtype(new_ids.dtype, np.integer):
                raise ValueError(f"ids must be {n} integers; got shape {new_ids.shape}.")
            new_ids = new_ids.astype(np.int64)
            if np.any(new_ids < 0):
                raise ValueError("ids must be non-negative (-1 marks a missing neighbour).")
        if np.unique(new_ids).shape[0] != n or np.isin(new_ids, self._ids).any():
            raise ValueError("ids must be unique within the index.")
        self._codes = np.ascontiguousarray(np.concatenate([self._codes, words.T], axis=1))
        self._ids = np.concatenate([self._ids, new_ids])
        if n:
            self._next_id = max(self._next_id, int(new_ids.max()) + 1)

    def remove_ids(self, ids) -> int:
        """Remove the codes with these ids; returns how many were removed."""
        keep = ~np.isin(self._ids, np.asarray(ids, dtype=np.int64))
        removed = int((~keep).sum())
        if removed:
            self._codes = np.ascontiguousarray(self._codes[:, keep])
            self._ids = np.ascontiguousarray(self._ids[keep])
        return removed

    def reset(self) -> None:
        """Remove every code."""
        self._codes = self._codes[:, :0]
        self._ids = self._ids[:0]

    def reconstruct(self, ids) -> np.ndarray:
        """The stored codes (n, n_bytes) of the given ids."""
        ids = np.asarray(ids, dtype=np.int64)
        order = np.argsort(self._ids)
        pos = np.searchsorted(self._ids[order], ids)
        if np.any(pos >= self.ntotal) or np.any(
            self._ids[order][np.minimum(pos, self.ntotal - 1)] != ids
        ):
            raise ValueError("some ids are not in the index.")
        words = self._codes[:, order[pos]].T
        return np.ascontiguousarray(words).view(np.uint8)[:, : self.n_bytes].copy()

    @property
    def ids(self) -> np.ndarray:
        """The stored ids, in storage order (a copy)."""
        return self._ids.copy()

    # ------------------------------------------------------------------ search
    def search(self, queries, k: int):
        """The k nearest stored codes of each query.

        Parameters
        ----------
        queries : ndarray of shape (n_queries, n_bytes) or (n_bytes,), uint8
        k : int
            Number of neighbours (> 0).  Larger than ``ntotal``: the rest is filled with
            id -1 and distance ``2**31 - 1``.

        Returns
        -------
        D : ndarray of shape (n_queries, k), int32
            Hamming distances, ascending; ties are broken by the smaller id.
        I : ndarray of shape (n_queries, k), int64
            Ids of the neighbours (-1 where missing).
        """
        if not isinstance(k, int | np.integer) or k <= 0:
            raise ValueError(f"k must be a positive integer; got {k!r}.")
        q = self._words(queries, "queries")
        return _kernels.topk_search(self._codes, self._ids, q, int(k), self._threads())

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
        if not isinstance(radius, int | np.integer) or radius < 0:
            raise ValueError(f"radius must be a non-negative integer; got {radius!r}.")
        q = self._words(queries, "queries")
        return _kernels.range_search(self._codes, self._ids, q, int(radius))

    # ------------------------------------------------------------------ persistence
    def save(self, path) -> None:
        """Write the index to ``path`` (a documented binary format, no pickle).

        Layout: header ``<8sIIQ`` (magic ``NPMLHAM1``, format version, n_bits, n_codes);
        the codes as ``n_codes * n_words`` little-endian uint64; the ids as ``n_codes``
        little-endian int64; then the SHA-256 of everything before it (32 bytes).
        """
        body = (
            _HEADER.pack(_MAGIC, _VERSION, self.n_bits, self.ntotal)
            + np.ascontiguousarray(self._codes.T).astype("<u8").tobytes()
            + self._ids.astype("<i8").tobytes()
        )
        Path(path).write_bytes(body + hashlib.sha256(body).digest())

    @classmethod
    def load(cls, path, *, n_threads: int | None = None) -> HammingIndex:
        """Read an index written by :meth:`save`; refuses a corrupt or truncated file."""
        raw = Path(path).read_bytes()
        if len(raw) < _HEADER.size + 32 or raw[:8] != _MAGIC:
            raise ValueError(f"{path} is not an npml HammingIndex file (bad magic or too short).")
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
        body, digest = raw[:-32], raw[-32:]
        if hashlib.sha256(body).digest() != digest:
            raise ValueError(f"{path} is corrupt: checksum mismatch.")
        index = cls(int(n_bits), n_threads=n_threads)
        off = _HEADER.size
        index._codes = np.ascontiguousarray(
            np.frombuffer(raw, dtype="<u8", count=n * n_words, offset=off)
            .reshape(n, n_words)
            .T.astype(np.uint64)
        )
        off += n * n_words * 8
        index._ids = np.frombuffer(raw, dtype="<i8", count=n, offset=off).astype(np.int64)
        index._next_id = int(index._ids.max()) + 1 if n else 0
        return index

    # ------------------------------------------------------------------ FAISS interop
    def to_faiss(self):
        """A ``faiss.IndexBinaryIDMap(IndexBinaryFlat)`` holding the same codes and ids."""
        import faiss

        index = faiss.IndexBinaryIDMap(faiss.IndexBinaryFlat(self.n_bytes * 8))
        codes = np.ascontiguousarray(self._codes.T).view(np.uint8)[:, : self.n_bytes]
        index.add_with_ids(np.ascontiguousarray(codes), self._ids)
        return index

    @classmethod
    def from_faiss(cls, index, n_bits: int | None = None) -> HammingIndex:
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
        out = cls(n_bits or inner.d)
        out.add(codes[:, : out.n_bytes], ids=ids)
        return out
