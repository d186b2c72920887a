"""Data sets used by the report reproductions: offline only (installed packages or generated)."""

from ._loaders import load_concrete, load_rdataset, make_sinc

__all__ = ["load_concrete", "load_rdataset", "make_sinc"]
