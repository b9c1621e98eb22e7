import json

import h5py
import numpy as np
import pytest
from scipy.io import savemat

from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import descriptors_from_file, import_descriptors
from cvgraph.descriptors.store import Descriptors, load_descriptors
from cvgraph.errors import CvgraphError


@pytest.fixture
def env(tiny, tmp_path, monkeypatch):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "root"))
    resolved = resolve(str(tiny), load_config())
    return resolved, resolved.load(), tmp_path


def _arrays(d=5, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(3, d)).astype(np.float32), rng.normal(size=(3, d)).astype(
        np.float32
    )


def test_each_file_type_imports(env):
    resolved, ds, tmp = env
    g, a = _arrays()
    np.save(tmp / "g.npy", g)
    np.save(tmp / "a.npy", a)
    np.savez(tmp / "d.npz", ground=g, aerial=a)
    with h5py.File(tmp / "d.h5", "w") as f:
        f["ground"], f["aerial"] = g, a
    savemat(tmp / "cvm.mat", {"grd_global_descriptor": g, "sat_global_descriptor": a})
    with h5py.File(tmp / "v73.mat", "w") as f:  # MATLAB v7.3: HDF5, column-major
        f["grd_global_descriptor"], f["sat_global_descriptor"] = g.T, a.T
    for name, extra in [
        ("g.npy", tmp / "a.npy"),
        ("d.npz", None),
        ("d.h5", None),
        ("cvm.mat", None),
        ("v73.mat", None),
    ]:
        d, where = import_descriptors(resolved, ds, tmp / name, extra)
        np.testing.assert_array_equal(d.ground, g)
        np.testing.assert_array_equal(d.aerial, a)
        np.testing.assert_array_equal(load_descriptors(where).ground, g)


@pytest.mark.parametrize(
    ("ground", "aerial", "message"),
    [
        (
            np.zeros((4, 5), np.float32),
            np.zeros((3, 5), np.float32),
            "4 ground descriptors",
        ),
        (
            np.zeros((3, 5), np.float32),
            np.zeros((2, 5), np.float32),
            "2 aerial descriptors",
        ),
        (
            np.zeros((3, 5), np.float32),
            np.zeros((3, 6), np.float32),
            "dimension 5 != aerial 6",
        ),
        (np.zeros((3, 5), np.int64), np.zeros((3, 5), np.float32), "not floats"),
        (np.zeros(3, np.float32), np.zeros((3, 5), np.float32), "must be 2-D"),
        (
            np.array([[0, 0], [np.nan, 0], [0, 0]], np.float32),
            np.zeros((3, 2), np.float32),
            "ground descriptor row 1 is not finite",
        ),
    ],
)
def test_bad_descriptors_are_refused_clearly(env, ground, aerial, message):
    resolved, ds, tmp = env
    np.savez(tmp / "bad.npz", ground=ground, aerial=aerial)
    with pytest.raises(CvgraphError, match=message):
        import_descriptors(resolved, ds, tmp / "bad.npz")


def test_missing_keys_and_files_are_named(env):
    resolved, ds, tmp = env
    np.savez(tmp / "odd.npz", foo=np.zeros((3, 2)))
    with pytest.raises(CvgraphError, match=r"no ground descriptors.*found foo"):
        import_descriptors(resolved, ds, tmp / "odd.npz")
    with pytest.raises(CvgraphError, match="file not found"):
        import_descriptors(resolved, ds, tmp / "nope.npz")
    np.save(tmp / "only.npy", np.zeros((3, 2), np.float32))
    with pytest.raises(CvgraphError, match="give --aerial"):
        import_descriptors(resolved, ds, tmp / "only.npy")


def test_a_saved_set_round_trips(env):
    resolved, ds, tmp = env
    g, a = _arrays(seed=3)
    path = Descriptors(g, a, {"name": "x"}).save(tmp / "set.npz")
    back = descriptors_from_file(resolved, ds, path)
    np.testing.assert_array_equal(back.aerial, a)
    assert back.model == {"name": "x"}


