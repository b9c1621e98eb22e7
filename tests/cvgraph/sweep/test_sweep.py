import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cvgraph.errors import CvgraphError
from cvgraph.harness.compare import run_comparison
from cvgraph.sweep.run import run_sweep
from cvgraph.sweep.spec import load_sweep

SMOKE = Path(__file__).resolve().parents[3] / "configs" / "sweeps" / "smoke.yaml"


def _rows(table: Path) -> list[dict]:
    with table.open() as fh:
        return list(csv.DictReader(fh))


def test_the_smoke_grid():
    sweep = load_sweep(SMOKE)
    assert len(sweep.cells) == 4 and sweep.runs == 2
    assert {c.method for c in sweep.cells} == {"capf", "fg-isam2"}
    assert sweep.config(sweep.cells[0]).train.preset == "tiny"


def test_a_serial_sweep_writes_a_tidy_table(tmp_path, monkeypatch):
    sweep = load_sweep(SMOKE)
    out = run_sweep(sweep, tmp_path, scheduler="serial", progress=False)
    rows = _rows(Path(out["table"]))
    assert len(rows) == 4 * 2 * 2  # cells × runs × splits
    assert {r["method"] for r in rows} == {"capf", "fg-isam2"}
    assert len({r["model"] for r in rows}) == 2  # one network per altitude
    # A cell's rows are what `cvgraph compare` gives for the same settings:
    # same network, same runs, same numbers, same evidence.
    cell = next(
        c
        for c in sweep.cells
        if c.method == "capf" and dict(c.overrides)["dataset.altitude"] == 50
    )
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "data"))
    result = run_comparison(
        sweep.config(cell),
        "synthcity",
        ["capf"],
        2,
        "known",
        tmp_path / "cmp",
        progress=False,
    )
    mine = [r for r in rows if r["method"] == "capf" and r["dataset.altitude"] == "50"]
    assert len(mine) == 4
    for r in mine:
        want = next(
            p
            for p in result["per_run"]
            if p["split"] == r["split"] and p["run"] == int(r["run"])
        )
        for key in (
            "mean_error",
            "within_3sigma_x",
            "nees",
            "nees_within_95",
            "within_25m",
        ):
            assert float(r[key]) == pytest.approx(want[key], rel=1e-12), key
        ev = result["evidence"][r["split"]]
        assert float(r["recall_top1pct"]) == pytest.approx(ev["recall_top1pct"])
        assert float(r["fix_within_25m"]) == pytest.approx(ev["fix_within_25m"])
    table = pq.read_table(tmp_path / "smoke" / "results.parquet")
    assert table.num_rows == 16


def test_a_failing_cell_does_not_stop_the_others(tmp_path):
    bad = tmp_path / "bad.yaml"
    text = SMOKE.read_text().replace("method: [capf, fg-isam2]", "method: [capf, boom]")
    # A custom method whose module does not exist fails when its cell runs.
    bad.write_text(
        text.replace(
            "base:\n", "base:\n  compare.custom: {boom: 'no_such_module:make'}\n"
        )
    )
    out = run_sweep(
        load_sweep(bad), tmp_path / "store", scheduler="serial", progress=False
    )
    assert (
        len(out["failures"]) == 2 * 2
        and "cannot load 'no_such_module:make'" in out["failures"][0]["error"]
    )
    assert out["rows"] == 2 * 2 * 2  # the capf cells finished


def test_a_single_value_in_a_grid_is_held_not_an_axis():
    sweep = load_sweep(SMOKE.parent / "altitude-sampling.yaml")
    studies = {c.study: set() for c in sweep.cells}
    for c in sweep.cells:
        studies[c.study].add(dict(c.overrides).get("synthcity.aerial_px"))
    # The 141-pixel cells are their own study, apart from the altitude one.
    assert studies == {"dataset.altitude": {None}, "synthcity.aerial_px": {141}}


def test_the_top_down_sampling_cells_share_the_pitch_cells_networks():
    from cvgraph.data.synthcity.render import AerialCamera
    from cvgraph.sweep.run import _group  # the identity a sweep shares networks by

    top = load_sweep(SMOKE.parent / "altitude-sampling-topdown.yaml")
    findings = load_sweep(SMOKE.parent / "paper-findings.yaml")
    assert top.threads == findings.threads  # the training threads, too
    low = {_group(c.as_sets()) for c in top.cells if c.study == "dataset.altitude"}
    at_90 = {
        _group(c.as_sets())
        for c in findings.cells
        if dict(c.overrides).get("dataset.pitch") == -90
    }
    assert len(low) == 1 and low == at_90
    high = {}
    for c in top.cells:
        if c.study != "dataset.altitude":
            high.setdefault(c.study, set()).add(_group(c.as_sets()))
    assert sorted(high) == ["synthcity.aerial_fov", "synthcity.aerial_px"]
    assert all(len(ids) == 1 for ids in high.values())
    fifty = AerialCamera(50, -90, 90, 64).metres_per_px
    for c in top.cells:
        cfg = top.config(c)
        if c.study == "synthcity.aerial_px":
            assert (cfg.dataset.altitude, cfg.dataset.pitch) == (110, -90)
            assert (cfg.synthcity.aerial_px, cfg.synthcity.aerial_fov) == (141, 90)
        if c.study == "synthcity.aerial_fov":
            # the 50 m camera's 100 m footprint at 64 px: its sampling, too
            assert (cfg.dataset.altitude, cfg.synthcity.aerial_px) == (110, 64)
            cam = AerialCamera(110, -90, cfg.synthcity.aerial_fov, 64)
            assert cam.metres_per_px == pytest.approx(fifty, abs=0.01 / 32)


