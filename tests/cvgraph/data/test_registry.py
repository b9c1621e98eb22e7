import json

import pytest

from cvgraph.cli import main
from cvgraph.config import load_config
from cvgraph.data.registry import data_root, parse_name, resolve
from cvgraph.errors import CvgraphError


def test_names():
    assert parse_name("synthcity") == ("synthcity", ("complete", "test"))
    assert parse_name("synthcity_train") == ("synthcity", ("train",))
    assert parse_name("airsim_test") == ("airsim", ("test",))
    with pytest.raises(CvgraphError, match="unknown name"):
        parse_name("kitty_test")


def test_data_root_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path))
    assert data_root() == tmp_path


def test_airsim_without_recordings_says_where_and_what(tmp_path, monkeypatch):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path))
    with pytest.raises(CvgraphError) as info:
        resolve("airsim_test", load_config())
    msg = str(info.value)
    assert str(tmp_path / "airsim") in msg
    assert "dataset-format.md" in msg and "synthcity" in msg


def test_a_directory_works_wherever_a_name_does(tiny, capsys):
    assert resolve(str(tiny), load_config()).path == tiny
    assert main(["dataset", "info", str(tiny), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["path"] == str(tiny)
    assert info["splits"] == {"complete": 3, "train": 2, "test": 1}
    assert info["n_aerial"] == {"alt50_pitch-50": 3}
    assert info["variants"] == {"ground": ["fov120"], "aerial": ["alt50_pitch-50"]}


def test_show_writes_a_png(tiny, tmp_path):
    out = tmp_path / "overview.png"
    assert main(["dataset", "show", str(tiny), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_errors_are_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CVGRAPH_DATA", str(tmp_path))
    assert main(["dataset", "info", "airsim_test"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
