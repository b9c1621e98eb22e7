"""The AirSim recorder with the real client against the stand-in server."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import airsim
import cv2
import numpy as np
import pytest
from testdata import TINY_CITY, TINY_TRAIN

from cvgraph.cli import main
from cvgraph.config import load_config
from cvgraph.data.dataset import load_dataset
from cvgraph.data.synthcity.make import ensure_synthcity, plan
from cvgraph.data.tables import write_table
from cvgraph.errors import CvgraphError
from cvgraph.record import frames
from cvgraph.record.recorder import partial_dir, record_airsim
from cvgraph.record.route import heading_along, read_route
from cvgraph.record.settings import airsim_settings
from cvgraph.record.stand_in import StandInAirSim

ROOT = Path(__file__).resolve().parents[3]
# The synthcity the stand-in serves: 300 poses, aerial images exactly at the pose.
CITY = dataclasses.replace(
    TINY_CITY, drive_poses=300, test_poses=100, pairing_sigma=0.0
)
SMALL = [
    "record.ground_width=32",
    "record.ground_height_px=16",
    "record.aerial_px=24",
    "record.ground_height=2.0",  # synthcity's camera height
]


def _record_cli(route, out, port):
    flags = [f"--set={s}" for s in SMALL]
    args = ["--route", str(route), "--out", str(out), "--port", str(port), *flags]
    return main(["record", "airsim", "-q", *args])


def _cfg(port, *more):
    return dataclasses.replace(load_config(overrides=[*SMALL, *more]).record, port=port)


@pytest.fixture(scope="module")
def route_csv(tmp_path_factory):
    """The tiny city's drive as a route: t, x, y and its yaw."""
    _, drive, _ = plan(CITY)
    r = drive.route
    path = tmp_path_factory.mktemp("route") / "route.csv"
    write_table(path, {"t": r.t, "x": r.xy[:, 0], "y": r.xy[:, 1], "yaw": r.yaw})
    return path


@pytest.fixture(scope="module")
def server():
    with StandInAirSim.from_synthcity(CITY, airsim_settings(_cfg(0))) as s:
        yield s


def test_frames_convert_both_ways_and_match_the_client():
    # East in ENU is y in NED; up is −z; heading east (0) is 90° clockwise of north.
    assert frames.enu_to_ned(3.0, 4.0, 2.0) == (4.0, 3.0, -2.0)
    assert frames.ned_to_enu(*frames.enu_to_ned(3.0, 4.0, 2.0)) == (3.0, 4.0, 2.0)
    assert frames.yaw_enu_to_ned(0.0) == pytest.approx(np.pi / 2)
    assert frames.yaw_enu_to_ned(np.pi / 2) == pytest.approx(0.0)
    yaws = np.linspace(-3.1, 3.1, 13)
    np.testing.assert_allclose(
        frames.yaw_ned_to_enu(frames.yaw_enu_to_ned(yaws)), yaws, atol=1e-12
    )
    for pitch, roll, yaw in [(-0.87, 0.0, 1.2), (0.3, -0.2, -2.5), (0.0, 0.0, 3.0)]:
        q = frames.quaternion(pitch, roll, yaw)
        ref = airsim.to_quaternion(pitch, roll, yaw)
        for k in ("w_val", "x_val", "y_val", "z_val"):
            assert q[k] == pytest.approx(getattr(ref, k), abs=1e-12)
        assert frames.euler(q) == pytest.approx((pitch, roll, yaw))
        assert frames.euler(q) == pytest.approx(airsim.to_eularian_angles(ref))


def test_route_heading_and_split_defaults(tmp_path):
    xy = np.array([[0, 0], [1, 0], [2, 0], [2, 0], [2, 1], [2, 2]], float)
    yaw = heading_along(xy)
    assert yaw[0] == 0.0 and yaw[-1] == pytest.approx(np.pi / 2)
    path = tmp_path / "r.csv"
    write_table(path, {"t": np.arange(6.0), "x": xy[:, 0], "y": xy[:, 1]})
    r = read_route(path)
    assert list(r.split) == ["train"] * 4 + ["test"] * 2
    write_table(path, {"t": np.array([0.0, 1, 1]), "x": np.zeros(3), "y": np.zeros(3)})
    with pytest.raises(CvgraphError, match=r"r.csv line 4, column 't'"):
        read_route(path)
    write_table(
        path,
        {"t": np.arange(2.0), "x": np.zeros(2), "y": np.zeros(2), "split": ["a", "b"]},
    )
    with pytest.raises(CvgraphError, match=r"line 2, column 'split': 'a'"):
        read_route(path)


