"""A small registry of report reproductions, and the objects they return.

Each experiment is a function ``run(ctx: Context) -> Result`` registered under a report
*section* (``gp``, ``input-noise``, ``hashing``, ...) with :func:`experiment`.  It labels what
of the report it reproduces (section, equation, figure or table), returns matplotlib figures
and tables, and puts the report's numbers beside ours in :class:`Comparison` rows with a
plain sentence wherever ours differ.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "SECTIONS",
    "Comparison",
    "Context",
    "Experiment",
    "Result",
    "SelectionError",
    "Table",
    "experiment",
    "experiments_for",
]


class SelectionError(ValueError):
    """An unknown or unavailable section or experiment was asked for."""


@dataclass
class Table:
    """A table of results: ``rows`` are lists aligned with ``columns``."""

    title: str
    columns: list[str]
    rows: list[list[Any]]
    note: str = ""


@dataclass
class Comparison:
    """One number (or claim) of the report beside ours.

    ``agrees`` is True, False, or None where no like-for-like comparison exists; ``note``
    says plainly why ours differ when they do.
    """

    quantity: str
    report: str
    ours: str
    agrees: bool | None
    note: str = ""


@dataclass
class Result:
    """What an experiment returns."""

    summary: str
    figures: dict[str, Any] = field(default_factory=dict)  # name -> matplotlib Figure
    tables: list[Table] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)  # machine-readable numbers


@dataclass
class Context:
    """Run settings handed to every experiment."""

    quick: bool = False
    seed: int = 0
    show_progress: bool = True

    def rng(self, offset: int = 0) -> np.random.Generator:
        """A generator seeded from ``seed`` (``offset`` separates independent streams)."""
        return np.random.default_rng([self.seed, offset])

    def progress(self, iterable: Iterable, desc: str, total: int | None = None) -> Iterator:
        """Wrap a long loop in a progress bar (tqdm when installed and enabled)."""
        if self.show_progress:
            try:
                from tqdm.auto import tqdm
            except ImportError:  # progress bars are a nicety, not a requirement
                pass
            else:
                return iter(tqdm(iterable, desc=desc, total=total, leave=False))
        return iter(iterable)


@dataclass
class Experiment:
    """A registered reproduction."""

    section: str
    key: str
    title: str
    reproduces: str
    func: Callable[[Context], Result]

    def run(self, ctx: Context) -> tuple[Result, float]:
        from sklearn.exceptions import ConvergenceWarning

        start = time.perf_counter()
        with warnings.catch_warnings():
            # Optimiser chatter (L-BFGS iteration limits, length scales at a bound) would
            # bury the progress output; the results, not the warnings, are the report.
            warnings.simplefilter("ignore", ConvergenceWarning)
            result = self.func(ctx)
        return result, time.perf_counter() - start


#: Report sections in report order, with their headings; experiments register under these.
SECTIONS: dict[str, str] = {
    "gp": "Gaussian processes: derivatives and the sparse on-line GP (§2.1–2.2, §3.4)",
    "rl": "GP-based approximate reinforcement learning (§2)",
    "robotics": "Model learning for tracking control and transfer learning (§3)",
    "input-noise": "Regression with input noise (§4)",
    "hashing": "Binary hashing and fast nearest-neighbour search (§5)",
    "semi-supervised": "Semi-supervised learning (§6)",
}

_REGISTRY: dict[str, list[Experiment]] = {}


def experiment(section: str, key: str, *, title: str, reproduces: str):
    """Register ``run(ctx) -> Result`` as experiment ``key`` of report ``section``."""
    if section not in SECTIONS:
        raise ValueError(f"unknown report section {section!r}; known: {sorted(SECTIONS)}")

    def register(func: Callable[[Context], Result]) -> Callable[[Context], Result]:
        entries = _REGISTRY.setdefault(section, [])
        if any(e.key == key for e in entries):
            raise ValueError(f"experiment {section}/{key} is registered twice")
        entries.append(Experiment(section, key, title, reproduces, func))
        return func

    return register


def experiments_for(section: str) -> list[Experiment]:
    """The experiments registered for ``section`` (importing the section's module)."""
    from . import _sections  # noqa: F401  (imports every section module, filling the registry)

    return list(_REGISTRY.get(section, []))


def available_sections() -> list[str]:
    """Sections that have at least one experiment, in report order."""
    from . import _sections  # noqa: F401

    return [s for s in SECTIONS if _REGISTRY.get(s)]
