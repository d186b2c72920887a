"""Data sets used by the report reproductions: offline only (installed packages or generated)."""

from ._loaders import (
    SSL_BOOK_SETS,
    load_auto_mpg,
    load_boston,
    load_concrete,
    load_cpu_performance,
    load_rdataset,
    load_sslbook,
    make_sinc,
    make_wam_kinematics,
)
from ._streams import STREAM_KINDS, make_stream

__all__ = [
    "SSL_BOOK_SETS",
    "STREAM_KINDS",
    "load_auto_mpg",
    "load_boston",
    "load_concrete",
    "load_cpu_performance",
    "load_rdataset",
    "load_sslbook",
    "make_sinc",
    "make_stream",
    "make_wam_kinematics",
]
