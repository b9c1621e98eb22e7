import dataclasses

import numpy as np
import pytest
import torch
from safetensors.torch import load_file
from testdata import TINY_CITY

from cvgraph.config import TrainConfig
from cvgraph.data import load_dataset
from cvgraph.data.synthcity.make import ensure_synthcity
from cvgraph.descriptors import train as train_mod
from cvgraph.descriptors.batches import BatchDraw, NearbyAerial
from cvgraph.descriptors.pairs import Pairs, load_pairs, training_pairs
from cvgraph.descriptors.recall import ranks_of_true_pairs, recall_at
from cvgraph.descriptors.train import embed, load_model, train
from cvgraph.errors import CvgraphError


def _toy_pairs(n=32, seed=0):
    """Pairs whose ground and aerial images share a random colour pattern."""
    rng = np.random.default_rng(seed)
    code = rng.integers(0, 256, (n, 4, 8, 3), dtype=np.uint8)
    ground = np.repeat(np.repeat(code, 8, 1), 8, 2)[:, :32, :64]
    aerial = np.repeat(np.repeat(code[:, :, :4], 16, 1), 16, 2)[:, :64, :64]
    xy = np.c_[np.arange(n) * 100.0, np.zeros(n)]
    return Pairs(ground, aerial, xy, xy)


def _cfg(**kw):
    base = dict(
        preset="tiny",
        epochs=60,
        batch_size=16,
        lr=3e-3,
        kmeans_init=False,
        augment=False,
        val_poses=0,
        threads=1,
    )
    return TrainConfig(**{**base, **kw})


def test_a_tiny_model_overfits_a_tiny_dataset(tmp_path):
    pairs = _toy_pairs()
    meta = train(pairs, None, _cfg(), tmp_path, progress=False)
    model = load_model(tmp_path)
    g, a = embed(model, pairs.ground, "ground"), embed(model, pairs.aerial, "aerial")
    ranks = ranks_of_true_pairs(g, a, np.arange(len(a)))
    assert (ranks == 0).all()  # recall@1 = 1.0
    assert meta["history"][-1]["loss"] < 0.2 * meta["history"][0]["loss"]


def test_training_is_deterministic(tmp_path):
    pairs = _toy_pairs(seed=1)
    train(pairs, None, _cfg(epochs=2), tmp_path / "a", progress=False)
    train(pairs, None, _cfg(epochs=2), tmp_path / "b", progress=False)
    wa = load_file(str(tmp_path / "a" / "model.safetensors"))
    wb = load_file(str(tmp_path / "b" / "model.safetensors"))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_an_interrupted_training_resumes_where_it_stopped(tmp_path, monkeypatch):
    pairs = _toy_pairs(seed=2)
    val = pairs.take(np.arange(8))
    cfg = _cfg(epochs=4)
    train(pairs, val, cfg, tmp_path / "whole", progress=False)

    real, calls = train_mod.validation_recall, {"n": 0}

    def dies_after_two(model, v):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(model, v)

    monkeypatch.setattr(train_mod, "validation_recall", dies_after_two)
    with pytest.raises(KeyboardInterrupt):
        train(pairs, val, cfg, tmp_path / "cut", progress=False)
    assert (tmp_path / "cut" / "checkpoint.pt").exists()
    monkeypatch.setattr(train_mod, "validation_recall", real)
    meta = train(pairs, val, cfg, tmp_path / "cut", progress=False)
    assert [h["epoch"] for h in meta["history"]] == [1, 2, 3, 4]
    wa = load_file(str(tmp_path / "whole" / "model.safetensors"))
    wb = load_file(str(tmp_path / "cut" / "model.safetensors"))
    assert all(torch.allclose(wa[k], wb[k]) for k in wa)


