"""Binary hashing and fast Hamming-space search (report §5).

Encoders (scikit-learn transformers): ``RandomHyperplaneLSH``, ``KernelLSH`` (with the
pre-image variant of §5.1), ``SpectralHashing``, ``LinearSpectralHashing`` (Algorithm 1),
``PCAHashing`` and ``ITQ``.  Search: ``HammingIndex`` (exact flat scan, compiled, ids,
save/load), ``HammingMultiIndex`` (the same contract and results by multi-index hashing,
sub-linear where neighbours are near) and ``HashingNearestNeighbors`` (encoder + index +
exact re-ranking).  Dask arrays are accepted
by ``fit``/``transform``/``encode`` of the linear encoders, and ``sharded_search`` searches
codes sharded over a dask cluster.
"""

from ._base import BaseBinaryEncoder, pack_bits, unpack_bits
from ._dask import sharded_search
from ._index import HammingIndex
from ._lsh import KernelLSH, RandomHyperplaneLSH
from ._multi_index import HammingMultiIndex
from ._neighbors import HashingNearestNeighbors
from ._spectral import ITQ, LinearSpectralHashing, PCAHashing, SpectralHashing

__all__ = [
    "ITQ",
    "BaseBinaryEncoder",
    "HammingIndex",
    "HammingMultiIndex",
    "HashingNearestNeighbors",
    "KernelLSH",
    "LinearSpectralHashing",
    "PCAHashing",
    "RandomHyperplaneLSH",
    "SpectralHashing",
    "pack_bits",
    "sharded_search",
    "unpack_bits",
]
