"""Importers on tiny fixtures in the real layouts (real file names, column
orders), each built here."""

import json

import cv2
import numpy as np
import pytest
import utm
from testdata import TINY_TRAIN

from cvgraph.cli import main
from cvgraph.config import load_config
from cvgraph.data.dataset import load_dataset
from cvgraph.data.importers import read_layout, write_imported
from cvgraph.errors import CvgraphError

DATE, DRIVE = "2011_09_26", "2011_09_26_drive_0001_sync"
ORIGIN = (49.011, 8.416)  # Karlsruhe
FX, WIDTH = 721.5377, 1242.0  # KITTI's P_rect_02 and S_rect_02
KEEP = ["importer.ground_width=null", "importer.aerial_px=null"]


def _png(path, seed, shape):
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    cv2.imwrite(str(path), rng.integers(0, 255, shape, dtype=np.uint8))


def _kitti_motion(n):
    """A drive on a gentle curve at 8 m/s, 10 Hz: local xy, heading, speed."""
    t = np.arange(n) / 10.0
    yaw = 0.3 + 0.02 * t
    v = 8.0
    xy = np.cumsum(np.c_[np.cos(yaw), np.sin(yaw)] * v / 10.0, axis=0)
    return t, xy - xy[0], yaw, v


def write_kitti(root, n=40, drives=(DRIVE,), test_from=28):
    """The KITTI cross-view layout, ``n`` frames per drive."""
    ox, oy, zone, letter = utm.from_latlon(*ORIGIN)
    t, xy, yaw, v = _kitti_motion(n)
    lat, lon = utm.to_latlon(ox + xy[:, 0], oy + xy[:, 1], zone, letter)
    calib = root / "raw_data" / DATE / "calib_cam_to_cam.txt"
    calib.parent.mkdir(parents=True, exist_ok=True)
    p_rect = f"{FX} 0 609.5593 44.85728 0 {FX} 172.854 0.2163791 0 0 1 0.002745884"
    calib.write_text(
        "calib_time: 09-Jan-2012 13:57:47\n"
        f"S_rect_02: {WIDTH:.6e} 3.750000e+02\nP_rect_02: {p_rect}\n"
    )
    lines = {"train_files.txt": [], "test1_files.txt": []}
    for d, drive in enumerate(drives):
        base = root / "raw_data" / DATE / drive
        stamps = []
        for f in range(n):
            oxts = np.zeros(30)
            oxts[:6] = lat[f], lon[f], 110.0, 0.01, -0.02, yaw[f]
            oxts[6], oxts[7], oxts[10] = v * np.sin(yaw[f]), v * np.cos(yaw[f]), 0.0
            oxts[11:14] = 0.1, v * 0.02, 9.81  # ax ay az: forward, centripetal, up
            oxts[17:20] = 0.0, 0.0, 0.02  # wx wy wz
            oxts[23:] = 0.5, 0.1, 4, 10, 5, 5, 6
            (base / "oxts" / "data").mkdir(parents=True, exist_ok=True)
            row = " ".join(f"{x:.12g}" for x in oxts)
            (base / "oxts" / "data" / f"{f:010d}.txt").write_text(row + "\n")
            stamps.append(f"2011-09-26 13:02:{25 + t[f]:09.6f}")
            _png(base / "image_02" / "data" / f"{f:010d}.png", (d, f), (12, 40, 3))
            _png(
                root / "satmap" / DATE / drive / f"{f:010d}.png", (d, f, 1), (16, 16, 3)
            )
            which = "test1_files.txt" if f >= test_from else "train_files.txt"
            extra = " 0.1 -0.2 3.0" if which != "train_files.txt" else ""
            lines[which].append(f"{DATE}/{drive}/{f:010d}.png{extra}")
        (base / "oxts" / "timestamps.txt").write_text("\n".join(stamps) + "\n")
    for name, rows in lines.items():
        (root / name).write_text("\n".join(rows) + "\n")
    return root, xy, yaw, v


def _cfg(*more):
    return load_config(overrides=[*KEEP, *more]).importer


