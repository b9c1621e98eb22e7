import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from testdata import TINY_CITY, write_line_dataset

import cvgraph_pf as pf
from cvgraph.cli import main
from cvgraph.config import load_config
from cvgraph.data import load_dataset
from cvgraph.data.synthcity.make import ensure_synthcity
from cvgraph.descriptors.store import Descriptors
from cvgraph.errors import CvgraphError
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness import compare as compare_mod
from cvgraph.harness import methods
from cvgraph.harness.files import read_errors_csv, read_tum
from cvgraph.io import leftovers

ROOT = Path(__file__).resolve().parents[3]

TINY = [
    "--set",
    "train.preset=tiny",
    "--set",
    "train.epochs=3",
    "--set",
    "train.kmeans_init=false",
    "--set",
    "train.val_poses=20",
    "--set",
    "filter.n_particles=100",
]


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    path = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], root / "data")
    return root, path


def _compare(city, monkeypatch, capsys, *extra):
    root, path = city
    monkeypatch.setenv("CVGRAPH_DATA", str(root / "cache"))
    out = root / f"out-{len(list(root.glob('out-*')))}"
    code = main(
        [
            "compare",
            "--dataset",
            str(path),
            "--runs",
            "2",
            "--out",
            str(out),
            "--json",
            *TINY,
            *extra,
        ]
    )
    assert code == 0
    return json.loads(capsys.readouterr().out), out


def test_compare_end_to_end_on_a_tiny_city(city, monkeypatch, capsys):
    result, out = _compare(city, monkeypatch, capsys)
    assert result["out"] == str(out)
    methods_seen = {(m["method"], m["split"]) for m in result["metrics"]}
    assert len(methods_seen) == 12  # 6 methods × complete and test
    blocks = read_errors_csv(out / "errors.csv")
    for m in result["metrics"]:
        # Every printed figure is what the per-step errors on disk give.
        runs = [blocks[(m["split"], m["method"], r)] for r in (0, 1)]
        err = [np.hypot(b["ex"], b["ey"]) for b in runs]
        assert m["mean_error"] == pytest.approx(np.mean([e.mean() for e in err]), 1e-4)
        assert m["rmse"] == pytest.approx(
            np.mean([np.sqrt((e**2).mean()) for e in err]), 1e-4
        )
        inside = [np.mean(np.abs(b["ex"]) <= 3 * b["sx"]) for b in runs]
        assert m["within_3sigma_x"] == pytest.approx(np.mean(inside), abs=1e-3)
        assert m["rmse"] >= m["mean_error"] > 0 and m["nees"] > 0
    by = {(m["method"], m["split"]): m for m in result["metrics"]}
    assert (
        by[("capf", "test")]["n_steps"] == 60
        and by[("capf", "complete")]["n_steps"] == 200
    )
    # Files a researcher can read without cvgraph.
    info = json.loads((out / "results.json").read_text())
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    assert info["git_sha"] == (head or None)
    assert (
        info["config"]["filter"]["n_particles"] == 100 and "numpy" in info["versions"]
    )
    assert (out / "metrics.csv").read_text().startswith("method,split,runs,n_steps")
    for name in ("trajectories_test", "error_bands_test", "error_cdf_complete"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
        assert (out / "figures" / f"{name}.pdf").stat().st_size > 1000
    # TUM files: the translation error against the ground-truth TUM (what evo_ape
    # reports without alignment) equals ours.
    t_gt, gt = read_tum(out / "trajectories" / "test_ground_truth.tum")
    errs = []
    for run in (0, 1):
        t, xy = read_tum(out / "trajectories" / f"test_capf_run{run}.tum")
        np.testing.assert_array_equal(t, t_gt)
        errs.append(np.linalg.norm(xy - gt, axis=1).mean())
    assert np.mean(errs) == pytest.approx(by[("capf", "test")]["mean_error"], abs=1e-4)
    assert len(blocks[("test", "fg-isam2", 1)]["ex"]) == 60


SEEN: list = []  # what each _Recorder was given, in the order they ran


class _Recorder:
    """An estimator that remembers the odometry and the prior it was given."""

    def start(self, prior):
        self.deltas = [prior.mean.copy()]
        SEEN.append(self.deltas)
        return pf.Belief(prior.mean, prior.cov)

    def step(self, motion, evidence):
        if motion is not None:
            self.deltas.append(motion.delta.copy())
        return pf.Belief(self.deltas[0], np.eye(2))


def test_every_method_sees_the_same_noise_and_start(city, monkeypatch, capsys):
    SEEN.clear()
    for name in ("rec-a", "rec-b"):
        methods.register(name, lambda cfg, amap, rng: _Recorder())
    _compare(city, monkeypatch, capsys, "--methods", "rec-a,rec-b")
    # Per split: rec-a runs 0, 1, then rec-b runs 0, 1.
    for split in range(2):
        a0, a1, b0, b1 = (np.array(x) for x in SEEN[4 * split : 4 * split + 4])
        np.testing.assert_array_equal(a0, b0)
        np.testing.assert_array_equal(a1, b1)
        assert not np.allclose(a0, a1)  # runs are different realisations


def test_plot_redraws_from_the_files_alone(city, monkeypatch, capsys):
    _, out = _compare(city, monkeypatch, capsys, "--methods", "dr,capf")
    for f in (out / "figures").iterdir():
        f.unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "figures" / "error_bands_complete.png").exists()


