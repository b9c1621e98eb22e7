import json

import numpy as np
import pytest
from testdata import TINY_CITY, TINY_TRAIN

from cvgraph.cli import main
from cvgraph.data.synthcity.make import ensure_synthcity


def test_train_embed_recall_end_to_end(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "root"))
    path = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], tmp_path / "data")
    common = ["--dataset", str(path), "-q", *TINY_TRAIN]
    assert main(["train", *common]) == 0
    assert "model:" in capsys.readouterr().out
    plot = tmp_path / "curve.png"
    assert main(["recall", *common, "--json", "--plot", str(plot)]) == 0
    out = json.loads(capsys.readouterr().out)
    # The test drive against its own 60 aerial images (the paper's protocol),
    # and the curve agrees with the two figures read off it.
    assert out["split"] == "test" and out["n_queries"] == 60 and out["n_aerial"] == 60
    assert out["database"] == "split"
    curve = dict(zip(out["curve"]["percent"], out["curve"]["recall"], strict=True))
    assert curve[1.0] == pytest.approx(out["recall_top1pct"], abs=1e-4)
    assert curve[10.0] == pytest.approx(out["recall_top10pct"], abs=1e-4)
    assert np.all(np.diff(out["curve"]["recall"]) >= 0) and curve[100.0] == 1.0
    assert out["splits"]["complete"]["n_aerial"] == 200
    assert set(out["splits"]) == {"complete", "test"}
    assert 0.0 <= out["recall_top1pct"] <= out["recall_top10pct"] <= 1.0
    assert plot.read_bytes()[:4] == b"\x89PNG"
    # The descriptors were cached: a second run trains nothing and agrees.
    assert main(["recall", *common, "--json", "--plot", str(plot)]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["recall_top10pct"] == out["recall_top10pct"]
    cached = list((tmp_path / "root" / "descriptors").rglob("*.npz"))
    assert len(cached) == 1
    d = np.load(cached[0])
    assert d["ground"].shape == (200, 64) and d["ground"].dtype == np.float32


def test_a_large_map_is_embedded_a_chunk_at_a_time_into_its_memory_map(
    tmp_path, monkeypatch
):
    """Embedding never holds all images: chunks of images go through the
    network, and a large aerial set is written straight into the memory-mapped
    file the set keeps beside it — the same descriptors as in one piece."""
    from cvgraph.descriptors import pairs, pipeline, store, train
    from cvgraph.descriptors.store import load_descriptors

    path = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], tmp_path / "data")
    common = ["--dataset", str(path), "-q", *TINY_TRAIN]
    read_aerial, reads = pairs.read_aerial, []

    def counted(ds, variant, rows=None):
        reads.append(len(rows))
        return read_aerial(ds, variant, rows)

    sets = []
    for name in ("whole", "chunked"):
        monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / name))
        if name == "chunked":
            monkeypatch.setattr(store, "LARGE_AERIAL", 50)
            monkeypatch.setattr(pipeline, "LARGE_AERIAL", 50)
            monkeypatch.setattr(train, "EMBED_CHUNK", 64)
            monkeypatch.setattr(pairs, "read_aerial", counted)
        assert main(["embed", *common]) == 0
        (found,) = (tmp_path / name / "descriptors").rglob("cvmnet-*.npz")
        sets.append((found, load_descriptors(found)))
    (whole_file, whole), (chunked_file, chunked) = sets
    n = len(chunked.aerial)
    chunks = -(-n // 64)
    assert n > 128 and isinstance(chunked.aerial, np.memmap)
    assert reads[-chunks:] == [64] * (chunks - 1) + [n - 64 * (chunks - 1)]
    assert max(reads[:-chunks]) > 64  # (the training before reads its pairs whole)
    assert not store.aerial_file(whole_file).exists()
    assert store.aerial_file(chunked_file).is_file()
    np.testing.assert_allclose(chunked.aerial, whole.aerial, atol=1e-5)
    np.testing.assert_allclose(chunked.ground, whole.ground, atol=1e-5)
