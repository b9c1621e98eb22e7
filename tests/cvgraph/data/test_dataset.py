import json

import numpy as np
import pytest

from cvgraph.data import load_dataset
from cvgraph.errors import CvgraphError


def _edit(path, old, new):
    path.write_text(path.read_text().replace(old, new, 1))


def test_a_valid_dataset_loads(tiny):
    ds = load_dataset(tiny)
    assert len(ds.drive) == 3 and ds.extra is None
    assert len(ds.split("train")) == 2 and len(ds.split("test")) == 1
    aerial = ds.aerial("alt50_pitch-50")
    np.testing.assert_array_equal(aerial.positions(ds.drive.aerial_id), [0, 1, 2])
    np.testing.assert_allclose(ds.drive.displacements(), [[2, 0], [2, 0]])
    assert ds.drive.image_path("fov120", 2).name == "000002.png"


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda r: (r / "manifest.json").unlink(), r"manifest\.json: file not found"),
        (
            lambda r: _edit(
                r / "manifest.json", '"format_version": 1', '"format_version": 9'
            ),
            "format version 9 is newer",
        ),
        (lambda r: (r / "manifest.json").write_text("{nope"), "not valid JSON"),
        (lambda r: (r / "poses.csv").unlink(), r"poses\.csv: file not found"),
        (lambda r: _edit(r / "poses.csv", "yaw,", ""), r"missing column\(s\) yaw"),
        (
            lambda r: _edit(r / "poses.csv", "aerial_id", "aerial_id,speed"),
            r"unexpected column\(s\) speed",
        ),
        (
            lambda r: _edit(r / "poses.csv", "1,0.200000,2.000000", "1,0.200000,nan"),
            r"poses\.csv line 3, column 'x': non-finite value nan",
        ),
        (
            lambda r: _edit(r / "poses.csv", "1,0.200000,2.000000", "1,0.200000,abc"),
            r"line 3, column 'x': not a number \('abc'\)",
        ),
        (
            lambda r: _edit(r / "poses.csv", "0.400000", "0.100000"),
            r"line 4, column 't': timestamp 0.1 goes back in time",
        ),
        (
            lambda r: _edit(r / "poses.csv", "0.400000", "0.200000"),
            r"line 4, column 't': timestamp 0.2 duplicated",
        ),
        (
            lambda r: _edit(r / "poses.csv", ",test,12", ",test,99"),
            r"column 'aerial_id': 99 is not in aerial\.csv",
        ),
        (
            lambda r: _edit(r / "poses.csv", ",test,", ",val,"),
            "'val' is not train or test",
        ),
        (
            lambda r: _edit(r / "aerial.csv", "alt50_pitch-50\n", "alt70_pitch-50\n"),
            r"variant 'alt70_pitch-50' is not in manifest\.json",
        ),
        (lambda r: (r / "ground/fov120/000001.png").unlink(), "image file not found"),
        (
            lambda r: (r / "ground/fov120/000001.png").write_bytes(b"junk" * 10),
            "not a readable PNG",
        ),
        (
            lambda r: (r / "aerial/alt50_pitch-50/000011.png").write_bytes(
                (r / "ground/fov120/000001.png").read_bytes()
            ),
            "image is 8×4, manifest says 6×6",
        ),
    ],
)
def test_bad_datasets_fail_with_one_line_naming_the_problem(tiny, damage, message):
    damage(tiny)
    with pytest.raises(CvgraphError, match=message) as info:
        load_dataset(tiny)
    assert "\n" not in str(info.value)
    assert str(tiny) in str(info.value)


def test_lat_lon_geotags_become_metres_with_a_recorded_origin(tiny):
    text = (tiny / "poses.csv").read_text().splitlines()
    rows = ["id,t,lat,lon,z,yaw,split,aerial_id"]
    lats = [48.0, 48.0, 48.001]
    lons = [11.0, 11.001, 11.001]
    for line, lat, lon in zip(text[1:], lats, lons, strict=True):
        f = line.split(",")
        rows.append(",".join([f[0], f[1], str(lat), str(lon), *f[4:]]))
    (tiny / "poses.csv").write_text("\n".join(rows) + "\n")
    ds = load_dataset(tiny)
    assert ds.origin["lat"] == 48.0 and ds.origin["utm_zone"] == "32U"
    np.testing.assert_allclose(ds.drive.xy[0], [0, 0], atol=1e-6)
    # 0.001° of longitude at 48° N is 74.5 m; 0.001° of latitude is 111.2 m.
    assert abs(np.linalg.norm(ds.drive.xy[1]) - 74.5) < 0.5
    assert abs(ds.drive.xy[2, 1] - ds.drive.xy[1, 1] - 111.2) < 0.5


def test_manifest_must_be_an_object(tiny):
    (tiny / "manifest.json").write_text(json.dumps([1, 2]))
    with pytest.raises(CvgraphError, match="expected a JSON object"):
        load_dataset(tiny)