def test_unknown_start_gives_every_method_the_same_prior(city, monkeypatch, capsys):
    result, out = _compare(
        city, monkeypatch, capsys, "--methods", "dr,fg-isam2", "--start", "unknown"
    )
    assert result["start"] == "unknown"
    a = read_tum(out / "trajectories" / "test_dr_run0.tum")[1][0]
    b = read_tum(out / "trajectories" / "test_dr_run1.tum")[1][0]
    np.testing.assert_array_equal(a, b)  # the prior comes from the first query


def test_an_interrupted_run_leaves_no_folder(city, monkeypatch):
    root, path = city
    monkeypatch.setenv("CVGRAPH_DATA", str(root / "cache"))
    from cvgraph.harness import scenario

    real = scenario.run_estimator
    calls = {"n": 0}

    def dies(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(scenario, "run_estimator", dies)
    cfg = load_config(None, TINY[1::2])
    out = root / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        compare_mod.run_comparison(
            cfg, str(path), ["dr", "capf"], 2, "known", out, progress=False
        )
    assert not out.exists()
    assert not leftovers(root)


def test_bad_requests_fail_cleanly(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path))
    assert (
        main(["compare", "--dataset", "airsim_test", "--out", str(tmp_path / "r")]) == 2
    )
    assert "no AirSim recordings" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    with pytest.raises(CvgraphError, match="unknown method 'ekf'"):
        methods.build("ekf", load_config(), None, None, 0.2)


def test_a_custom_estimator_from_config(city, monkeypatch, capsys):
    result, _ = _compare(
        city,
        monkeypatch,
        capsys,
        "--methods",
        "mine",
        "--set",
        "compare.custom={mine: 'testdata:custom_estimator'}",
    )
    assert [m["method"] for m in result["metrics"]] == ["mine", "mine"]


def test_a_global_start_reports_how_it_converged(city, monkeypatch, capsys):
    summary, out = _compare(
        city,
        monkeypatch,
        capsys,
        "--methods",
        "pf:mh,smoother:fix",
        "--start",
        "global",
        "--set",
        "start.min_steps=3",
    )
    assert summary["start"] == "global"
    result = json.loads((out / "results.json").read_text())
    for r in result["per_run"]:
        assert r["start_never"] in (0.0, 1.0)
        if r["start_never"] == 0.0:
            assert 0 <= r["start_steps"] < r["n_steps"] and r["start_metres"] >= 0
            assert r["error_after_start"] > 0
    assert any(r["start_never"] == 0.0 for r in result["per_run"])
    # The smoother's track keeps one belief per step, before the start too.
    test = next(r for r in result["per_run"] if r["split"] == "test")
    xy = read_tum(out / "trajectories" / "test_smoother-fix_run0.tum")[1]
    assert len(xy) == test["n_steps"]


