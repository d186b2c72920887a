"""Experiments registered only by the runner tests (under section "gp", keys "zz-...").

Importing this module registers them; ``tests/experiments/test_runner.py`` removes them
from the registry again after each test.  They record where and how often they ran in
files under the folder named by ``NPML_FAKE_LOG`` (environment variables reach the
worker processes).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from npml.experiments import Comparison, Context, Result, Table, experiment


def _log(ctx: Context, what: str) -> None:
    folder = Path(os.environ["NPML_FAKE_LOG"])
    with open(folder / f"{ctx.key.replace('/', '_')}.log", "a") as fh:
        fh.write(f"{what} {os.getpid()}\n")


@experiment("gp", "zz-first", title="Fake first", reproduces="Report §0 (runner test)")
def first(ctx: Context) -> dict:
    _log(ctx, "compute")
    x = ctx.rng("x").standard_normal(5)
    return {"x": x, "pair": (1, 2), "nan": float("nan"), "pid": os.getpid()}


@first.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot(m["x"])
    big = bool(m["x"].sum() > 0)
    return Result(
        summary=f"sum {m['x'].sum():.3f}",
        figures={"line": fig},
        tables=[Table("t", ["a", "b"], [[12345.678, 4.9e-12]])],
        comparisons=[
            Comparison.judged(
                "sign", "positive", f"{m['x'].sum():.2f}", big, if_agrees="UP", if_differs="DOWN"
            )
        ],
    )


@experiment("gp", "zz-second", title="Fake second", reproduces="Report §0 (runner test)")
def second(ctx: Context) -> dict:
    _log(ctx, "compute")
    page = Path(os.environ["NPML_FAKE_OUT"]) / "index.html"
    seen = page.read_text() if page.exists() else ""
    return {"saw_first": "sum " in seen, "pid": os.getpid(), "y": ctx.rng("x").standard_normal(5)}


@second.render
def _(m: dict, ctx: Context) -> Result:
    return Result(summary=f"saw first: {m['saw_first']}")


@experiment("gp", "zz-broken", title="Fake broken", reproduces="Report §0 (runner test)")
def broken(ctx: Context) -> dict:
    raise RuntimeError("deliberate failure")


@broken.render
def _(m: dict, ctx: Context) -> Result:  # pragma: no cover - never reached
    return Result(summary="")


@experiment("gp", "zz-bad-render", title="Fake bad render", reproduces="Report §0 (runner test)")
def bad_render(ctx: Context) -> dict:
    return {"v": np.arange(3)}


@bad_render.render
def _(m: dict, ctx: Context) -> Result:
    raise KeyError("missing-metric")