def test_kitti_crossview_is_a_drive_with_gps_velocity_and_imu(tmp_path):
    root, xy, yaw, v = write_kitti(tmp_path / "kitti")
    out = write_imported(
        read_layout("kitti-crossview", root, _cfg()), tmp_path / "k", _cfg()
    )
    ds = load_dataset(out)
    assert len(ds.drive) == 40 and len(ds.split("test")) == 12
    np.testing.assert_allclose(ds.drive.xy, xy, atol=0.01)  # lat/lon to 1e-9°
    np.testing.assert_allclose(ds.drive.yaw, yaw)
    np.testing.assert_allclose(ds.drive.t, np.arange(40) / 10.0, atol=1e-6)
    np.testing.assert_allclose(
        ds.drive.velocity, v * np.c_[np.cos(yaw), np.sin(yaw)], atol=1e-6
    )
    assert ds.drive.imu.acc[0] == pytest.approx([0.1, 0.16, 9.81])
    assert ds.drive.imu.gyro[:, 2] == pytest.approx(np.full(40, 0.02))
    fov = np.degrees(2 * np.arctan(WIDTH / 2 / FX))
    ((name, spec),) = ds.ground_variants.items()
    assert name == f"fov{round(fov)}" and spec["fov_deg"] == pytest.approx(
        fov, abs=0.01
    )
    assert (spec["width"], spec["height"]) == (40, 12)
    a = ds.aerial("satmap")
    np.testing.assert_allclose(a.xy, xy, atol=0.01)
    assert ds.manifest["drive"] is True and ds.manifest["frame"]["origin"][
        "lat"
    ] == pytest.approx(ORIGIN[0])
    src = (out / "sources.csv").read_text().splitlines()
    assert src[1].endswith(f"satmap/{DATE}/{DRIVE}/0000000000.png")


def test_kitti_crossview_resizes_and_runs_compare_with_the_imu_graph(
    tmp_path, monkeypatch, capsys
):
    """The whole chain on an imported drive, found by its bare name."""
    root, *_ = write_kitti(tmp_path / "kitti")
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "data"))
    assert (
        main(
            [
                "dataset",
                "import",
                "kitti-crossview",
                str(root),
                "--out",
                "k1",
                "-q",
                "--set",
                "importer.ground_width=32",
                "--set",
                "importer.aerial_px=12",
            ]
        )
        == 0
    )
    assert "imported 40 poses (a drive)" in capsys.readouterr().out
    ds = load_dataset(tmp_path / "data" / "imports" / "k1")
    spec = next(iter(ds.ground_variants.values()))
    assert (spec["width"], spec["height"]) == (32, 10)  # 40×12 at width 32, aspect kept
    assert main(["dataset", "info", "k1_test"]) == 0
    assert "test 12" in capsys.readouterr().out
    code = main(
        [
            "compare",
            "--dataset",
            "k1",
            "--methods",
            "dr,pf:capf,isam2:fix,imu:fix",
            "--runs",
            "1",
            "--json",
            "-q",
            "--out",
            str(tmp_path / "res"),
            *TINY_TRAIN,
            "--set",
            "train.val_poses=4",
            "--set",
            "train.batch_size=8",
            "--set",
            "filter.n_particles=50",
        ]
    )
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)["metrics"]
    assert {m["method"] for m in metrics} == {"dr", "pf:capf", "isam2:fix", "imu:fix"}
    assert all(np.isfinite(m["mean_error"]) for m in metrics)


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda r: (
                r / "raw_data" / DATE / DRIVE / "oxts" / "data" / "0000000003.txt"
            ).write_text("1 2 3\n"),
            r"0000000003.txt: 3 values, an OXTS line has 30",
        ),
        (
            lambda r: (r / "satmap" / DATE / DRIVE / "0000000005.png").unlink(),
            r"satmap/.*/0000000005.png: file not found",
        ),
        (
            lambda r: (r / "train_files.txt").write_text("2011_09_26/0001.png\n"),
            r"train_files.txt line 1: '2011_09_26/0001.png' is not <date>/<drive>",
        ),
        (
            lambda r: (r / "raw_data" / DATE / "calib_cam_to_cam.txt").write_text(
                "x\n"
            ),
            r"calib_cam_to_cam.txt: no readable P_rect_02",
        ),
    ],
)
def test_malformed_kitti_layouts_fail_in_one_line_writing_nothing(
    tmp_path, damage, message
):
    root, *_ = write_kitti(tmp_path / "kitti", n=8, test_from=6)
    damage(root)
    with pytest.raises(CvgraphError, match=message) as err:
        write_imported(
            read_layout("kitti-crossview", root, _cfg()), tmp_path / "k", _cfg()
        )
    assert "\n" not in str(err.value) and not (tmp_path / "k").exists()


def test_kitti_with_several_drives_asks_which(tmp_path):
    other = "2011_09_26_drive_0002_sync"
    root, *_ = write_kitti(tmp_path / "kitti", n=6, drives=(DRIVE, other), test_from=4)
    with pytest.raises(CvgraphError, match=r"list 2 drives .*importer\.drive"):
        read_layout("kitti-crossview", root, _cfg())
    imp = read_layout("kitti-crossview", root, _cfg(f"importer.drive={other}"))
    assert imp.notes["drive"] == f"{DATE}/{other}" and len(imp.ground_src) == 6


