"""Shared set-up of the experiment tests."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _close_figures():
    """Close the figures a test's renders opened (pyplot keeps them: past 20 open figures
    matplotlib warns, and the warning, raised from npml's render code, fails a later test)."""
    yield
    plt = __import__("sys").modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")