def test_batched_runs_give_every_run_its_own_numbers(city, monkeypatch, capsys):
    """``compare.batch_runs`` (the default) steps a filter's runs together;
    every per-step error and every metric but the step time is what the runs
    give one after another."""
    methods_ = ["--methods", "pf:capf,pf:ppf,pf:mh,isam2:fix"]
    batched, out_b = _compare(city, monkeypatch, capsys, *methods_)
    alone, out_a = _compare(
        city, monkeypatch, capsys, *methods_, "--set", "compare.batch_runs=false"
    )
    assert (out_b / "errors.csv").read_bytes() == (out_a / "errors.csv").read_bytes()
    for a, b in zip(alone["metrics"], batched["metrics"], strict=True):
        a, b = dict(a), dict(b)
        for timing in ("step_ms", "step_ms_p99"):
            a.pop(timing), b.pop(timing)
        assert a == b


def test_a_region_map_with_an_approximate_index_kept_on_disk(city, monkeypatch, capsys):
    """``evidence.database: all`` against every tile, through ``hnsw-sq8``,
    whose index is built once under the data root and read back after."""
    flags = ["--methods", "pf:capf,isam2:fix", "--set", "evidence.database=all"]
    flags += ["--set", "evidence.index=hnsw-sq8"]
    first, _ = _compare(city, monkeypatch, capsys, *flags)
    indexes = list((city[0] / "cache" / "indexes").glob("hnsw-sq8-*.faiss"))
    assert len(indexes) == 1  # both splits search the same tiles
    stamp = indexes[0].stat().st_mtime_ns
    again, _ = _compare(city, monkeypatch, capsys, *flags)
    assert indexes[0].stat().st_mtime_ns == stamp  # read back, not rebuilt
    assert first["evidence"] == again["evidence"]
    assert {e["database"] for e in first["evidence"].values()} == {"all"}


def test_descriptors_from_a_file_need_no_images(tmp_path, monkeypatch, capsys):
    """``--descriptors``: no image is read, so a map delivered as descriptors
    alone (no image files) runs; without them the missing images are named."""
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "root"))
    root = write_line_dataset(tmp_path / "line")
    ds = load_dataset(root)
    rng = np.random.default_rng(0)
    aerial = rng.normal(size=(len(ds.aerial("alt50_pitch-50")), 8))
    ground = aerial[ds.aerial("alt50_pitch-50").positions(ds.drive.aerial_id)]
    sets = Descriptors(ground + 0.1, aerial, {"name": "given"})
    path = sets.save(tmp_path / "given.npz")
    shutil.rmtree(root / "ground")
    shutil.rmtree(root / "aerial")
    flags = ["--methods", "dr,pf:capf", "--runs", "1", "-q"]
    common = ["compare", "--dataset", str(root), *flags]
    given = ["--descriptors", str(path)]
    assert main([*common, *given, "--out", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "results.json").is_file()
    capsys.readouterr()
    assert main([*common, "--out", str(tmp_path / "b")]) == 2
    assert "image file not found" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_a_custom_smoother_is_scored_on_its_track(city, monkeypatch, capsys):
    """A smoother registered from Python answers by ``track()`` at the end
    (``answers_at_end``), not by its per-step dead reckoning: it scores
    exactly what the built-in ``smoother:fix`` scores."""

    def build(cfg, amap, rng, step_s):
        return FactorGraphLocalizer.from_config(cfg.graph, "smoother", step_s, cfg.ppf)

    methods.register("my-smoother", build, timed=True)
    _, out = _compare(
        city, monkeypatch, capsys, "--methods", "dr,smoother:fix,my-smoother"
    )
    blocks = read_errors_csv(out / "errors.csv")
    for (split, method, run), blk in blocks.items():
        if method == "my-smoother":
            ours, theirs = blk, blocks[(split, "smoother:fix", run)]
            np.testing.assert_allclose(ours["ex"], theirs["ex"], atol=1e-9)
            dr = blocks[(split, "dr", run)]
            assert not np.allclose(ours["ex"], dr["ex"])
