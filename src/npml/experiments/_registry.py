"""The registry of report reproductions: compute, then render.

An experiment is two functions.  ``compute(ctx) -> metrics`` does the work and returns
numbers only: a dict of JSON-able data (str, bool, int, float, None, lists, dicts and numpy
arrays; tuples come back as lists).  ``render(metrics, ctx) -> Result`` draws the figures,
tables and prose from those metrics and nothing else, so a result taken from the cache is
rendered exactly like a fresh one, and every sentence that states a verdict is chosen by
that verdict (:meth:`Comparison.judged` holds one wording for each outcome)::

    @experiment("gp", "sogp-sinc", title="...", reproduces="Report §2.1 ...")
    def sogp_sinc(ctx: Context) -> dict:
        rng = ctx.rng("stream")                 # every random stream comes from ctx
        ...
        return {"rmse": rmse, "curve": curve}

    @sogp_sinc.render
    def _(m: dict, ctx: Context) -> Result:
        ...
        return Result(summary=..., figures=..., tables=..., comparisons=...)

Sections are loaded lazily from :data:`SECTION_MODULES`, so ``npml reproduce gp`` imports
the ``gp`` module only.
"""

from __future__ import annotations

import importlib
import time
import warnings
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "SECTIONS",
    "SECTION_MODULES",
    "Comparison",
    "Context",
    "Experiment",
    "Result",
    "SelectionError",
    "Table",
    "available_sections",
    "experiment",
    "experiments_for",
    "find_experiment",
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

    ``agrees`` is True, False, or None where no like-for-like comparison exists.  Build a
    verdict with :meth:`judged`, which takes one wording for each outcome and shows the one
    the computed verdict selects; ``note`` is for remarks that hold either way (and for
    ``agrees=None``).
    """

    quantity: str
    report: str
    ours: str
    agrees: bool | None
    note: str = ""
    if_agrees: str = ""
    if_differs: str = ""

    @classmethod
    def judged(
        cls,
        quantity: str,
        report: str,
        ours: str,
        agrees: bool,
        *,
        if_agrees: str,
        if_differs: str,
        note: str = "",
    ) -> Comparison:
        """A verdict with a wording for each outcome (the page shows the selected one)."""
        if not (if_agrees and if_differs):
            raise ValueError("a judged comparison needs both wordings: if_agrees and if_differs")
        return cls(quantity, report, ours, bool(agrees), note, if_agrees, if_differs)

    @property
    def worded(self) -> bool:
        """True where the remark cannot contradict the verdict (it was chosen by it)."""
        return self.agrees is None or bool(self.if_agrees and self.if_differs)

    @property
    def remark(self) -> str:
        """The sentence shown beside the verdict."""
        chosen = ""
        if self.agrees is not None and self.worded:
            chosen = self.if_agrees if self.agrees else self.if_differs
        return " ".join(p for p in (chosen, self.note) if p)


@dataclass
class Result:
    """What an experiment's renderer returns."""

    summary: str
    figures: dict[str, Any] = field(default_factory=dict)  # name -> matplotlib Figure
    tables: list[Table] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)  # machine-readable numbers


def _stream_id(stream: int | str) -> int:
    if isinstance(stream, str):
        return zlib.crc32(stream.encode())
    if isinstance(stream, int | np.integer) and int(stream) >= 0:
        return int(stream)
    raise ValueError(f"a random stream is named by a str or an int >= 0; got {stream!r}")


@dataclass
class Context:
    """Run settings handed to every experiment.

    Attributes
    ----------
    quick : bool
        Smaller data and fewer repeats.
    seed : int
        The run's seed (``--seed``); every random stream is derived from it.
    show_progress : bool
        Progress bars on long loops.
    key : str
        ``"section/experiment"`` of the experiment running (set by the runner); random
        streams of different experiments are independent.
    n_jobs : int
        Cores this experiment may use (more than one only when experiments run one at a
        time).
    """

    quick: bool = False
    seed: int = 0
    show_progress: bool = True
    key: str = ""
    n_jobs: int = 1
    progress_position: int = 0

    def _sequence(self, stream: int | str) -> np.random.SeedSequence:
        return np.random.SeedSequence([self.seed, _stream_id(self.key), _stream_id(stream)])

    def rng(self, stream: int | str = 0) -> np.random.Generator:
        """A generator for the named ``stream`` of this experiment, seeded from ``seed``."""
        return np.random.default_rng(self._sequence(stream))

    def seed_for(self, stream: int | str = 0) -> int:
        """An int seed for a ``random_state=`` argument, for the named ``stream``."""
        return int(self._sequence(stream).generate_state(1, dtype=np.uint32)[0] >> 1)

    def progress(self, iterable: Iterable, desc: str, total: int | None = None) -> Iterator:
        """Wrap a long loop in a progress bar (tqdm when installed and enabled)."""
        if self.show_progress:
            try:
                from tqdm.auto import tqdm
            except ImportError:  # progress bars are a nicety, not a requirement
                pass
            else:
                return iter(
                    tqdm(
                        iterable,
                        desc=f"{self.key} {desc}".strip(),
                        total=total,
                        leave=False,
                        position=self.progress_position,
                    )
                )
        return iter(iterable)


