import json
import shutil

import pytest
from testdata import TINY_CITY, write_tiny

from cvgraph.cli import main
from cvgraph.data import load_dataset
from cvgraph.data.synthcity.make import config_hash, ensure_synthcity
from cvgraph.data.verify import SUMS, verify


@pytest.fixture()
def city(tmp_path_factory):
    base = tmp_path_factory.getbasetemp() / "verify-city"
    if not base.exists():
        ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], base)
    copy = tmp_path_factory.mktemp("verify") / "city"
    shutil.copytree(base / "synthcity" / config_hash(TINY_CITY), copy)
    return copy


def test_a_generated_city_verifies_and_sha256sum_agrees(city, capsys):
    assert (city / SUMS).is_file() and (city / "ground" / "fov120" / SUMS).is_file()
    report = verify(load_dataset(city))
    n_images = 2 * (200 + 60)  # ground and aerial, drive and extra poses
    assert report.ok and report.decoded == n_images and not report.unrecorded
    assert report.checked >= n_images + 3  # the images, poses, aerial, geotags …
    assert main(["dataset", "verify", str(city)]) == 0
    assert "match their recorded SHA-256" in capsys.readouterr().out
    line = (city / SUMS).read_text().splitlines()[0]
    assert len(line.split("  ")[0]) == 64  # the sha256sum format


def test_a_png_cut_after_its_header_passes_info_but_not_verify(city, capsys):
    png = city / "ground" / "fov120" / "000007.png"
    png.write_bytes(png.read_bytes()[:40])
    assert main(["dataset", "info", str(city)]) == 0  # the cheap header check
    capsys.readouterr()
    assert main(["dataset", "verify", str(city)]) == 2
    err = capsys.readouterr().err
    assert "000007.png" in err and "SHA-256 differs" in err
    assert len(err.strip().splitlines()) == 1


def test_a_changed_table_is_named(city, capsys):
    poses = city / "poses.csv"
    poses.write_text(poses.read_text().replace("train", "test", 1))
    report = verify(load_dataset(city))
    assert [p.split(":")[0] for p in report.problems] == [str(poses)]


def test_a_hand_made_dataset_is_decoded_and_says_it_has_no_sums(tmp_path, capsys):
    root = write_tiny(tmp_path / "tiny")
    assert main(["dataset", "verify", str(root), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["checked"] == 0 and report["decoded"] == 3 + 3
    assert report["unrecorded"] == [".", "ground/fov120", "aerial/alt50_pitch-50"]
