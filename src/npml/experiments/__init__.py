"""Reproductions of the research report, section by section (``npml reproduce``)."""

from ._registry import (
    SECTIONS,
    Comparison,
    Context,
    Result,
    SelectionError,
    Table,
    available_sections,
    experiment,
    experiments_for,
)
from ._report import reproduce

__all__ = [
    "SECTIONS",
    "Comparison",
    "Context",
    "Result",
    "SelectionError",
    "Table",
    "available_sections",
    "experiment",
    "experiments_for",
    "reproduce",
]
