"""Run report sections and write a static HTML page, PNG figures and ``results.json``.

The page and ``results.json`` are rewritten after **every** experiment, so they can be
opened while a run goes on; experiments not yet done are listed as pending.
"""

from __future__ import annotations

import html
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import _codec
from ._registry import (
    SECTIONS,
    Context,
    Experiment,
    Result,
    SelectionError,
    available_sections,
    experiments_for,
    find_experiment,
)
from ._runner import Outcome, run_all

__all__ = ["check_output_folder", "format_number", "reproduce", "run_experiment", "select"]

_CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
h1{margin-bottom:.2em} h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2em}
h3{margin-top:1.6em} .meta{color:#666;font-size:.9em} .fail{color:#a00}
.repro{background:#f4f6fa;border-left:4px solid #4a6fa5;padding:.4em .8em;margin:.6em 0}
table{border-collapse:collapse;margin:.8em 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right}
th{background:#eef} td:first-child,th:first-child{text-align:left}
.agree{color:#1a7f37;font-weight:600} .differ{color:#b3261e;font-weight:600}
.na{color:#777} img{max-width:100%;border:1px solid #eee;margin:.4em 0}
.note{color:#444;font-size:.92em} .pending{color:#777;font-style:italic}
table.cmp td,table.cmp th{text-align:left}
"""


def format_number(value: Any) -> str:
    """A table cell for reading: ``17,750`` rather than ``1.775e+04``, ``4.9e-12`` for tiny."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return f"{int(value):,}"
    if isinstance(value, float | np.floating):
        v = float(value)
        if not math.isfinite(v):
            return "–" if math.isnan(v) else ("∞" if v > 0 else "−∞")
        a = abs(v)
        if a == 0:
            return "0"
        if a >= 1000:
            return f"{v:,.0f}"
        if a >= 1e-3:
            return f"{v:.4g}"
        return f"{v:.2g}"
    if value is None:
        return "–"
    return str(value)


def _table_html(title: str, columns: list[str], rows: list[list[Any]], note: str) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(format_number(v))}</td>" for v in row) + "</tr>"
        for row in rows
    )
    cap = f"<p><b>{html.escape(title)}</b></p>" if title else ""
    foot = f"<p class='note'>{html.escape(note)}</p>" if note else ""
    return f"{cap}<table><tr>{head}</tr>{body}</table>{foot}"


def _provenance(out: Outcome) -> str:
    if out.cached:
        return (
            f"taken from the cache: computed {html.escape(out.created)} in {out.seconds:.1f} s "
            "with the same code, settings and seed (<code>--no-cache</code> recomputes)"
        )
    return f"computed in {out.seconds:.1f} s ({out.cpu_seconds:.1f} s of CPU)"


def _experiment_html(exp: Experiment, out: Outcome, result: Result, figs: dict[str, str]) -> str:
    parts = [
        f"<h3 id='{_anchor(exp)}'>{html.escape(exp.title)}</h3>",
        f"<div class='repro'><b>Reproduces:</b> {html.escape(exp.reproduces)}"
        f"<br><span class='meta'>{_provenance(out)}</span></div>",
        f"<p>{html.escape(result.summary)}</p>",
    ]
    if result.comparisons:
        rows = []
        for c in result.comparisons:
            cls, word = {True: ("agree", "agrees"), False: ("differ", "differs")}.get(
                c.agrees, ("na", "no like-for-like number")
            )
            rows.append(
                f"<tr><td>{html.escape(c.quantity)}</td><td>{html.escape(c.report)}</td>"
                f"<td>{html.escape(c.ours)}</td><td class='{cls}'>{word}</td>"
                f"<td style='text-align:left'>{html.escape(c.remark)}</td></tr>"
            )
        parts.append(
            "<p><b>The report beside ours</b></p><table class='cmp'><tr><th>quantity</th>"
            "<th>report</th><th>ours</th><th></th><th>why they differ / remarks</th></tr>"
            + "".join(rows)
            + "</table>"
        )
    for t in result.tables:
        parts.append(_table_html(t.title, t.columns, t.rows, t.note))
    for name, path in figs.items():
        parts.append(f"<p><img src='{html.escape(path)}' alt='{html.escape(name)}'></p>")
    return "\n".join(parts)


def _anchor(exp: Experiment) -> str:
    return f"{exp.section}-{exp.key}"


def _failure_html(exp: Experiment, message: str) -> str:
    return (
        f"<h3 id='{_anchor(exp)}'>{html.escape(exp.title)}</h3>"
        f"<p class='fail'><b>This experiment failed:</b> {html.escape(message)}</p>"
    )


def select(sections: list[str] | None) -> list[Experiment]:
    """The experiments named by ``sections`` (``"section"`` or ``"section/key"``), in
    report order; raises :class:`SelectionError` for anything unknown."""
    if not sections:
        return [e for s in available_sections() for e in experiments_for(s)]
    wanted: dict[str, set[str] | None] = {}
    for item in sections:
        section, _, key = str(item).partition("/")
        if section not in SECTIONS:
            raise SelectionError(f"unknown section(s) [{section!r}]; available: {list(SECTIONS)}")
        if not experiments_for(section):
            raise SelectionError(f"section(s) [{section!r}] have no experiments yet")
        if key:
            find_experiment(item)  # raises for an unknown key
            if wanted.get(section, set()) is not None:
                wanted.setdefault(section, set()).add(key)
        else:
            wanted[section] = None
    return [
        e
        for s in SECTIONS
        if s in wanted
        for e in experiments_for(s)
        if wanted[s] is None or e.key in wanted[s]
    ]


def check_output_folder(out: str | Path) -> Path:
    """Create ``out`` if needed and make sure files can be written there.

    Raises ``ValueError`` with a one-line reason (a file in the way, no permission, ...).
    """
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {str(out)!r} is a file, not a folder; name a folder")
    try:
        (path / "figures").mkdir(parents=True, exist_ok=True)
        probe = path / f".npml-write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"cannot write to --out {str(out)!r}: {reason}") from None
    return path


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class _Page:
    """The page and results.json, rewritten after every experiment."""

    def __init__(self, out: Path, experiments: list[Experiment], quick: bool, seed: int):
        self.out = out
        self.experiments = experiments
        self.quick = quick
        self.seed = seed
        self.started = time.perf_counter()
        self.blocks: dict[str, str] = {}
        self.status: dict[str, str] = {e.name: "pending" for e in experiments}
        self.record: dict[str, Any] = {
            "npml_report": 2,
            "quick": quick,
            "seed": seed,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "python": platform.python_version(),
            "machine": platform.machine(),
            "sections": {},
            "failed": [],
            "pending": [e.name for e in experiments],
        }

    def add(self, exp: Experiment, entry: dict[str, Any], block: str, failed: bool) -> None:
        self.blocks[exp.name] = block
        self.status[exp.name] = "failed" if failed else "done"
        self.record["sections"].setdefault(exp.section, {})[exp.key] = entry
        if failed:
            self.record["failed"].append(exp.name)
        self.record["pending"] = [n for n, s in self.status.items() if s == "pending"]
        self.write()

    def write(self) -> None:
        elapsed = time.perf_counter() - self.started
        self.record["seconds"] = elapsed
        # Keep the sections in report order whatever the completion order.
        order = {e.name: i for i, e in enumerate(self.experiments)}
        self.record["failed"].sort(key=lambda n: order.get(n, 0))
        self.record["sections"] = {
            s: dict(sorted(v.items(), key=lambda kv: order.get(f"{s}/{kv[0]}", 0)))
            for s, v in sorted(
                self.record["sections"].items(), key=lambda kv: list(SECTIONS).index(kv[0])
            )
        }
        toc, body = [], []
        for section in SECTIONS:
            exps = [e for e in self.experiments if e.section == section]
            if not exps:
                continue
            body.append(f"<h2 id='{section}'>{html.escape(SECTIONS[section])}</h2>")
            toc.append(f"<li><a href='#{section}'>{html.escape(SECTIONS[section])}</a><ul>")
            for e in exps:
                toc.append(f"<li><a href='#{_anchor(e)}'>{html.escape(e.title)}</a></li>")
                body.append(
                    self.blocks.get(
                        e.name,
                        f"<h3 id='{_anchor(e)}'>{html.escape(e.title)}</h3>"
                        "<p class='pending'>Not computed yet: the page is rewritten as each "
                        "experiment finishes.</p>",
                    )
                )
            toc.append("</ul></li>")
        pending = len(self.record["pending"])
        state = f"{pending} experiment(s) still running" if pending else "complete"
        mode = "quick" if self.quick else "full"
        page = (
            "<!doctype html><html><head><meta charset='utf-8'>"
            f"<title>npml — report reproduction</title><style>{_CSS}</style></head><body>"
            "<h1>npml — reproduction of the research report</h1>"
            "<p class='meta'>“Non-parametric methods in machine learning: applications in "
            f"robotics and data analysis” (L. Csató, final report 2011–2014). Mode: {mode}, "
            f"seed {self.seed}, {elapsed:.0f} s so far ({state}), Python "
            f"{self.record['python']}. Machine-readable numbers: "
            "<a href='results.json'>results.json</a>.</p>"
            f"<h2>Contents</h2><ul>{''.join(toc)}</ul>{''.join(body)}</body></html>"
        )
        _write_atomic(self.out / "index.html", page)
        _write_atomic(self.out / "results.json", json.dumps(_codec.jsonable(self.record), indent=1))


def _render(exp: Experiment, out: Outcome, ctx: Context, folder: Path):
    """Render one outcome; returns (results.json entry, HTML block, failed)."""
    import matplotlib.pyplot as plt

    base = {"title": exp.title, "reproduces": exp.reproduces}
    if out.error is not None:
        return {**base, "error": out.error}, _failure_html(exp, out.error), True
    try:
        result = exp.run_render(out.metrics, ctx)
        figs = {}
        for name, fig in result.figures.items():
            rel = f"figures/{exp.section}-{exp.key}-{name}.png"
            fig.savefig(folder / rel, dpi=110, bbox_inches="tight")
            figs[name] = rel
    except Exception as exc:  # a broken renderer must not lose the others either
        message = f"{type(exc).__name__} while rendering: {exc}"
        return {**base, "error": message}, _failure_html(exp, message), True
    finally:
        plt.close("all")
    entry = {
        **base,
        "summary": result.summary,
        "seconds": out.seconds,
        "cpu_seconds": out.cpu_seconds,
        "cached": out.cached,
        "computed": out.created,
        "figures": list(figs.values()),
        "comparisons": [{**vars(c), "remark": c.remark} for c in result.comparisons],
        "tables": [vars(t) for t in result.tables],
        "metrics": result.metrics,
    }
    return entry, _experiment_html(exp, out, result, figs), False


def reproduce(
    sections: list[str] | None = None,
    *,
    out: str | Path = "npml-report",
    quick: bool = False,
    seed: int = 0,
    show_progress: bool = True,
    use_cache: bool = True,
    n_jobs: int = 1,
) -> dict[str, Any]:
    """Run report reproductions and write ``out/index.html``, PNGs and ``results.json``.

    Parameters
    ----------
    sections : list of str or None
        Report sections to run, each ``"section"`` or ``"section/experiment"`` (``None``:
        every section that has experiments).
    out : path, default="npml-report"
        Output folder (created if needed).  Results are cached under ``out/.cache``.
    quick : bool, default=False
        Smaller data and fewer repeats (the whole report in minutes).
    seed : int, default=0
        Seed of every random stream (>= 0).
    show_progress : bool, default=True
        Progress bars on long loops.
    use_cache : bool, default=True
        Take experiments whose code, settings and seed are unchanged from the cache.
    n_jobs : int, default=1
        Experiments computed at a time (in worker processes when > 1).

    Returns
    -------
    results : dict
        What was written to ``results.json``.
    """
    import matplotlib

    matplotlib.use("Agg")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0; got {seed!r}")
    experiments = select(sections)
    folder = check_output_folder(out)
    page = _Page(folder, experiments, quick, int(seed))
    page.write()
    ctx = Context(quick=quick, seed=int(seed), show_progress=show_progress)
    total = len(experiments)

    def started(exp: Experiment, cached: bool) -> None:
        if not cached:
            print(f"[npml reproduce] {exp.name}: {exp.title}", flush=True)

    outcomes = run_all(
        experiments,
        quick=quick,
        seed=int(seed),
        show_progress=show_progress,
        cache_dir=folder / ".cache",
        use_cache=use_cache,
        n_jobs=n_jobs,
        on_start=started,
    )
    for done, outcome in enumerate(outcomes, start=1):
        exp = outcome.exp
        ctx.key = exp.name
        entry, block, failed = _render(exp, outcome, ctx, folder)
        how = "from the cache" if outcome.cached else f"in {outcome.seconds:.1f} s"
        if failed:
            print(f"[npml reproduce] FAILED {exp.name}: {entry['error']}", flush=True)
            if outcome.trace:
                print(outcome.trace, flush=True)
        else:
            print(f"[npml reproduce] ({done}/{total}) {exp.name} done {how}", flush=True)
        page.add(exp, entry, block, failed)
    page.write()
    return _codec.jsonable(page.record)


def run_experiment(
    name: str, *, quick: bool = True, seed: int = 0, show_progress: bool = False
) -> tuple[Any, Result]:
    """Compute and render one experiment ``"section/key"`` in this process (for tests).

    Returns ``(metrics, result)``: the metrics as a renderer (and the cache) sees them, and
    the rendered :class:`Result`.
    """
    exp = find_experiment(name)
    ctx = Context(quick=quick, seed=seed, show_progress=show_progress, key=exp.name)
    metrics, _ = exp.run_compute(ctx)
    if exp.renderer is not None:
        metrics = _codec.roundtrip(metrics)
    return metrics, exp.run_render(metrics, ctx)
