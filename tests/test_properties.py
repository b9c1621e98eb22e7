"""Property-based tests: inputs drawn by hypothesis (derandomized, so CI runs
the same examples every time). Whatever the input, the answer is right or a
one-line CvgraphError naming what was wrong; never a traceback from deep
inside numpy, never a file written."""

import json
import shutil
import string
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from testdata import write_tiny

from cvgraph.config import load_config
from cvgraph.data import load_dataset
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import import_descriptors
from cvgraph.errors import CvgraphError
from cvgraph_pf.resampling import RESAMPLERS, ess

PROPERTY = settings(
    max_examples=300,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


def _one_line(exc: CvgraphError) -> None:
    assert "\n" not in str(exc) and str(exc).strip()


# --- resamplers ----------------------------------------------------------------
weights = st.lists(
    st.floats(min_value=0.0, max_value=1e308, allow_nan=False), min_size=1, max_size=60
)


@PROPERTY
@given(w=weights, name=st.sampled_from(sorted(RESAMPLERS)), seed=st.integers(0, 99))
def test_resamplers_on_any_nonnegative_weights(w, name, seed):
    w = np.array(w)
    rng = np.random.default_rng(seed)
    if not w.any():
        with pytest.raises(CvgraphError, match="all weights are zero") as info:
            RESAMPLERS[name](w, rng)
        _one_line(info.value)
        return
    idx = RESAMPLERS[name](w, rng)
    assert idx.shape == (len(w),) and idx.min() >= 0 and idx.max() < len(w)
    assert (w[idx] > 0).all()  # a particle of zero weight is never drawn
    assert 1.0 - 1e-9 <= ess(w) <= len(w) + 1e-9
    if name == "sus":
        share = w / w.max()
        share = share / share.sum()
        counts = np.bincount(idx, minlength=len(w))
        assert (np.abs(counts - len(w) * share) < 1 + 1e-6).all()


@PROPERTY
@given(
    w=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=8),
    name=st.sampled_from(sorted(RESAMPLERS)),
)
def test_resamplers_refuse_bad_weights_in_one_line(w, name):
    w = np.array(w, dtype=float)
    bad = w.size == 0 or not np.isfinite(w).all() or (w < 0).any() or not w.any()
    if not bad:
        return
    with pytest.raises(CvgraphError) as info:
        RESAMPLERS[name](w, np.random.default_rng(0))
    _one_line(info.value)


# --- config overrides ----------------------------------------------------------
keys = st.sampled_from(
    [
        "filter.n_particles",
        "ppf.k",
        "ppf.sigma_o",
        "ppf.gate",
        "synthcity.style",
        "train.time_budget_s",
        "evidence.database",
        "start.mode",
        "nope",
        "ppf",
        "filter.n_particles.x",
        "",
        "a..b",
    ]
)
values = st.one_of(
    st.text(alphabet=string.printable, max_size=12),
    st.integers().map(str),
    st.floats(allow_nan=True).map(str),
    st.sampled_from(["[1, 2]", "{a: 1}", "null", "true", "[", "'x", "- 1"]),
)


@PROPERTY
@given(key=keys, value=values)
def test_any_override_is_a_config_or_a_one_line_error(key, value):
    try:
        load_config(None, [f"{key}={value}"])
    except CvgraphError as exc:
        _one_line(exc)


@PROPERTY
@given(text=st.text(max_size=30))
def test_any_override_text_at_all(text):
    try:
        load_config(None, [text])
    except CvgraphError as exc:
        _one_line(exc)


# --- the dataset loader --------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("prop") / "tiny")


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


cells = st.one_of(
    st.text(alphabet=string.printable, max_size=8),
    st.sampled_from(["nan", "inf", "-1", "1e400", "", "test", "0x10", '"']),
)


@PROPERTY
@given(
    table=st.sampled_from(["poses.csv", "aerial.csv"]),
    line=st.integers(0, 3),
    column=st.integers(0, 7),
    cell=cells,
    drop_line=st.booleans(),
)
def test_a_mutated_csv_loads_or_fails_in_one_line(
    tiny, tmp_path_factory, table, line, column, cell, drop_line
):
    root = tmp_path_factory.mktemp("m") / "ds"
    shutil.copytree(tiny, root)
    path = root / table
    rows = path.read_text().splitlines()
    line = min(line, len(rows) - 1)
    if drop_line:
        del rows[line]
    else:
        parts = rows[line].split(",")
        parts[min(column, len(parts) - 1)] = cell
        rows[line] = ",".join(parts)
    path.write_text("\n".join(rows) + "\n")
    before = _listing(root)
    try:
        load_dataset(root)
    except CvgraphError as exc:
        _one_line(exc)
    assert _listing(root) == before


manifest_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.text(max_size=4)),
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(st.text(max_size=4), inner, max_size=3),
    ),
    max_leaves=6,
)


@PROPERTY
@given(
    field=st.sampled_from(
        ["format_version", "frame", "ground_variants", "aerial_variants", "name"]
    ),
    value=manifest_values,
)
def test_a_mutated_manifest_loads_or_fails_in_one_line(
    tiny, tmp_path_factory, field, value
):
    root = tmp_path_factory.mktemp("m") / "ds"
    shutil.copytree(tiny, root)
    manifest = json.loads((root / "manifest.json").read_text())
    manifest[field] = value
    (root / "manifest.json").write_text(json.dumps(manifest))
    try:
        load_dataset(root)
    except CvgraphError as exc:
        _one_line(exc)


# --- descriptor import ---------------------------------------------------------
arrays = st.tuples(
    st.sampled_from([(3, 4), (2, 4), (3,), (3, 4, 1), (0, 4), (3, 0)]),
    st.sampled_from([np.float32, np.float64, np.int64, np.bool_]),
    st.sampled_from([None, np.nan, np.inf]),
)


@PROPERTY
@given(
    ground=arrays,
    aerial=arrays,
    keys=st.sampled_from([("ground", "aerial"), ("grd", "sat"), ("x", "y")]),
)
def test_importing_any_arrays_is_checked_and_writes_nothing_bad(
    tiny, tmp_path_factory, monkeypatch, ground, aerial, keys
):
    home = tmp_path_factory.mktemp("imp")
    monkeypatch.setenv("CVGRAPH_DATA", str(home / "root"))

    def make(spec):
        shape, dtype, poison = spec
        a = np.ones(shape, dtype=dtype)
        if poison is not None and a.size and np.issubdtype(a.dtype, np.floating):
            a.flat[0] = poison
        return a

    path = home / "theirs.npz"
    np.savez(path, **{keys[0]: make(ground), keys[1]: make(aerial)})
    resolved = resolve(str(tiny), load_config())
    ds = resolved.load()
    try:
        d, where = import_descriptors(resolved, ds, path)
    except CvgraphError as exc:
        _one_line(exc)
        assert not (home / "root" / "descriptors").exists() or not list(
            (home / "root" / "descriptors").rglob("*.npz")
        )
        return
    assert d.ground.shape == (3, 4) and d.aerial.shape == (3, 4)
    assert np.isfinite(d.ground).all() and np.isfinite(d.aerial).all()
    assert where.is_file()
