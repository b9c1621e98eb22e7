import json

import pytest

from cvgraph.errors import CvgraphError
from cvgraph.io import atomic_dir, atomic_file, read_yaml, write_json


def test_atomic_file_replaces_only_when_the_block_ends(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    with atomic_file(target) as tmp:
        tmp.write_text("new")
        assert not target.exists()
        assert tmp.parent == target.parent and tmp.name.endswith(".tmp")
    assert target.read_text() == "new"
    assert list(target.parent.iterdir()) == [target]


def test_atomic_file_keeps_the_old_file_when_the_block_raises(tmp_path):
    target = tmp_path / "a.json"
    write_json(target, {"v": 1})
    with pytest.raises(RuntimeError), atomic_file(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert json.loads(target.read_text()) == {"v": 1}
    assert list(tmp_path.iterdir()) == [target]


def test_atomic_dir_is_complete_or_absent(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(ValueError), atomic_dir(target) as tmp:
        (tmp / "x").write_text("1")
        raise ValueError
    assert list(tmp_path.iterdir()) == []
    with atomic_dir(target) as tmp:
        (tmp / "x").write_text("1")
    assert (target / "x").read_text() == "1"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_read_yaml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(CvgraphError, match=r"config .*bad.yaml: not valid YAML"):
        read_yaml(bad, "config")
    with pytest.raises(CvgraphError, match=r"missing.yaml: file not found"):
        read_yaml(tmp_path / "missing.yaml")
    with pytest.raises(CvgraphError, match="is a folder"):
        read_yaml(tmp_path)
    (tmp_path / "ok.yaml").write_text("a: 1\n")
    assert read_yaml(tmp_path / "ok.yaml") == {"a": 1}
