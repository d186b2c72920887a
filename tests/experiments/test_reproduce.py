"""`npml reproduce`: the registry, the HTML/JSON report and the command line."""

import json

import pytest

from npml.cli import main
from npml.experiments import available_sections, experiments_for, reproduce
from npml.experiments._registry import experiment


def test_gp_section_is_registered_with_labelled_experiments():
    assert "gp" in available_sections()
    exps = experiments_for("gp")
    assert {e.key for e in exps} >= {
        "sogp-sinc",
        "sogp-capacity",
        "gp-derivatives",
        "sogp-concrete",
    }
    for e in exps:
        assert "§" in e.reproduces or "eq." in e.reproduces


def test_quick_gp_report_writes_html_figures_and_json(tmp_path):
    record = reproduce(["gp"], out=tmp_path, quick=True, seed=1, show_progress=False)
    page = (tmp_path / "index.html").read_text()
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["seed"] == 1 and data["quick"] is True
    gp = data["sections"]["gp"]
    assert set(gp) == set(record["sections"]["gp"])
    for key, block in gp.items():
        assert block["reproduces"] in page or block["reproduces"].replace("'", "&#x27;") in page
        for fig in block["figures"]:
            assert (tmp_path / fig).stat().st_size > 5000  # a real PNG, not an empty file
            assert fig in page
        assert key in page
    assert "The report beside ours" in page


def test_single_experiments_can_be_selected(tmp_path):
    record = reproduce(
        ["gp/gp-derivatives", "input-noise/figures-7-8"],
        out=tmp_path,
        quick=True,
        show_progress=False,
    )
    assert list(record["sections"]) == ["gp", "input-noise"]
    assert list(record["sections"]["gp"]) == ["gp-derivatives"]
    block = record["sections"]["input-noise"]["figures-7-8"]
    assert "Figures 7 and 8" in block["reproduces"] and block["comparisons"]
    with pytest.raises(ValueError, match="unknown experiment"):
        reproduce(["gp/nope"], out=tmp_path)


def test_unknown_and_missing_sections_are_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown section"):
        reproduce(["nope"], out=tmp_path)
    assert main(["reproduce", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown section" in capsys.readouterr().err


def test_cli_list_and_version(capsys):
    assert main(["reproduce", "--list"]) == 0
    out = capsys.readouterr().out
    assert "gp:" in out and "sogp-sinc" in out
    with pytest.raises(SystemExit):
        main(["--version"])
    assert "npml" in capsys.readouterr().out


def test_registry_refuses_unknown_sections_and_duplicates():
    with pytest.raises(ValueError, match="unknown report section"):
        experiment("nope", "x", title="t", reproduces="r")
    with pytest.raises(ValueError, match="twice"):
        experiment("gp", "sogp-sinc", title="t", reproduces="r")(lambda ctx: None)


def test_hashing_figure_10_and_retrieval_scores_oracle(tmp_path):
    import numpy as np

    from npml.experiments.hashing import retrieval_scores
    from npml.hashing import pack_bits

    record = reproduce(["hashing/figure-10"], out=tmp_path, quick=True, show_progress=False)
    assert record["sections"]["hashing"]["figure-10"]["metrics"]["purity"] > 0.9
    # mAP by hand: database distances 0, 1, 1, 2 to the query; ties by index.
    db = pack_bits(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=np.uint8))
    q = pack_bits(np.array([[0, 0, 0]], dtype=np.uint8))
    rel = np.array([[False, True, False, True]])
    sc = retrieval_scores(db, q, 3, rel)
    # ranking 0, 1, 2, 3: relevant at ranks 2 and 4 -> AP = (1/2 + 2/4) / 2
    assert sc["mAP"] == pytest.approx(0.5)
    assert sc["P@r2"] == pytest.approx(0.5)


def test_python_dash_m_npml_runs_the_command_line():
    import subprocess
    import sys

    import npml

    out = subprocess.run(
        [sys.executable, "-m", "npml", "--version"], capture_output=True, text=True, check=True
    )
    assert npml.__version__ in out.stdout + out.stderr
