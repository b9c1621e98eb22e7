"""The notebooks run top to bottom on a small comparison (and keep no outputs)."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from testdata import TINY_CITY

from cvgraph.config import load_config
from cvgraph.data.synthcity.make import ensure_synthcity
from cvgraph.harness.compare import run_comparison

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("nb")
    city = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], root / "data")
    mp = pytest.MonkeyPatch()
    mp.setenv("CVGRAPH_DATA", str(root / "cache"))
    cfg = load_config(
        overrides=[
            "train.preset=tiny",
            "train.epochs=2",
            "train.val_poses=20",
            "filter.n_particles=100",
        ]
    )
    run_comparison(
        cfg,
        str(city),
        ["dr", "capf", "fg-isam2"],
        1,
        "known",
        root / "results",
        progress=False,
    )
    yield root / "results"
    mp.undo()


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} == {
        "compare.ipynb",
        "design_choices.ipynb",
        "error_bands.ipynb",
    }


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_is_committed_without_outputs(
    path, results, monkeypatch, tmp_path
):
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    # design_choices makes its smoke sweep in a temporary folder: keep it here.
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setenv("CVGRAPH_RESULTS", str(results))
    monkeypatch.setenv(
        "CVGRAPH_SMOKE", str(Path(__file__).parents[1] / "configs/sweeps/smoke.yaml")
    )
    monkeypatch.setenv("MPLBACKEND", "Agg")
    NotebookClient(nb, timeout=300, kernel_name="python3").execute()
    assert any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