Compute = Callable[[Context], Any]
Render = Callable[[dict, Context], Result]


@dataclass
class Experiment:
    """A registered reproduction: ``compute`` (numbers) and ``renderer`` (page content)."""

    section: str
    key: str
    title: str
    reproduces: str
    compute: Compute
    renderer: Render | None = None

    @property
    def name(self) -> str:
        return f"{self.section}/{self.key}"

    @property
    def module(self) -> str:
        return self.compute.__module__

    def render(self, func: Render) -> Render:
        """Decorator: register ``func(metrics, ctx) -> Result`` as this experiment's renderer."""
        self.renderer = func
        return func

    def __call__(self, ctx: Context) -> Any:
        return self.compute(ctx)

    def run_compute(self, ctx: Context) -> tuple[Any, float]:
        """Run ``compute`` with optimiser chatter silenced; returns (output, seconds)."""
        from sklearn.exceptions import ConvergenceWarning

        start = time.perf_counter()
        with warnings.catch_warnings():
            # L-BFGS iteration limits and length scales at a bound would bury the progress
            # output; the results, not the warnings, are the report.
            warnings.simplefilter("ignore", ConvergenceWarning)
            out = self.compute(ctx)
        return out, time.perf_counter() - start

    def run_render(self, metrics: Any, ctx: Context) -> Result:
        """Build the page content from ``metrics`` (legacy experiments return a Result)."""
        if self.renderer is None:
            if not isinstance(metrics, Result):
                raise TypeError(f"{self.name} has no renderer and did not return a Result")
            result = metrics
        else:
            result = self.renderer(metrics, ctx)
            result.metrics = metrics
        # A verdict beside a fixed sentence can contradict itself under another seed.
        unworded = [c.quantity for c in result.comparisons if not c.worded]
        if unworded:
            raise TypeError(
                f"{self.name}: comparisons {unworded} state a verdict with one fixed sentence; "
                "build them with Comparison.judged(..., if_agrees=..., if_differs=...)"
            )
        return result


#: Report sections in report order, with their headings; experiments register under these.
SECTIONS: dict[str, str] = {
    "gp": "Gaussian processes: derivatives and the sparse on-line GP (§2.1–2.2, §3.4)",
    "rl": "GP-based approximate reinforcement learning (§2)",
    "robotics": "Model learning for tracking control and transfer learning (§3)",
    "input-noise": "Regression with input noise (§4)",
    "hashing": "Binary hashing and fast nearest-neighbour search (§5)",
    "semi-supervised": "Semi-supervised learning (§6)",
}

#: The modules whose experiments make up each section, in page order.  A section's
#: modules are imported only when the section is asked for.
SECTION_MODULES: dict[str, tuple[str, ...]] = {
    "gp": ("npml.experiments.gp",),
    "rl": ("npml.experiments.rl", "npml.experiments.rl_gradient"),
    "robotics": (
        "npml.experiments.robotics",
        "npml.experiments.robotics_ball",
        "npml.experiments.robotics_transfer",
    ),
    "input-noise": ("npml.experiments.input_noise", "npml.experiments.input_noise_table"),
    "hashing": ("npml.experiments.hashing", "npml.experiments.hashing_search"),
    "semi-supervised": ("npml.experiments.semi_supervised",),
}

_REGISTRY: dict[str, list[Experiment]] = {}


def experiment(section: str, key: str, *, title: str, reproduces: str):
    """Register ``compute(ctx) -> metrics`` as experiment ``key`` of report ``section``.

    Returns the :class:`Experiment`; decorate the renderer with ``@<name>.render``.
    """
    if section not in SECTIONS:
        raise ValueError(f"unknown report section {section!r}; known: {sorted(SECTIONS)}")

    def register(func: Compute) -> Experiment:
        entries = _REGISTRY.setdefault(section, [])
        if any(e.key == key for e in entries):
            raise ValueError(f"experiment {section}/{key} is registered twice")
        exp = Experiment(section, key, title, reproduces, func)
        entries.append(exp)
        return exp

    return register


def _load(section: str) -> None:
    for module in SECTION_MODULES.get(section, ()):
        importlib.import_module(module)


def experiments_for(section: str) -> list[Experiment]:
    """The experiments registered for ``section`` (importing only that section's modules)."""
    if section not in SECTIONS:
        raise SelectionError(f"unknown section {section!r}; known: {list(SECTIONS)}")
    _load(section)
    order = {m: i for i, m in enumerate(SECTION_MODULES.get(section, ()))}
    entries = _REGISTRY.get(section, [])
    return sorted(entries, key=lambda e: order.get(e.module, len(order)))


def available_sections() -> list[str]:
    """Sections that have at least one experiment, in report order (imports all of them)."""
    return [s for s in SECTIONS if experiments_for(s)]


def find_experiment(name: str) -> Experiment:
    """The experiment named ``"section/key"``."""
    section, _, key = name.partition("/")
    for exp in experiments_for(section):
        if exp.key == key:
            return exp
    keys = [e.key for e in experiments_for(section)]
    raise SelectionError(f"unknown experiment {name!r}; {section} has {keys}")
