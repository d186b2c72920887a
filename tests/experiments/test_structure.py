"""Structure of the report's experiments: every one computes then renders, every verdict's
sentence is chosen by the verdict, and every one has a test of its quick metrics."""

from __future__ import annotations

from pathlib import Path

import pytest

from npml.experiments import Comparison, Result, _registry

TESTS = Path(__file__).parent


def _all_experiments():
    return [e for s in _registry.SECTIONS for e in _registry.experiments_for(s)]


@pytest.mark.parametrize("exp", _all_experiments(), ids=lambda e: e.name)
def test_experiment_is_compute_then_render(exp):
    assert exp.renderer is not None, f"{exp.name} is a legacy experiment: split compute/render"
    assert exp.reproduces.strip(), f"{exp.name} does not say what of the report it reproduces"


def test_every_experiment_has_a_quick_metrics_test():
    missing = []
    for exp in _all_experiments():
        prefix = "test_" + exp.section.replace("-", "_")
        text = "\n".join(p.read_text() for p in TESTS.glob(f"{prefix}*.py"))
        if f'"{exp.name}"' not in text and f'"{exp.key}"' not in text:
            missing.append(exp.name)
    assert missing == [], f"no test runs these experiments on their quick setting: {missing}"


def test_a_fixed_sentence_beside_a_verdict_is_refused():
    exp = _registry.Experiment("gp", "zz-unworded", "t", "Report §0", lambda ctx: {"x": 1})
    exp.renderer = lambda m, ctx: Result(
        summary="s", comparisons=[Comparison("q", "r", "o", True, "always says it holds")]
    )
    with pytest.raises(TypeError, match=r"Comparison\.judged"):
        exp.run_render({"x": 1}, None)
    exp.renderer = lambda m, ctx: Result(
        summary="s",
        comparisons=[
            Comparison.judged("q", "r", "o", False, if_agrees="holds", if_differs="fails"),
            Comparison("q2", "r", "o", None, "no like-for-like number"),
        ],
    )
    result = exp.run_render({"x": 1}, None)
    assert result.comparisons[0].remark == "fails"
