import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch
from safetensors.torch import load_file
from testdata import TINY_CITY, TINY_TRAIN

from cvgraph.cli import main
from cvgraph.config import TrainConfig, load_config
from cvgraph.data.synthcity.make import config_hash, ensure_synthcity
from cvgraph.descriptors import pipeline, shipped
from cvgraph.descriptors.train import run_hash
from cvgraph.errors import CvgraphError


def test_the_shipped_network_serves_todays_default_city_and_recipe():
    # A change to the generator or to the training defaults makes the shipped
    # network serve nothing (the first compare trains again, ≈ 10 min): this
    # says so, and that it is time to ship the new default's network.
    names = [p.stem for p in shipped.NETWORKS.glob("*.json")]
    assert names, "no network ships"
    cfg = load_config(None, [])
    default = [n for n in names if n.endswith("-" + run_hash(cfg.train, ""))]
    assert len(default) == 1, (
        f"no shipped network for today's training defaults: {names}"
    )
    entry = shipped.record(default[0])
    assert entry["shipped"]["synthcity_config"] == config_hash(cfg.synthcity)
    for name in names:
        trained = {**shipped.record(name)["train"], "shipped": True}
        assert name.endswith("-" + run_hash(TrainConfig(**trained), ""))
        assert (shipped.NETWORKS / f"{name}.safetensors").stat().st_size < 5e6


def test_compact_keeps_small_tensors_and_halves_large_ones():
    w = {"big": torch.full((65, 64), 0.1), "bn": torch.full((8,), 1e-6)}
    w["steps"] = torch.tensor(7)
    c = shipped.compact(w)
    assert c["big"].dtype == torch.float16 and c["bn"].dtype == torch.float32
    assert c["bn"][0] == pytest.approx(1e-6) and c["steps"].item() == 7


@pytest.fixture
def tiny_ship(tmp_path, monkeypatch):
    """A tiny city, a network trained on it and shipped into a folder of its own,
    and an empty data root to use it from."""
    path = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], tmp_path / "data")
    common = ["--dataset", str(path), "-q", *TINY_TRAIN]
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "trained"))
    assert main(["train", *common]) == 0
    (trained,) = [p for p in (tmp_path / "trained" / "models").iterdir() if p.is_dir()]
    monkeypatch.setattr(shipped, "NETWORKS", tmp_path / "networks")
    shipped.export(trained, {"made": "test"})
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "fresh"))
    return common, trained, tmp_path / "fresh"


def test_a_shipped_network_stands_in_for_training(tiny_ship, monkeypatch, capsys):
    common, trained, fresh = tiny_ship

    def no_training(*a, **k):
        raise AssertionError("trained although a network ships")

    monkeypatch.setattr(pipeline, "_train_model", no_training)
    assert main(["recall", *common, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    installed = fresh / "models" / f"{trained.name}{shipped.SUFFIX}"
    assert out["descriptors"]["model_dir"] == str(installed)
    assert (
        json.loads((installed / "model.json").read_text())["shipped"]["made"] == "test"
    )
    # Its weights are the trained ones rounded as they ship, read as float32.
    mine = load_file(str(installed / "model.safetensors"))
    theirs = shipped.compact(load_file(str(trained / "model.safetensors")))
    for k, v in theirs.items():
        assert mine[k].dtype == (torch.float32 if v.is_floating_point() else v.dtype)
        assert torch.equal(mine[k], v.float() if v.is_floating_point() else v)


def test_train_shipped_false_and_cvgraph_train_train_and_a_local_model_wins(
    tiny_ship, monkeypatch
):
    common, trained, fresh = tiny_ship
    calls = []
    real = pipeline._train_model
    monkeypatch.setattr(
        pipeline, "_train_model", lambda *a, **k: calls.append(1) or real(*a, **k)
    )
    off = [*common, "--set", "train.shipped=false", "--json"]
    assert main(["recall", *off]) == 0
    assert calls == [1]
    local = fresh / "models" / trained.name
    assert (local / "model.json").is_file()
    assert not (fresh / "models" / f"{trained.name}{shipped.SUFFIX}").exists()
    # With a model trained here, the shipped one is not taken even when allowed.
    assert main(["recall", *common, "--json"]) == 0
    assert calls == [1]
    assert not (fresh / "models" / f"{trained.name}{shipped.SUFFIX}").exists()
    # `cvgraph train` on a fresh root trains, whatever ships.
    shutil.rmtree(fresh)
    assert main(["train", *common]) == 0
    assert calls == [1, 1]
    assert np.isfinite(
        load_file(str(local / "model.safetensors"))["fc.weight"].numpy()
    ).all()


def test_the_maintainers_command_ships_the_network_trained_here(tmp_path, monkeypatch):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "root"))
    monkeypatch.setattr(shipped, "NETWORKS", tmp_path / "networks")
    city = [f"synthcity.{k}={v}" for k, v in dataclasses.asdict(TINY_CITY).items()]
    sets = [x for s in city for x in ("--set", s)]
    with pytest.raises(CvgraphError, match="no network trained here"):
        shipped.main([*sets, *TINY_TRAIN])
    assert main(["train", "--dataset", "synthcity", "-q", *sets, *TINY_TRAIN]) == 0
    assert shipped.main([*sets, *TINY_TRAIN, "--made", "here"]) == 0
    (name,) = [p.stem for p in (tmp_path / "networks").glob("*.json")]
    entry = shipped.record(name)["shipped"]
    assert entry["synthcity_config"] == config_hash(TINY_CITY)
    assert entry["made"] == "here" and shipped.available(name)