def write_vigor(root, city="NewYork"):
    """VIGOR: 4 panoramas, 6 satellite tiles, same-area train / test splits."""
    sats = [(40.7100 + 0.0005 * k, -74.0100 + 0.0005 * k) for k in range(6)]
    sat_names = [f"satellite_{la:.6f}_{lo:.6f}.png" for la, lo in sats]
    for k, name in enumerate(sat_names):
        _png(root / city / "satellite" / name, (9, k), (20, 20, 3))
    panos = []
    for k in range(4):
        la, lo = sats[k][0] + 0.00002, sats[k][1] - 0.00003
        name = f"pano{k:03d},{la:.6f},{lo:.6f},.jpg"
        path = root / city / "panorama" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), np.full((10, 20, 3), 30 * k, np.uint8))
        panos.append(name)
    splits = root / "splits" / city
    splits.mkdir(parents=True)
    (splits / "satellite_list.txt").write_text("\n".join(sat_names) + "\n")

    def line(k):
        tiles = [k, (k + 1) % 6, (k + 2) % 6, (k + 3) % 6]
        return panos[k] + "".join(f" {sat_names[j]} 1.5 -2.5" for j in tiles)

    (splits / "same_area_balanced_train.txt").write_text(
        f"{line(0)}\n{line(1)}\n{line(2)}\n"
    )
    (splits / "same_area_balanced_test.txt").write_text(f"{line(3)}\n")
    return root, sats


def test_vigor_is_pairs_with_positives_and_semi_positives(
    tmp_path, monkeypatch, capsys
):
    root, _ = write_vigor(tmp_path / "VIGOR")
    out = write_imported(read_layout("vigor", root, _cfg()), tmp_path / "v", _cfg())
    ds = load_dataset(out)
    assert ds.manifest["drive"] is False and len(ds.split("test")) == 1
    a = ds.aerial("satellite")
    assert len(a) == 6 and list(ds.drive.aerial_id) == [0, 1, 2, 3]
    # Each panorama lies a few metres from its positive tile.
    gap = np.linalg.norm(ds.drive.xy - a.xy[ds.drive.aerial_id], axis=1)
    assert (gap < 5).all() and (gap > 1).all()
    semi = (out / "semi_positives.csv").read_text().splitlines()
    assert semi[0] == "id,semi_positive_1,semi_positive_2,semi_positive_3"
    assert semi[4] == "3,4,5,0"
    assert (
        ds.ground_variants["pano"]["width"],
        ds.ground_variants["pano"]["height"],
    ) == (20, 10)
    assert main(["dataset", "info", str(out)]) == 0
    assert "no drive" in capsys.readouterr().out
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "data"))
    assert main(["compare", "--dataset", str(out), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "without a drive (vigor)" in err and len(err.splitlines()) == 1


def test_malformed_vigor_split_names_the_line(tmp_path):
    root, _ = write_vigor(tmp_path / "VIGOR")
    path = root / "splits" / "NewYork" / "same_area_balanced_test.txt"
    path.write_text(path.read_text().rsplit(" ", 3)[0] + "\n")
    with pytest.raises(CvgraphError, match=r"test.txt line 1: 10 fields"):
        read_layout("vigor", root, _cfg())


def write_cvusa(root, n_train=5, n_val=3):
    for split, count, first in (
        ("train-19zl.csv", n_train, 1),
        ("val-19zl.csv", n_val, 100),
    ):
        rows = []
        for k in range(first, first + count):
            _png(root / "bingmap" / "19" / f"{k:07d}.jpg", (k, 0), (30, 30, 3))
            _png(root / "streetview" / "panos" / f"{k:07d}.jpg", (k, 1), (8, 44, 3))
            rows.append(
                f"bingmap/19/{k:07d}.jpg,streetview/panos/{k:07d}.jpg,"
                f"annotations/{k:07d}.png"
            )
        (root / "splits").mkdir(parents=True, exist_ok=True)
        (root / "splits" / split).write_text("\n".join(rows) + "\n")
    return root


def test_cvusa_is_pairs_without_gps(tmp_path):
    root = write_cvusa(tmp_path / "CVUSA")
    out = write_imported(read_layout("cvusa", root, _cfg()), tmp_path / "c", _cfg())
    ds = load_dataset(out)
    assert (len(ds.split("train")), len(ds.split("test"))) == (5, 3)
    assert (
        "no GPS" in ds.manifest["source"]["positions"] and ds.manifest["drive"] is False
    )
    d = np.diff(ds.drive.xy[:, 0])
    assert (d >= 10_000 - 1e-6).all()
    src = (out / "sources.csv").read_text().splitlines()
    assert src[6] == "5,bingmap/19/0000100.jpg,streetview/panos/0000100.jpg"


def test_malformed_cvusa_names_file_and_line(tmp_path):
    root = write_cvusa(tmp_path / "CVUSA")
    (root / "streetview" / "panos" / "0000003.jpg").unlink()
    with pytest.raises(
        CvgraphError, match=r"train-19zl.csv line 3: .*0000003.jpg not found"
    ):
        read_layout("cvusa", root, _cfg())
    (root / "splits" / "val-19zl.csv").write_text("a.jpg,b.jpg\n")
    with pytest.raises(CvgraphError, match="unknown layout"):
        read_layout("cvusa-2", root, _cfg())