def test_a_training_out_of_time_saves_no_model_and_resumes_to_the_same_one(
    tmp_path,
):
    pairs = _toy_pairs(seed=3)
    train(pairs, None, _cfg(epochs=3), tmp_path / "whole", progress=False)
    # A zero budget runs out after every epoch: each call trains one more.
    cut = _cfg(epochs=3, time_budget_s=0.0)
    for done in (1, 2):
        with pytest.raises(CvgraphError, match=f"after epoch {done} of 3"):
            train(pairs, None, cut, tmp_path / "cut", progress=False)
        assert not (tmp_path / "cut" / "model.json").exists()
        assert not (tmp_path / "cut" / "model.safetensors").exists()
        assert (tmp_path / "cut" / "checkpoint.pt").exists()
    meta = train(pairs, None, cut, tmp_path / "cut", progress=False)
    assert [h["epoch"] for h in meta["history"]] == [1, 2, 3]
    wa = load_file(str(tmp_path / "whole" / "model.safetensors"))
    wb = load_file(str(tmp_path / "cut" / "model.safetensors"))
    assert all(torch.allclose(wa[k], wb[k]) for k in wa)


def test_the_time_budget_is_not_part_of_a_models_identity():
    assert train_mod.run_hash(_cfg(time_budget_s=1.0), "d") == train_mod.run_hash(
        _cfg(time_budget_s=None), "d"
    )
    assert train_mod.run_hash(_cfg(epochs=3), "d") != train_mod.run_hash(
        _cfg(epochs=4), "d"
    )


def test_neighbour_positives_are_drawn_among_the_aerial_images_near_a_pose():
    # Geotags at 0, 6, 30 and 3 m on one street, the poses beside them 1 m
    # off; the fourth camera faces the other way, and one turned 20° counts.
    xy = np.array([[0.0, 0.0], [6.0, 0.0], [30.0, 0.0], [3.0, 0.0]])
    yaw = np.array([0.1, 0.1 + np.deg2rad(20), 0.1, 0.1 + np.pi])
    blank = np.zeros((4, 1, 1, 3), np.uint8)
    pairs = Pairs(blank, blank, xy, xy + np.array([1.0, 0.0]), yaw)
    near = NearbyAerial(pairs, 8.0)
    # Pose 0 at 1 m sees geotags 0, 6 (and 3, facing away); pose 1 at 7 m the
    # same; pose 2 at 31 m only its own; pose 3 at 4 m only its own heading.
    assert near.count.tolist() == [2, 2, 1, 1]
    gen = torch.Generator().manual_seed(0)
    drawn = np.stack([near.draw(np.arange(4), gen) for _ in range(4000)])
    assert set(drawn[:, 0]) == {0, 1} and set(drawn[:, 1]) == {0, 1}
    assert (drawn[:, 2] == 2).all() and (drawn[:, 3] == 3).all()
    # Uniform among the two: 2000 ± 4σ (σ = √(4000/4) ≈ 32).
    assert abs((drawn[:, 0] == 1).sum() - 2000) < 130
    with pytest.raises(CvgraphError, match="positive_radius"):
        NearbyAerial(pairs, -1.0)
    with pytest.raises(CvgraphError, match="headings"):
        NearbyAerial(Pairs(blank, blank, xy, xy), 8.0)


def test_linear_weights_draw_a_neighbour_by_one_minus_its_distance_over_the_radius():
    # The case above: pose 0 (at 1 m) has its own geotag (weight 1) and geotag
    # 1, 5 m off: 1 - 5/8 = 0.375, drawn 0.375 / 1.375 = 0.273 of the time;
    # pose 1 (at 7 m) has geotag 0, 7 m off: 0.125 / 1.125 = 0.111.
    xy = np.array([[0.0, 0.0], [6.0, 0.0], [30.0, 0.0], [3.0, 0.0]])
    yaw = np.array([0.1, 0.1 + np.deg2rad(20), 0.1, 0.1 + np.pi])
    blank = np.zeros((4, 1, 1, 3), np.uint8)
    pairs = Pairs(blank, blank, xy, xy + np.array([1.0, 0.0]), yaw)
    near = NearbyAerial(pairs, 8.0, "linear")
    gen = torch.Generator().manual_seed(0)
    drawn = np.stack([near.draw(np.arange(4), gen) for _ in range(4000)])
    assert set(drawn[:, 0]) == {0, 1} and set(drawn[:, 1]) == {0, 1}
    assert (drawn[:, 2] == 2).all() and (drawn[:, 3] == 3).all()
    # 4000 draws, ± 4σ: σ = √(4000 · 0.273 · 0.727) ≈ 28 and √(4000 · 0.111 ·
    # 0.889) ≈ 20.
    assert abs((drawn[:, 0] == 1).sum() - 4000 * 0.375 / 1.375) < 113
    assert abs((drawn[:, 1] == 0).sum() - 4000 * 0.125 / 1.125) < 80
    with pytest.raises(CvgraphError, match="positive_weight"):
        NearbyAerial(pairs, 8.0, "gaussian")