def test_bad_sweep_files_are_named(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("base: {}\ngrids:\n  - {dataset.altitud: [50], method: [capf]}\n")
    with pytest.raises(CvgraphError, match=r"s\.yaml.*unknown key 'dataset\.altitud'"):
        load_sweep(f)
    f.write_text("base: {}\ngrids:\n  - {method: [capf, ekf]}\n")
    with pytest.raises(
        CvgraphError, match=r"s\.yaml: grids\[0\].*unknown method 'ekf'"
    ):
        load_sweep(f)
    f.write_text("base: {}\ngrids:\n  - {estimator: [pf, isam2], model: [capf]}\n")
    assert [c.method for c in load_sweep(f).cells] == ["pf:capf", "isam2:capf"]
    f.write_text("grids: []\n")
    with pytest.raises(CvgraphError, match="needs 'base'"):
        load_sweep(f)


def test_set_overrides_the_base_and_names_its_own_table():
    plain = load_sweep(SMOKE)
    seeded = load_sweep(SMOKE, ["synthcity.seed=3", "synthcity.style=grid"])
    assert seeded.name == "smoke+synthcity.seed=3+synthcity.style=grid"
    assert len(seeded.cells) == len(plain.cells)
    for old, new in zip(plain.cells, seeded.cells, strict=True):
        assert dict(new.overrides) == {
            **dict(old.overrides),
            "synthcity.seed": 3,
            "synthcity.style": "grid",
        }
        assert new.method == old.method and new.axes == old.axes
        cfg = seeded.config(new)
        assert (cfg.synthcity.seed, cfg.synthcity.style) == (3, "grid")
    # --set wins over the file's base; --name replaces the derived name.
    tiny = load_sweep(SMOKE, ["train.preset=cpu"], name="smoke-cpu")
    assert tiny.name == "smoke-cpu"
    assert {dict(c.overrides)["train.preset"] for c in tiny.cells} == {"cpu"}
    with pytest.raises(CvgraphError, match=r"smoke\.yaml: --set dataset\.altitude"):
        load_sweep(SMOKE, ["dataset.altitude=70"])  # a grid axis
    with pytest.raises(CvgraphError, match="--set method"):
        load_sweep(SMOKE, ["method=capf"])
    unknown = r"smoke\.yaml.*unknown key 'synthcity\.sed'"
    with pytest.raises(CvgraphError, match=unknown):
        load_sweep(SMOKE, ["synthcity.sed=1"])
    with pytest.raises(CvgraphError, match="expected key=value"):
        load_sweep(SMOKE, ["synthcity.seed"])
    with pytest.raises(CvgraphError, match=r"--name '\.\./x'"):
        load_sweep(SMOKE, name="../x")


def test_a_killed_sweep_resumes_without_recomputing(tmp_path):
    store = tmp_path / "store"
    cmd = [
        sys.executable,
        "-m",
        "cvgraph",
        "sweep",
        str(SMOKE),
        "--store",
        str(store),
        "-q",
    ]
    proc = subprocess.Popen(
        cmd,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    runs = store / "runs"
    while time.time() < deadline and len(list(runs.glob("*.json"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the client, its cluster and its workers
    proc.wait()
    finished = {p: p.stat().st_mtime_ns for p in runs.glob("*.json")}
    assert 2 <= len(finished) < 8, "kill the sweep midway"
    out = run_sweep(load_sweep(SMOKE), store, scheduler="serial", progress=False)
    assert out["rows"] == 16 and not out["failures"]
    for p, mtime in finished.items():  # finished work was not redone
        assert p.stat().st_mtime_ns == mtime
    assert len(list(runs.glob("*.json"))) == 8


def test_sweep_plot_draws_the_study_from_the_table(tmp_path):
    from cvgraph.plots.sweep import draw_sweep

    run_sweep(load_sweep(SMOKE), tmp_path, scheduler="serial", progress=False)
    rows = _rows(tmp_path / "smoke" / "results.csv")
    assert {r["study"] for r in rows} == {"dataset.altitude"}
    paths = draw_sweep(tmp_path / "smoke")
    assert {p.name for p in paths} == {"against_altitude.png", "against_altitude.pdf"}


def test_a_sweep_on_a_shared_data_root_reuses_its_networks(tmp_path):
    shared = tmp_path / "shared"
    sweep = load_sweep(SMOKE)
    first = run_sweep(
        sweep, tmp_path / "a", scheduler="serial", progress=False, data_root=shared
    )
    assert not (tmp_path / "a" / "data").exists()
    made = {p: p.stat().st_mtime_ns for p in shared.rglob("*") if p.is_file()}
    assert any("models" in p.parts for p in made)
    second = run_sweep(
        sweep, tmp_path / "b", scheduler="serial", progress=False, data_root=shared
    )
    # Nothing trained, rendered or embedded again, and the same numbers.
    assert {p: p.stat().st_mtime_ns for p in made} == made
    assert sorted(p for p in shared.rglob("*") if p.is_file()) == sorted(made)
    timings = ("step_ms", "step_ms_p99")
    rows = [
        [{k: v for k, v in r.items() if k not in timings} for r in _rows(Path(t))]
        for t in (first["table"], second["table"])
    ]
    assert rows[0] == rows[1]
