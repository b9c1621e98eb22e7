"""Bad input raises CvgraphError with a message that names what is wrong."""

import subprocess
import sys

import numpy as np
import pytest

import cvgraph_pf as pf


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: pf.AerialMap(np.zeros((3, 3)), np.zeros((3, 4))), r"xy.*\(N, 2\)"),
        (lambda: pf.AerialMap(np.zeros((0, 2)), np.zeros((0, 4))), r"N ≥ 1"),
        (lambda: pf.AerialMap(np.zeros((3, 2)), np.zeros((2, 4))), "3 geotags but 2"),
        (lambda: pf.AerialMap(np.zeros((2, 2)), np.zeros((2, 4), int)), "float array"),
        (lambda: pf.AerialMap(np.zeros((2, 2)), np.zeros(4)), r"shape \(N, D\)"),
        (
            lambda: pf.AerialMap(np.zeros((2, 2)), np.array([[0, 1], [np.inf, 0.0]])),
            r"descriptors: non-finite value inf at index \(1, 0\)",
        ),
        (
            lambda: pf.AerialMap([[0, 0], [np.nan, 1]], np.zeros((2, 3))),
            r"xy: non-finite value nan at index \(1, 0\)",
        ),
        (lambda: pf.AerialMap("abc", np.zeros((2, 3))), "expected numbers"),
        (lambda: pf.Gaussian([0, 0, 0], np.eye(2)), r"mean: expected shape \(2,\)"),
        (lambda: pf.Gaussian([0, 0], [[1, 2], [0, 1]]), "not symmetric"),
        (lambda: pf.Gaussian([0, 0], [[1, 2], [2, 1]]), "not positive semi-definite"),
        (lambda: pf.Gaussian([0, np.nan], np.eye(2)), "Gaussian.mean: non-finite"),
        (lambda: pf.Gaussian.isotropic([0, 0], -1.0), "sigma"),
        (lambda: pf.Motion([np.inf, 0], np.eye(2)), "Motion.delta: non-finite"),
        (lambda: pf.Motion([1, 0], np.eye(3)), r"Motion.cov: expected shape \(2, 2\)"),
    ],
)
def test_bad_values_are_named(make, message):
    with pytest.raises(pf.CvgraphError, match=message):
        make()


def test_filter_arguments_are_checked(small_map):
    with pytest.raises(pf.CvgraphError, match="n_particles"):
        pf.ParticleFilter(small_map, pf.CAPF(), n_particles=0)
    with pytest.raises(pf.CvgraphError, match="unknown 'sys'"):
        pf.ParticleFilter(small_map, pf.CAPF(), resampler="sys")
    with pytest.raises(pf.CvgraphError, match="fraction"):
        pf.ParticleFilter(small_map, pf.CAPF(), resample_below_ess=1.5)
    with pytest.raises(pf.CvgraphError, match="rng"):
        pf.ParticleFilter(small_map, pf.CAPF(), rng="seed")
    with pytest.raises(pf.CvgraphError, match="no log_likelihood"):
        pf.ParticleFilter(small_map, object())
    with pytest.raises(pf.CvgraphError, match="must be an AerialMap"):
        pf.ParticleFilter(np.zeros((4, 2)), pf.CAPF())


def test_filter_use_is_checked(small_map):
    filt = pf.ParticleFilter(small_map, pf.CAPF(), n_particles=5, rng=0)
    with pytest.raises(pf.CvgraphError, match="call start"):
        filt.step(None, np.ones(4, np.float32))
    with pytest.raises(pf.CvgraphError, match="prior must be a Gaussian"):
        filt.start(np.zeros(2))
    filt.start(pf.Gaussian.isotropic([0, 0], 1.0))
    with pytest.raises(
        pf.CvgraphError, match=r"descriptor of shape \(4,\), got \(3,\)"
    ):
        filt.step(None, np.ones(3, np.float32))
    with pytest.raises(pf.CvgraphError, match="float descriptor"):
        filt.step(None, np.ones(4, int))
    with pytest.raises(pf.CvgraphError, match="expected a Motion"):
        filt.predict(np.ones(2))
    with pytest.raises(pf.CvgraphError, match="Evidence object"):
        filt.update({"q": 1})
    with pytest.raises(pf.CvgraphError, match=r"expected shape \(5, 2\)"):
        filt.set_particles(np.zeros((4, 2)))
    with pytest.raises(pf.CvgraphError, match="first query has no usable"):
        filt.start_from_query(np.full(4, np.nan, np.float32))


def test_importing_cvgraph_pf_pulls_in_neither_gtsam_nor_torch():
    code = (
        "import sys, cvgraph_pf; "
        "bad = [m for m in ('gtsam', 'torch', 'cvgraph', 'yaml') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_cvgraph_pf_source_imports_nothing_of_cvgraph():
    from pathlib import Path

    root = Path(pf.__file__).parent
    for path in root.glob("*.py"):
        text = path.read_text()
        for banned in (
            "import cvgraph.",
            "from cvgraph ",
            "from cvgraph.",
            "gtsam",
            "torch",
        ):
            assert banned not in text, f"{path.name} mentions {banned!r}"


def test_aerial_map_leaves_the_callers_arrays_alone():
    xy = np.array([[0.0, 0.0], [10.0, 0.0]])
    desc = np.eye(2, dtype=np.float32)
    amap = pf.AerialMap(xy, desc)
    assert xy.flags.writeable and desc.flags.writeable  # never flipped
    xy[0] = 99.0  # the caller's later writes do not reach the map
    desc[0, 0] = 5.0
    assert amap.xy[0].tolist() == [0.0, 0.0] and amap.descriptors[0, 0] == 1.0
    assert amap.nearest(np.array([[1.0, 0.0]]))[0].tolist() == [0]
    assert not amap.xy.flags.writeable and not amap.descriptors.flags.writeable
    frozen = np.eye(2, dtype=np.float32)
    frozen.setflags(write=False)  # read-only (a memory map, say): used in place
    assert pf.AerialMap(xy, frozen).descriptors is frozen