def test_street_negatives_join_a_batch_from_the_ring_past_the_same_place_rule():
    # One street, every camera facing along it; the same-place rule's 10 m
    # and no neighbour positives: the ring runs 20-70 m from a pose.
    xy = np.array([[0.0, 0], [5, 0], [30, 0], [50, 0], [140, 0], [175, 0], [999, 0]])
    blank = np.zeros((len(xy), 1, 1, 3), np.uint8)
    pairs = Pairs(blank, blank, xy, xy.copy(), np.zeros(len(xy)))
    draw = BatchDraw(pairs, _cfg(batch_size=4, street_negatives=0.25))
    gen = torch.Generator().manual_seed(0)
    seen = set()
    for _ in range(200):
        idx, aidx, same = draw(np.array([0, 4, 1, 5]), gen)
        assert idx[:3].tolist() == [0, 4, 1] and (aidx == idx).all()
        seen.add(int(idx[3]))
        # Pose 1 lies 5 m from geotag 0: the only off-diagonal same place.
        off = same & ~torch.eye(4, dtype=torch.bool)
        assert off.nonzero().tolist() == [[0, 2], [2, 0]]
    assert seen == {2, 3}  # 30 and 50 m from pose 0; 5 m is too near, 140 too far
    # A pose with nothing in its ring gets its own pair (the rule masks it).
    idx, _, same = draw(np.array([6, 4, 1, 5]), gen)
    assert idx[3] == 6 and same[0, 3] and same[3, 0]
    with pytest.raises(CvgraphError, match="street_negatives"):
        BatchDraw(pairs, _cfg(street_negatives=0.8))
    with pytest.raises(CvgraphError, match="positive_weight"):
        BatchDraw(pairs, _cfg(positive_weight="linear"))


def test_mined_negatives_are_the_nearest_far_off_descriptors_and_join_the_tail():
    # Five pairs on a line; pair 0's ground descriptor lies nearest aerial 1
    # (20 m off: too near to count), then aerial 3 (300 m), then 4, then 2.
    xy = np.array([[0.0, 0], [20, 0], [150, 0], [300, 0], [450, 0]])
    blank = np.zeros((len(xy), 1, 1, 3), np.uint8)
    pairs = Pairs(blank, blank, xy, xy.copy(), np.zeros(len(xy)))
    unit = lambda a: a / np.linalg.norm(a, axis=1, keepdims=True)  # noqa: E731
    angle = np.deg2rad([0, 5, 80, 20, 40])
    aerial = unit(np.c_[np.cos(angle), np.sin(angle)]).astype(np.float32)
    ground = aerial.copy()
    cfg = _cfg(batch_size=4, mined_negatives=0.25)
    draw = BatchDraw(pairs, cfg)
    gen = torch.Generator().manual_seed(0)
    # Before mining (the first epoch) the batch is drawn as without it.
    idx, aidx, same = draw(np.array([0, 2, 3, 4]), gen)
    assert idx.tolist() == [0, 2, 3, 4] and (aidx == idx).all()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("cvgraph.descriptors.batches.MINED_PER_PAIR", 2)
        draw.mine(ground, aerial)
    # Pair 0: aerial 1 is 20 m off; of the rest, 3 (15° off) and 4 (35°).
    assert sorted(draw.confusers[0].tolist()) == [3, 4]
    # Pair 1 (20 m): 3 and 4 too (5 at 15° and 35°, 2 at 75°).
    assert sorted(draw.confusers[1].tolist()) == [3, 4]
    seen = set()
    for _ in range(100):
        idx, aidx, same = draw(np.array([0, 2, 1, 2]), gen)
        assert idx[:3].tolist() == [0, 2, 1] and (aidx == idx).all()
        seen.add(int(idx[3]))
        # Pose 1 lies 20 m from geotag 0, past the 10 m rule: no same place.
        assert not (same & ~torch.eye(4, dtype=torch.bool)).any()
    assert seen == {3, 4}
    with pytest.raises(CvgraphError, match="mined_negatives"):
        BatchDraw(pairs, _cfg(mined_negatives=0.3, street_negatives=0.25))
    assert train_mod.run_hash(cfg, "d") != train_mod.run_hash(_cfg(batch_size=4), "d")


