"""The vectorised table reader gives what the cell-by-cell one gives, and
leaves every table it cannot take as it is to the one that names the fault."""

import numpy as np
import pytest

from cvgraph.data import tables
from cvgraph.data.tables import read_table, write_table
from cvgraph.errors import CvgraphError

COLUMNS = {"id": int, "x": float, "variant": str}


def _both(path):
    header = tables._header(path, COLUMNS, {})
    return (
        tables._read_vectorised(path, header, COLUMNS),
        tables._read_cell_by_cell(path, header, COLUMNS),
    )


def test_the_vectorised_reader_gives_the_cell_by_cell_values(tmp_path):
    rng = np.random.default_rng(0)
    n = 5000
    path = tmp_path / "t.csv"
    write_table(
        path,
        {
            "id": rng.integers(-(10**12), 10**12, n),
            "x": rng.normal(0, 1e3, n) * 10.0 ** rng.integers(-8, 8, n),
            "variant": rng.choice(["alt50_pitch-50", "a b", "ü"], n),
        },
        float_format="%.17g",
    )
    fast, slow = _both(path)
    for name in COLUMNS:
        assert fast[name].dtype == slow[name].dtype
        np.testing.assert_array_equal(fast[name], slow[name])


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("1,nan,a", "non-finite value nan"),
        ("1,1e400,a", "non-finite value 1e400"),
        ("1,abc,a", "not a number"),
        ("1.5,2,a", "not an integer"),
        ("1,2", "2 fields, header has 3"),
        ("1,2,", "empty"),
    ],
)
def test_a_table_the_vectorised_pass_refuses_is_named_cell_by_cell(
    tmp_path, monkeypatch, row, message
):
    monkeypatch.setattr(tables, "VECTORISED_BYTES", 0)  # every table vectorised
    path = tmp_path / "t.csv"
    path.write_text(f"id,x,variant\n0,1.0,a\n{row}\n")
    header = tables._header(path, COLUMNS, {})
    assert tables._read_vectorised(path, header, COLUMNS) is None
    with pytest.raises(CvgraphError, match=rf"t\.csv line 3.*{message}"):
        read_table(path, COLUMNS)


def test_what_the_format_allows_is_read_either_way(tmp_path, monkeypatch):
    monkeypatch.setattr(tables, "VECTORISED_BYTES", 0)
    path = tmp_path / "t.csv"
    path.write_text("id, x ,variant\n 3.0 , 1_000 , a \n\n4,2.5,b\n")
    got = read_table(path, COLUMNS)  # padded, 3.0 as an integer, a blank line
    assert got["id"].tolist() == [3, 4] and got["x"].tolist() == [1000.0, 2.5]
    assert got["variant"].tolist() == ["a", "b"]
