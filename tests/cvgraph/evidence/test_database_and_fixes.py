"""The database each split is localised against, and fix accuracy by hand."""

from types import SimpleNamespace

import numpy as np
import pytest
from testdata import write_line_dataset

from cvgraph.config import load_config
from cvgraph.data import load_dataset
from cvgraph.errors import CvgraphError
from cvgraph.evidence.accuracy import FixErrors, bad_runs, fix_errors, summarise
from cvgraph.evidence.database import database_rows, true_pairs
from cvgraph.evidence.recall import split_recall
from cvgraph.evidence.report import split_inputs
from cvgraph.evidence.steps import DriveEvidence
from cvgraph_pf import AerialMap

VARIANT = "alt50_pitch-50"


@pytest.fixture
def line(tmp_path):
    return load_dataset(write_line_dataset(tmp_path / "line"))


def _descriptors(ds, rng):
    """Random unit descriptors in which every test query is closest to a
    *training* drive image, so a database holding those would retrieve them."""
    n_aerial = len(ds.aerial(VARIANT))
    aerial = rng.normal(size=(n_aerial, 8)).astype(np.float32)
    aerial /= np.linalg.norm(aerial, axis=1, keepdims=True)
    ground = aerial[: len(ds.drive)].copy()
    test = np.flatnonzero(ds.drive.split == "test")
    ground[test] = aerial[test - len(test)]  # the look of a training image
    return SimpleNamespace(ground=ground, aerial=aerial)


def test_by_default_a_test_query_never_retrieves_a_training_image(line):
    cfg = load_config()
    assert cfg.evidence.database == "split"
    desc = _descriptors(line, np.random.default_rng(0))
    inputs = split_inputs(line, "test", VARIANT, desc, cfg.evidence)
    train_xy = {tuple(p) for p in line.split("train").xy}
    test_xy = {tuple(p) for p in line.split("test").xy}
    assert {tuple(p) for p in inputs.aerial_map.xy} == test_xy
    for t in range(len(inputs.evidence)):
        idx, _ = inputs.evidence[t].top_k(len(inputs.aerial_map))
        assert not {tuple(p) for p in inputs.aerial_map.xy[idx]} & train_xy
    # The wider databases do hold the training images, and retrieve them first.
    drive = split_inputs(
        line,
        "test",
        VARIANT,
        desc,
        load_config(None, ["evidence.database=drive"]).evidence,
    )
    idx, _ = drive.evidence[0].top_k(1)
    assert tuple(drive.aerial_map.xy[idx[0]]) in train_xy


def test_each_database_holds_what_its_name_says(line):
    aerial = line.aerial(VARIANT)
    ids = lambda rows: sorted(aerial.ids[rows].tolist())  # noqa: E731
    assert ids(database_rows(line, "test", VARIANT, "split")) == list(range(112, 118))
    assert ids(database_rows(line, "complete", VARIANT, "split")) == list(
        range(100, 118)
    )
    assert ids(database_rows(line, "test", VARIANT, "drive")) == list(range(100, 118))
    assert ids(database_rows(line, "test", VARIANT, "drive+extra")) == list(
        range(100, 122)
    )
    # Each query's true pair, as an index into its database.
    pairs = true_pairs(line, "test", VARIANT, "drive")
    assert aerial.ids[
        database_rows(line, "test", VARIANT, "drive")[pairs]
    ].tolist() == [112, 113, 114, 115, 116, 117]
    with pytest.raises(CvgraphError, match=r"evidence\.database"):
        database_rows(line, "test", VARIANT, "everything")


def test_recall_is_measured_on_the_same_database(line):
    desc = _descriptors(line, np.random.default_rng(1))
    # On its own images every test query's pair is its nearest image ...
    own = split_recall(line, "test", VARIANT, desc, "split")
    assert own["n_aerial"] == 6 and own["recall_top1pct"] < 1.0
    # ... not so against the drive, where a training image is closer still.
    drive = split_recall(line, "test", VARIANT, desc, "drive")
    assert drive["n_aerial"] == 18 and drive["database"] == "drive"


def _arc_map(n=30, spacing=10.0):
    """Images on a line whose descriptors lie on an arc: descriptor distance
    grows with the distance between geotags, so top-3 of image m is m−1, m, m+1."""
    angle = np.arange(n) * np.pi / 40
    desc = np.c_[np.cos(angle), np.sin(angle)].astype(np.float32)
    xy = np.c_[spacing * np.arange(n), np.zeros(n)]
    return AerialMap(xy, desc), desc


def test_fix_accuracy_on_a_hand_made_drive():
    amap, desc = _arc_map()
    truth = np.c_[10.0 * (np.arange(10) + 5), np.zeros(10)]
    looks_like = [5, 6, 7, 25, 26, 10, 11, 12, 15, 14]  # steps 3, 4, 8 are wrong
    ev = DriveEvidence(amap, desc[looks_like], k_max=10)
    errors = fix_errors(ev, truth, k=3, bandwidth=15.0)
    np.testing.assert_allclose(
        errors.fix, [0, 0, 0, 170, 170, 0, 0, 0, 20, 0], atol=1e-4
    )
    np.testing.assert_allclose(errors.top1, errors.fix, atol=1e-4)
    assert (errors.support == 3).all()
    acc = summarise(errors)
    assert acc.n_queries == 10
    assert acc.fix_within_10m == pytest.approx(0.7)
    assert acc.fix_within_25m == pytest.approx(0.8)  # seven at 0 m, one at 20 m
    assert acc.fix_within_50m == pytest.approx(0.8)
    assert acc.top1_within_25m == pytest.approx(0.8)
    assert acc.median_fix_error == pytest.approx(0.0, abs=1e-4)
    assert acc.longest_bad_run == 2 and acc.mean_bad_run == pytest.approx(2.0)


def test_a_query_without_a_fix_counts_in_the_runs_not_in_the_shares():
    fix = np.array([30.0, np.nan, 40.0, 5.0, 60.0, 5.0])
    errors = FixErrors(fix, fix, np.zeros((6, 2)), np.ones(6, int))
    acc = summarise(errors)
    assert acc.n_queries == 5
    assert acc.fix_within_25m == pytest.approx(2 / 5)
    assert acc.longest_bad_run == 3  # 30, no fix, 40
    assert acc.mean_bad_run == pytest.approx(2.0)  # runs of 3 and 1
    assert bad_runs(np.array([True, True, False, True])).tolist() == [2, 1]
    assert bad_runs(np.zeros(4, bool)).size == 0


def test_the_all_database_is_every_aerial_image_paired_or_not(tmp_path):
    from cvgraph.evidence.database import split_map

    ds = load_dataset(write_line_dataset(tmp_path / "line"))
    n = len(ds.aerial("alt50_pitch-50"))
    rows = database_rows(ds, "test", "alt50_pitch-50", "all")
    np.testing.assert_array_equal(rows, np.arange(n))
    desc = SimpleNamespace(aerial=np.eye(n, 4, dtype=np.float32))
    amap = split_map(ds, "test", "alt50_pitch-50", desc, "all")
    assert len(amap) == n > len(database_rows(ds, "test", "alt50_pitch-50", "split"))
    pairs = true_pairs(ds, "test", "alt50_pitch-50", "all")
    np.testing.assert_array_equal(
        rows[pairs], ds.aerial("alt50_pitch-50").positions(ds.split("test").aerial_id)
    )