def test_training_with_mined_negatives_is_deterministic(tmp_path):
    pairs = _toy_pairs(n=16, seed=2)
    cfg = _cfg(epochs=2, batch_size=8, mined_negatives=0.25)
    train(pairs, None, cfg, tmp_path / "a", progress=False)
    train(pairs, None, cfg, tmp_path / "b", progress=False)
    wa = load_file(str(tmp_path / "a" / "model.safetensors"))
    wb = load_file(str(tmp_path / "b" / "model.safetensors"))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_neighbour_positives_when_on_are_part_of_a_models_identity():
    assert train_mod.run_hash(_cfg(positive_radius=15.0), "d") != train_mod.run_hash(
        _cfg(), "d"
    )
    assert train_mod.run_hash(_cfg(street_negatives=0.25), "d") != train_mod.run_hash(
        _cfg(), "d"
    )
    linear = _cfg(positive_radius=15.0, positive_weight="linear")
    assert train_mod.run_hash(linear, "d") != train_mod.run_hash(
        _cfg(positive_radius=15.0), "d"
    )
    # Off, it leaves every earlier model's identity as it was: the shipped
    # networks' names, made before it, still match (test_shipped.py).


def test_a_preset_of_another_shape_is_another_model(monkeypatch):
    before = train_mod.run_hash(_cfg(), "d")
    tiny = train_mod.PRESETS["tiny"]
    wider = dataclasses.replace(tiny, dim=2 * tiny.dim)
    monkeypatch.setitem(train_mod.PRESETS, "tiny", wider)
    assert train_mod.run_hash(_cfg(), "d") != before


def test_training_on_a_tiny_city_beats_chance(tmp_path):
    # The prototype's recipe: a small city, 15 epochs, tiny preset. A 420 m city
    # has too few streets to learn unseen ones from, so its test poses are
    # interleaved with the training ones (the full-size, unseen-street figures
    # are benchmarks/evidence_study.py's).
    cfg = dataclasses.replace(
        TINY_CITY,
        drive_poses=400,
        test_poses=120,
        extra_poses=400,
        split="interleaved",
    )
    root = ensure_synthcity(cfg, [360], [(50.0, -90.0)], tmp_path)
    ds = load_dataset(root)
    pairs = training_pairs(ds, "pano", "alt50_pitch-90")
    assert pairs.yaw.shape == (len(pairs),)  # the headings neighbour positives need
    assert pairs.take(np.arange(3)).yaw.shape == (3,)
    meta = train(
        pairs,
        None,
        _cfg(
            epochs=15, batch_size=32, lr=1e-3, kmeans_init=True, augment=True, threads=2
        ),
        tmp_path / "model",
        panorama=True,
        top_down=True,
        progress=False,
    )
    test = load_pairs(ds, ds.split("test"), "pano", "alt50_pitch-90")
    model = load_model(tmp_path / "model")
    g, a = embed(model, test.ground, "ground"), embed(model, test.aerial, "aerial")
    ranks = ranks_of_true_pairs(g, a, np.arange(len(a)))
    assert recall_at(ranks, len(a), 10.0) > 0.3  # chance is 0.1
    assert meta["history"][-1]["loss"] < meta["history"][0]["loss"] / 5
