"""The reproduction runner: cache and resume, parallel workers, the page after every
experiment, failures, and the command line's argument errors."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import numpy as np
import pytest

from npml.cli import main
from npml.experiments import Comparison, Context, _registry, reproduce
from npml.experiments._report import format_number

FAKE = "tests.experiments._fake_experiments"


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """Register the fake experiments; point their log and page paths at tmp folders."""
    _registry.experiments_for("gp")  # the real gp experiments first
    saved = {k: list(v) for k, v in _registry._REGISTRY.items()}
    sys.modules.pop(FAKE, None)
    importlib.import_module(FAKE)
    log, out = tmp_path / "log", tmp_path / "out"
    log.mkdir()
    monkeypatch.setenv("NPML_FAKE_LOG", str(log))
    monkeypatch.setenv("NPML_FAKE_OUT", str(out))
    yield log, out
    _registry._REGISTRY.clear()
    _registry._REGISTRY.update(saved)
    sys.modules.pop(FAKE, None)


def _runs(log, key):
    path = log / f"gp_{key}.log"
    return path.read_text().split("\n")[:-1] if path.exists() else []


def test_cache_resumes_and_no_cache_or_new_seed_recomputes(fake):
    log, out = fake
    names = ["gp/zz-first", "gp/zz-second"]
    rec1 = reproduce(names, out=out, show_progress=False)
    assert len(_runs(log, "zz-first")) == 1
    rec2 = reproduce(names, out=out, show_progress=False)
    assert len(_runs(log, "zz-first")) == 1  # taken from the cache
    first1, first2 = rec1["sections"]["gp"]["zz-first"], rec2["sections"]["gp"]["zz-first"]
    assert first2["cached"] and not first1["cached"]
    assert first1["cpu_seconds"] >= 0 and first2["cpu_seconds"] == first1["cpu_seconds"]
    assert first2["metrics"] == first1["metrics"]
    assert "taken from the cache" in (out / "index.html").read_text()
    reproduce(names, out=out, show_progress=False, use_cache=False)
    assert len(_runs(log, "zz-first")) == 2
    reproduce(names, out=out, show_progress=False, seed=3)
    assert len(_runs(log, "zz-first")) == 3
    reproduce(names, out=out, show_progress=False, quick=True)
    assert len(_runs(log, "zz-first")) == 4


def test_renderer_sees_the_same_types_fresh_and_cached(fake):
    _, out = fake
    rec = reproduce(["gp/zz-first"], out=out, show_progress=False)
    block = rec["sections"]["gp"]["zz-first"]
    # tuples come back as lists, NaN is null in results.json
    assert block["metrics"]["pair"] == [1, 2] and block["metrics"]["nan"] is None
    remark = block["comparisons"][0]["remark"]
    assert remark == ("UP" if block["comparisons"][0]["agrees"] else "DOWN")
    page = (out / "index.html").read_text()
    assert "12,346" in page and "4.9e-12" in page  # numbers formatted for reading


def test_the_page_is_written_after_every_experiment(fake):
    _, out = fake
    rec = reproduce(["gp/zz-first", "gp/zz-second"], out=out, show_progress=False)
    # zz-second ran after zz-first (one at a time) and found its result on the page
    assert rec["sections"]["gp"]["zz-second"]["metrics"]["saw_first"] is True
    assert rec["pending"] == []


def test_parallel_workers_give_the_same_numbers_in_other_processes(fake):
    _, out = fake
    names = ["gp/zz-first", "gp/zz-second"]
    one = reproduce(names, out=out / "a", show_progress=False)
    two = reproduce(names, out=out / "b", show_progress=False, n_jobs=2)
    for key in ("zz-first", "zz-second"):
        m1, m2 = one["sections"]["gp"][key]["metrics"], two["sections"]["gp"][key]["metrics"]
        assert m1["pid"] != m2["pid"]
    assert (
        one["sections"]["gp"]["zz-first"]["metrics"]["x"]
        == (two["sections"]["gp"]["zz-first"]["metrics"]["x"])
    )
    # independent streams per experiment: same stream name, different numbers
    assert (
        one["sections"]["gp"]["zz-first"]["metrics"]["x"]
        != (one["sections"]["gp"]["zz-second"]["metrics"]["y"])
    )


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_failures_are_reported_and_the_others_still_run(fake, n_jobs, capsys):
    _, out = fake
    names = ["gp/zz-broken", "gp/zz-bad-render", "gp/zz-first"]
    rec = reproduce(names, out=out, show_progress=False, n_jobs=n_jobs)
    assert rec["failed"] == ["gp/zz-broken", "gp/zz-bad-render"]
    assert "deliberate failure" in rec["sections"]["gp"]["zz-broken"]["error"]
    assert "missing-metric" in rec["sections"]["gp"]["zz-bad-render"]["error"]
    assert "summary" in rec["sections"]["gp"]["zz-first"]
    page = (out / "index.html").read_text()
    assert "deliberate failure" in page and "This experiment failed" in page
    assert json.loads((out / "results.json").read_text())["failed"] == rec["failed"]


def test_cli_failing_experiment_exits_1(fake):
    _, out = fake
    rc = main(["reproduce", "gp/zz-broken", "gp/zz-first", "--out", str(out), "--no-progress"])
    assert rc == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["nope"], "unknown section"),
        (["gp/nope"], "unknown experiment"),
        (["gp", "--seed", "-1"], "--seed must be an integer >= 0"),
        (["gp", "--seed", "x"], "--seed must be an integer"),
        (["gp", "--jobs", "0"], "--jobs must be an integer >= 1"),
        (["gp", "--out", "/proc/npml-cannot-write"], "cannot write to --out"),
    ],
)
def test_cli_argument_errors_are_one_line_and_exit_2(args, message, capsys, tmp_path):
    with pytest.raises(SystemExit) if "--seed" in args or "--jobs" in args else _nullcontext():
        rc = main(["reproduce", *args] + ([] if "--out" in args else ["--out", str(tmp_path)]))
        assert rc == 2
    err = capsys.readouterr().err
    assert message in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("npml reproduce: error:")
    assert not (tmp_path / "index.html").exists()  # refused before any work


def test_cli_output_folder_that_is_a_file_or_under_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    for out in (f, f / "sub"):
        assert main(["reproduce", "gp", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("npml reproduce: error:")


def test_cli_interrupt_exits_130(monkeypatch, tmp_path, capsys):
    import npml.experiments

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(npml.experiments, "reproduce", interrupted)
    assert main(["reproduce", "gp", "--out", str(tmp_path)]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_sections_load_lazily():
    code = (
        "import sys; from npml.experiments import experiments_for; experiments_for('gp'); "
        "print(sorted(m for m in sys.modules if m.startswith('npml.experiments.') "
        "and not m.split('.')[-1].startswith('_')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['npml.experiments.gp']"


def test_judged_comparisons_need_both_wordings_and_show_the_selected_one():
    with pytest.raises(ValueError, match="both wordings"):
        Comparison.judged("q", "r", "o", True, if_agrees="yes", if_differs="")
    c = Comparison.judged("q", "r", "o", False, if_agrees="A", if_differs="D", note="N")
    assert c.remark == "D N" and c.worded
    assert not Comparison("q", "r", "o", True, "fixed sentence").worded


def test_context_streams_are_per_experiment_and_reproducible():
    a = Context(seed=1, key="gp/a")
    b = Context(seed=1, key="gp/b")
    assert np.array_equal(a.rng("s").random(3), Context(seed=1, key="gp/a").rng("s").random(3))
    assert not np.array_equal(a.rng("s").random(3), b.rng("s").random(3))
    assert not np.array_equal(a.rng("s").random(3), a.rng("t").random(3))
    assert a.seed_for("s") == Context(seed=1, key="gp/a").seed_for("s")
    assert 0 <= a.seed_for("s") < 2**31
    with pytest.raises(ValueError, match="stream"):
        a.rng(-1)


@pytest.mark.parametrize(
    "value, text",
    [
        (17750.0, "17,750"),
        (12, "12"),
        (1234567, "1,234,567"),
        (0.5, "0.5"),
        (4.9e-12, "4.9e-12"),
        (3.14159, "3.142"),
        (float("nan"), "–"),
        (None, "–"),
        (True, "yes"),
        ("abc", "abc"),
    ],
)
def test_numbers_are_formatted_for_reading(value, text):
    assert format_number(value) == text


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
