import dataclasses
import hashlib

import numpy as np
import pytest
from scipy.spatial import cKDTree
from testdata import TINY_CITY

from cvgraph.config import SynthCityConfig
from cvgraph.data import load_dataset
from cvgraph.data.synthcity.city import BUILDING, MARKING, PLAZA, ROAD, build_city
from cvgraph.data.synthcity.make import ensure_synthcity, plan
from cvgraph.errors import CvgraphError
from cvgraph.io import leftovers


def _tree_hash(root):
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


@pytest.fixture(scope="module")
def tiny_city(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    path = ensure_synthcity(
        TINY_CITY, [120, 360], [(110.0, -90.0), (50.0, -50.0)], root
    )
    return path


def test_same_config_and_seed_give_identical_bytes(tiny_city, tmp_path):
    again = ensure_synthcity(
        TINY_CITY, [120, 360], [(110.0, -90.0), (50.0, -50.0)], tmp_path
    )
    assert _tree_hash(tiny_city) == _tree_hash(again)
    other = ensure_synthcity(
        SynthCityConfig(**{**TINY_CITY.__dict__, "seed": 1}),
        [120],
        [(50.0, -50.0)],
        tmp_path,
    )
    assert (other / "poses.csv").read_bytes() != (tiny_city / "poses.csv").read_bytes()


def test_the_render_threads_change_no_byte(tiny_city, tmp_path, monkeypatch):
    serial = lambda fn, items: [fn(x) for x in items]  # noqa: E731
    monkeypatch.setattr("cvgraph.data.synthcity.make.thread_map", serial)
    one = ensure_synthcity(
        TINY_CITY, [120, 360], [(110.0, -90.0), (50.0, -50.0)], tmp_path
    )
    assert _tree_hash(tiny_city) == _tree_hash(one)


def test_generated_dataset_loads_with_the_protocol_counts(tiny_city):
    ds = load_dataset(tiny_city)
    assert len(ds.drive) == 200 and len(ds.split("test")) == 60
    assert len(ds.split("train")) == 140 and len(ds.extra) == 60
    assert set(ds.ground_variants) == {"fov120", "pano"}
    assert set(ds.aerial_variants) == {"alt50_pitch-50", "alt110_pitch-90"}
    assert (
        ds.ground_variants["pano"]["width"] == 4 * ds.ground_variants["fov120"]["width"]
    )
    aerial = ds.aerial("alt50_pitch-50")
    assert len(aerial) == 260
    # Geotags carry the pairing noise: |noise| averages 4.58 m for σ = 3.65 m.
    offset = np.linalg.norm(
        aerial.xy[aerial.positions(ds.drive.aerial_id)] - ds.drive.xy, axis=1
    )
    assert 3.0 < offset.mean() < 6.5
    # The test stretch is the last, continuous part of the drive.
    assert (ds.drive.split[-60:] == "test").all()


def test_adding_a_variant_keeps_what_was_there(tiny_city):
    before = (tiny_city / "ground" / "fov120" / "000007.png").read_bytes()
    ensure_synthcity(TINY_CITY, [90], [], tiny_city.parent.parent)
    ds = load_dataset(tiny_city)
    assert "fov90" in ds.ground_variants
    assert (tiny_city / "ground" / "fov120" / "000007.png").read_bytes() == before


@pytest.mark.parametrize("style", ["varied", "grid"])
def test_the_papers_drive_protocol_on_the_default_city(style):
    cfg = dataclasses.replace(SynthCityConfig(), style=style)
    layout, drive, (city_rng, _) = plan(cfg)
    city = build_city(layout, cfg.size_m, city_rng, cfg.roof_matches_facade)
    assert 1500 < np.hypot(city.size, city.size) < 1600  # the paper's ≈ 1545 m
    assert 0.2 < (city.kind == BUILDING).mean() < 0.6
    route = drive.route
    assert len(route.t) == 2546
    assert (drive.split == "train").sum() == 1679 and (
        drive.split == "test"
    ).sum() == 867
    step = np.linalg.norm(np.diff(route.xy, axis=0), axis=1)
    assert step.min() >= 0.4 and step.max() <= 3.0
    speed = step * cfg.image_rate
    assert 5.0 < speed.mean() < 13.0  # m/s, a city car
    assert np.median(speed) > 9.0  # slowing down only for the bends
    ix = np.clip(route.xy.astype(int), 0, city.size - 1)
    assert np.isin(city.kind[ix[:, 1], ix[:, 0]], [ROAD, MARKING]).mean() > 0.99
    # The test stretch drives streets the training part never drives: only at
    # crossings do the two come close.
    test, train = route.xy[drive.split == "test"], route.xy[drive.split == "train"]
    near = cKDTree(train).query(test)[0] < 8.0
    assert near.mean() < 0.1
    # Extra training poses stay away from every test pose.
    assert cKDTree(test).query(drive.extra.xy)[0].min() >= cfg.extra_min_distance
    assert len(drive.extra.t) == cfg.extra_poses


@pytest.mark.parametrize(("seed", "square"), [(2, False), (11, True)])
def test_the_land_beyond_the_outer_streets_is_never_the_paved_square(seed, square):
    # Generator 3 paved the rim block of these two seeds (seed 2: 87 000 m²
    # along the western edge, whose test fixes then slid along it); now the
    # square is an inland park block, or there is none.
    cfg = dataclasses.replace(SynthCityConfig(), seed=seed)
    layout, _, (city_rng, _) = plan(cfg)
    kind = build_city(layout, cfg.size_m, city_rng, cfg.roof_matches_facade).kind
    rim = np.r_[kind[0], kind[-1], kind[:, 0], kind[:, -1]]
    assert not (rim == PLAZA).any()
    assert (kind == PLAZA).any() == square


def _assert_drivable(route, rate, seed):
    """A car could drive it: no reversal, no turn over 25° in one image step
    (slow right turns on the inner lane reach 21°), lateral acceleration
    (speed × turn rate) under 0.5 g."""
    move = np.diff(route.xy, axis=0)
    length = np.linalg.norm(move, axis=1)
    cos = (move[1:] * move[:-1]).sum(1) / (length[1:] * length[:-1])
    assert cos.min() > np.cos(np.radians(25.0)), seed
    turn = np.abs(np.diff(np.unwrap(route.yaw)))
    speed = length * rate
    assert np.degrees(turn.max()) < 25.0, seed
    assert (speed * turn * rate).max() < 0.5 * 9.81, seed


@pytest.mark.parametrize("style", ["varied", "grid"])
def test_every_seed_yields_the_papers_drive(style):
    # Generation only (streets and drives, no maps, no images), 60 seeds.
    for seed in range(60):
        cfg = dataclasses.replace(SynthCityConfig(), seed=seed, style=style)
        _, drive, _ = plan(cfg)
        assert len(drive.route.t) == cfg.drive_poses, seed
        assert (drive.split == "test").sum() == cfg.test_poses, seed
        assert len(drive.extra.t) == cfg.extra_poses, seed
        step = np.linalg.norm(np.diff(drive.route.xy, axis=0), axis=1)
        assert step.max() <= 3.0, seed
        _assert_drivable(drive.route, cfg.image_rate, seed)
        test = drive.route.xy[drive.split == "test"]
        train = drive.route.xy[drive.split == "train"]
        assert (cKDTree(train).query(test)[0] < 8.0).mean() < 0.15, seed


def test_an_unknown_style_is_named_in_the_error():
    cfg = dataclasses.replace(SynthCityConfig(), style="gothic")
    with pytest.raises(CvgraphError, match=r"synthcity\.style"):
        plan(cfg)


def test_interleaved_split_alternates_two_train_one_test():
    cfg = SynthCityConfig(
        **{**TINY_CITY.__dict__, "split": "interleaved", "interleave_block": 20}
    )
    _, drive, _ = plan(cfg)
    blocks = drive.split.reshape(-1, 20)[:, 0].tolist()
    assert blocks[:6] == ["train", "train", "test"] * 2
    assert (drive.split.reshape(-1, 20) == drive.split.reshape(-1, 20)[:, :1]).all()


def test_velocity_and_imu_agree_with_the_poses(tiny_city):
    ds = load_dataset(tiny_city)
    drive = ds.drive
    # Velocity integrates to the displacement between poses (trapezoid rule).
    dt = np.diff(drive.t)[:, None]
    moved = 0.5 * (drive.velocity[1:] + drive.velocity[:-1]) * dt
    np.testing.assert_allclose(moved, drive.displacements(), atol=0.15)
    imu = drive.imu
    assert np.allclose(np.diff(imu.t), 0.01)
    assert abs(imu.acc[:, 2].mean() - 9.81) < 0.2
    # Integrated gyro z follows the heading change (bias 0.002 rad/s, 40 s).
    heading = np.unwrap(np.arctan2(drive.velocity[:, 1], drive.velocity[:, 0]))
    turned = np.sum(imu.gyro[:, 2]) * 0.01
    assert abs(turned - (heading[-1] - heading[0])) < 0.5


def test_an_interrupted_generation_leaves_nothing_half_written(tmp_path, monkeypatch):
    import cv2

    from cvgraph.data.synthcity import make

    calls = {"n": 0}
    real = cv2.imwrite

    def dying(path, img):
        calls["n"] += 1
        if calls["n"] > 30:
            raise KeyboardInterrupt
        return real(path, img)

    monkeypatch.setattr(make.cv2, "imwrite", dying)
    with pytest.raises(KeyboardInterrupt):
        ensure_synthcity(TINY_CITY, [120], [], tmp_path)
    target = tmp_path / "synthcity" / make.config_hash(TINY_CITY)
    # The base files landed whole; the half-rendered variant is not visible.
    ds = load_dataset(target)
    assert ds.ground_variants == {}
    assert not (target / "ground" / "fov120").exists()
    assert not leftovers(target / "ground")  # the interrupted writer cleaned up
    # A writer killed outright (kill -9) leaves its temporary: the next run,
    # holding the lock, removes it.
    (target / "ground" / ".fov120.999-1.tmp").mkdir()
    (target.parent / f".{target.name}.999-1.tmp").mkdir()
    # Another city's base being written beside it, under that city's lock,
    # is not this run's to remove.
    (target.parent / ".0123456789ab.998-1.tmp").mkdir()
    monkeypatch.setattr(make.cv2, "imwrite", real)
    ensure_synthcity(TINY_CITY, [120], [], tmp_path)
    assert "fov120" in load_dataset(target).ground_variants
    assert not leftovers(target / "ground")
    assert leftovers(target.parent) == [target.parent / ".0123456789ab.998-1.tmp"]


def test_the_aerial_ray_marcher_on_a_hand_made_block():
    from cvgraph.data.synthcity.render import march

    height = np.zeros((40, 40), np.float32)
    height[10:20, 20:30] = 30.0  # a 30 m block: x 20–30 m, y 10–20 m
    cam = np.array([5.5, 15.5, 50.0])
    # (east, north, down per horizontal metre)
    rays = np.array(
        [
            [1.0, 0.0, -1.0],  # over the west face (35.5 m there), onto the roof
            [1.0, 0.0, -2.5],  # meets the west face 14.5 m away, 13.75 m up
            [0.0, 1.0, -5.0],  # north: the ground 10 m away, y = 25.5 m
            [1.0, 0.0, 0.2],  # up: nothing
            [0.0, 0.0, -1.0],  # straight down
        ]
    )
    kind, ix, iy, z, along, normal = march(height, cam, rays)
    assert kind.tolist() == [0, 1, 0, 2, 0]
    # The roof: the ray is down to 30 m 20 m east, at x = 25.5 m.
    assert (ix[0], iy[0], z[0]) == (25, 15, 30.0)
    # The west face of cell x = 20, facing west (−x), 15.5 m along it.
    assert (ix[1], iy[1]) == (20, 15)
    assert z[1] == pytest.approx(13.75)
    assert along[1] == pytest.approx(15.5) and normal[1] == pytest.approx(np.pi)
    assert (ix[2], iy[2], z[2]) == (5, 25, 0.0)
    assert (ix[4], iy[4], z[4]) == (5, 15, 0.0)


def test_each_capture_keeps_its_own_exposure():
    from cvgraph.data.synthcity.make import exposed

    img = np.full((4, 6, 3), 100, np.uint8)
    assert exposed(img, 0.0, [0, 1, 5]) is img
    a, b = exposed(img, 0.2, [0, 1, 5]), exposed(img, 0.2, [0, 1, 6])
    np.testing.assert_array_equal(a, exposed(img, 0.2, [0, 1, 5]))  # reproducible
    assert not np.array_equal(a, b)  # another capture, another exposure
    gain = a[0, 0].astype(float) / 100
    assert (
        (gain > 0.8 * (1 - 0.2 / 3) - 0.01) & (gain < 1.2 * (1 + 0.2 / 3) + 0.01)
    ).all()
    assert (a == a[0, 0]).all()  # one gain per channel for the whole image


def test_rim_plots_cut_the_land_beyond_the_outer_streets_one_plot_per_junction():
    import cv2

    from cvgraph.data.synthcity.streets import StreetGraph
    from cvgraph.data.synthcity.varied import _rim_blocks, _rim_cuts

    # A ring of four streets, 6 m wide, with a junction at each corner of a
    # 100 m map: the land outside the ring is one block, the inside another.
    corners = np.array([[30.0, 30.0], [70.0, 30.0], [70.0, 70.0], [30.0, 70.0]])
    ends = [(0, 1), (1, 2), (2, 3), (3, 0)]
    lines = [np.linspace(corners[a], corners[b], 41) for a, b in ends]
    graph = StreetGraph(corners, ends, lines, np.full(4, 6.0))
    road = np.zeros((100, 100), np.uint8)
    for line in lines:
        cv2.polylines(road, [line.astype(np.int32)], False, 1, thickness=6)
    inner = road == 0
    cut = _rim_cuts(graph, inner)
    assert not cut[35:65, 35:65].any()  # the inland block is left whole
    _, blocks = cv2.connectedComponents((inner & ~cut).astype(np.uint8), connectivity=4)
    outside = _rim_blocks(blocks)
    assert len(outside) == 4  # one plot per corner junction
    # Each plot is the part of the rim nearest its own junction.
    r, c = np.nonzero(np.isin(blocks, outside))
    to_corner = np.hypot(c[:, None] - corners[:, 0], r[:, None] - corners[:, 1])
    for k in range(len(corners)):
        near = to_corner[:, k] < to_corner.min(1) + 1e-9
        assert len(np.unique(blocks[r[near], c[near]])) == 1, k


def test_rim_plots_off_leaves_the_manifest_as_generator_4_wrote_it(tiny_city):
    # The networks' dataset keys hash the manifest's source: a setting that
    # is off must not appear there, or every cached network (and the shipped
    # one) would stop serving the city it was trained on.
    import json

    source = json.loads((tiny_city / "manifest.json").read_text())["source"]
    assert "rim_plots" not in source["config"]
    assert SynthCityConfig(**source["config"]) == TINY_CITY


def test_rim_plots_off_keeps_the_cities_and_their_keys():
    from cvgraph.data.synthcity.make import config_hash

    cfg = SynthCityConfig(seed=2)
    on = dataclasses.replace(cfg, rim_plots=True)
    assert config_hash(cfg) == "48be5011f142"  # generator 4's key for seed 2
    assert config_hash(on) != config_hash(cfg)
    layout, _, (rng_off, _) = plan(cfg)
    _, _, (rng_on, _) = plan(on)
    off = build_city(layout, cfg.size_m, rng_off, cfg.roof_matches_facade)
    cut = build_city(layout, cfg.size_m, rng_on, cfg.roof_matches_facade, True)
    # Seed 2's western strip (x < 60 m) was a park along its whole length.
    assert (off.kind[:, :60] == BUILDING).mean() < 0.1
    assert (cut.kind[:, :60] == BUILDING).mean() > 0.3