def test_a_models_data_key_follows_the_images_not_only_the_poses(tmp_path):
    import dataclasses

    from testdata import TINY_CITY

    from cvgraph.data.registry import Resolved
    from cvgraph.data.synthcity.make import ensure_synthcity
    from cvgraph.descriptors.pipeline import dataset_key

    def key(cfg, fovs=(120,)):
        root = ensure_synthcity(cfg, list(fovs), [(50.0, -50.0)], tmp_path)
        return dataset_key(
            Resolved("synthcity", ("test",), root, "fov120", "alt50_pitch-50")
        )

    small = key(TINY_CITY)
    # Same poses, larger ground images: another model.
    assert key(dataclasses.replace(TINY_CITY, ground_height_px=24)) != small
    # Another variant beside the selected ones changes nothing.
    assert key(TINY_CITY, fovs=(120, 90)) == small


def test_other_cities_add_every_pose_of_cities_with_their_own_seeds(
    tmp_path, monkeypatch
):
    from testdata import TINY_CITY

    from cvgraph.config import TrainConfig
    from cvgraph.data import load_dataset
    from cvgraph.data.registry import Resolved
    from cvgraph.data.synthcity.make import ensure_synthcity
    from cvgraph.descriptors.pipeline import other_city_pairs

    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path))
    root = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], tmp_path)
    ds = load_dataset(root)
    resolved = Resolved("synthcity", ("test",), root, "fov120", "alt50_pitch-50")
    assert other_city_pairs(resolved, ds, TrainConfig()) == []
    cfg = TrainConfig(other_cities=2, other_city_extra_poses=30)
    parts = other_city_pairs(resolved, ds, cfg)
    # Each city: its whole drive, then its extra poses.
    assert [len(p) for p in parts] == [TINY_CITY.drive_poses, 30] * 2
    assert parts[0].ground.shape[1:] == (16, 32, 3)
    assert not np.array_equal(parts[0].aerial, parts[2].aerial)
    # Each city lies east of the last, at least a kilometre away, so that no
    # place of one passes for a place of another.
    east = ds.aerial("alt50_pitch-50").xy[:, 0].max()
    for drive, extra in (parts[0:2], parts[2:4]):
        xs = np.concatenate([drive.xy[:, 0], extra.xy[:, 0]])
        assert xs.min() >= east + 1000.0 - 1e-6
        east = xs.max()
    for p in parts:
        assert np.linalg.norm(p.xy - p.pose_xy, axis=1).max() < 50.0
    # Deterministic: the same cities again.
    again = other_city_pairs(resolved, ds, cfg)
    np.testing.assert_array_equal(again[2].aerial, parts[2].aerial)
    # Only synthcity's own data can be extended.
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["source"] = None
    (root / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CvgraphError, match="other_cities"):
        other_city_pairs(resolved, load_dataset(root), cfg)


def test_a_large_aerial_set_is_stored_apart_and_memory_mapped(tmp_path, monkeypatch):
    import cvgraph_pf as pf
    from cvgraph.descriptors import store

    monkeypatch.setattr(store, "LARGE_AERIAL", 10)
    rng = np.random.default_rng(0)
    aerial = rng.normal(size=(40, 8)).astype(np.float16)
    d = Descriptors(rng.normal(size=(5, 8)).astype(np.float32), aerial, {"name": "x"})
    path = d.save(tmp_path / "set.npz")
    assert store.aerial_file(path).is_file()
    back = load_descriptors(path)
    assert isinstance(back.aerial, np.memmap) and back.aerial.dtype == np.float16
    assert not back.aerial.flags.writeable and back.model == {"name": "x"}
    np.testing.assert_array_equal(back.aerial, aerial)
    amap = pf.AerialMap(rng.uniform(0, 9, (40, 2)), back.aerial)
    assert np.shares_memory(amap.descriptors, back.aerial)  # in place, not loaded
    store.aerial_file(path).unlink()
    with pytest.raises(CvgraphError, match=r"aerial descriptors .* are missing"):
        load_descriptors(path)