def test_no_server_is_one_line_and_writes_nothing(tmp_path, route_csv, capsys):
    out = tmp_path / "rec"
    code = main(
        [
            "record",
            "airsim",
            "--route",
            str(route_csv),
            "--out",
            str(out),
            "--port",
            "9",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "no AirSim server at 127.0.0.1:9" in err and "ComputerVision" in err
    assert not out.exists() and not partial_dir(out).exists()
    assert list(tmp_path.iterdir()) == []


def test_the_recording_is_synthcitys_own_views(tmp_path, route_csv, server):
    """ENU → NED → wire → server → ENU is the identity: the stand-in renders at
    the poses the recorder meant, so the images equal synthcity's."""
    out = tmp_path / "rec"
    rec = record_airsim(route_csv, out, _cfg(server.port), progress=False)
    assert rec.poses == rec.recorded == 300 and rec.poses_per_s > 0
    ds = load_dataset(out)
    assert (ds.split("train").t.size, ds.split("test").t.size) == (200, 100)
    ref = ensure_synthcity(CITY, [120], [(50.0, -50.0)], tmp_path / "data")
    for i in (0, 137, 299):
        for sub in (f"ground/fov120/{i:06d}.png", f"aerial/alt50_pitch-50/{i:06d}.png"):
            np.testing.assert_array_equal(
                cv2.imread(str(out / sub)), cv2.imread(str(ref / sub)), err_msg=sub
            )
    settings = json.loads((out / "settings.json").read_text())
    assert settings["SimMode"] == "ComputerVision"
    cams = settings["Vehicles"]["cvgraph"]["Cameras"]
    assert cams["aerial"]["CaptureSettings"][0]["Width"] == 24
    assert cams["aerial"]["Pitch"] == -50.0
    assert ds.drive.imu is not None and ds.drive.velocity is not None
    assert not partial_dir(out).exists()
    with pytest.raises(CvgraphError, match="already holds a recording"):
        record_airsim(route_csv, out, _cfg(server.port), progress=False)


def test_a_crashed_simulator_keeps_the_partial_and_the_rerun_completes(
    tmp_path, route_csv
):
    cfg = _cfg(0)
    city_server = StandInAirSim.from_synthcity(
        CITY, airsim_settings(cfg), fail_after=90
    )
    out = tmp_path / "rec"
    with city_server, pytest.raises(CvgraphError, match="same command to continue"):
        record_airsim(route_csv, out, _cfg(city_server.port), progress=False)
    work = partial_dir(out)
    assert len(list((work / "ground" / "fov120").glob("*.png"))) == 45
    assert not out.exists()
    with StandInAirSim.from_synthcity(CITY, airsim_settings(cfg)) as s:
        with pytest.raises(CvgraphError, match="interrupted recording with another"):
            record_airsim(route_csv, out, _cfg(s.port, "record.altitude=70"), False)
        rec = record_airsim(route_csv, out, _cfg(s.port), progress=False)
        assert rec.recorded == 255 and s.calls["simGetImages"] == 510
    load_dataset(out)


def test_a_killed_recording_continues_where_it_stopped(tmp_path, route_csv):
    cfg = _cfg(0)
    flags = [f"--set={s}" for s in SMALL]
    out, whole = tmp_path / "rec", tmp_path / "whole"
    with StandInAirSim.from_synthcity(CITY, airsim_settings(cfg), delay_s=0.01) as s:
        cmd = [sys.executable, "-m", "cvgraph", "record", "airsim", "-q"]
        cmd += ["--route", str(route_csv), "--out", str(out), "--port", str(s.port)]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen([*cmd, *flags], env=env, cwd=tmp_path)
        folder = partial_dir(out) / "aerial" / "alt50_pitch-50"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if folder.is_dir() and len(list(folder.glob("*.png"))) >= 40:
                break
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        done = len(list(folder.glob("*.png")))
        assert 40 <= done < 300 and not out.exists()
        assert _record_cli(route_csv, out, s.port) == 0
        record_airsim(route_csv, whole, _cfg(s.port), progress=False)
    files = sorted(p.relative_to(whole) for p in whole.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    for rel in files:
        if rel.name not in ("manifest.json",):
            assert (out / rel).read_bytes() == (whole / rel).read_bytes(), rel


def test_compare_runs_every_method_on_a_recording(
    tmp_path, route_csv, server, monkeypatch, capsys
):
    """The CI run of issue 13: a 300-pose route through the stand-in with the
    real client, then ``cvgraph compare --factorial`` on it, found as
    ``airsim_test`` under the data root."""
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path / "root"))
    out = tmp_path / "root" / "airsim"
    assert _record_cli(route_csv, out, server.port) == 0
    capsys.readouterr()
    res = tmp_path / "res"
    code = main(
        [
            "compare",
            "--dataset",
            "airsim_test",
            "--factorial",
            "--runs",
            "2",
            "--out",
            str(res),
            "--json",
            "-q",
            *TINY_TRAIN,
            "--set",
            "filter.n_particles=100",
        ]
    )
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    seen = {(m["method"], m["split"]) for m in result["metrics"]}
    assert len(seen) == 21 and {s for _, s in seen} == {"test"}
    for m in result["metrics"]:
        assert m["n_steps"] == 100 and np.isfinite(m["mean_error"])
    for name in ("results.json", "metrics.csv", "errors.csv"):
        assert (res / name).stat().st_size > 100
    assert (res / "figures" / "error_bands_test.png").stat().st_size > 1000
    tum = list((res / "trajectories").glob("test_*_run1.tum"))
    assert len(tum) == 21


def test_settings_only_writes_the_file_the_flags_describe(tmp_path, capsys):
    path = tmp_path / "settings.json"
    assert (
        main(
            [
                "record",
                "airsim",
                "--settings-only",
                str(path),
                "--fov",
                "90",
                "--pitch",
                "-90",
                "--set",
                "record.aerial_px=512",
            ]
        )
        == 0
    )
    cams = json.loads(path.read_text())["Vehicles"]["cvgraph"]["Cameras"]
    assert cams["ground"]["CaptureSettings"][0]["FOV_Degrees"] == 90
    assert cams["aerial"]["Pitch"] == -90.0
    assert cams["aerial"]["CaptureSettings"][0]["Height"] == 512
    assert main(["record", "airsim", "--route", "r.csv"]) == 2
    assert "give --route ROUTE.csv and --out DIR" in capsys.readouterr().err
