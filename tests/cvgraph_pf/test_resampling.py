import numpy as np
import pytest

from cvgraph_pf import CvgraphError, ess, get_resampler
from cvgraph_pf.resampling import RESAMPLERS, residual, stratified, sus, systematic


def _weight_cases(rng, n_cases):
    for i in range(n_cases):
        m = int(rng.choice([1, 2, 7, 50, 200]))
        alpha = float(rng.choice([0.05, 1.0, 20.0]))
        w = rng.dirichlet(np.full(m, alpha))
        if m > 2 and i % 3 == 0:
            w[rng.integers(m)] = 0.0  # a dead particle
            w /= w.sum()
        yield w


def test_sus_copies_are_floor_or_ceil_of_m_times_w():
    rng = np.random.default_rng(0)
    for w in _weight_cases(rng, 3000):
        m = w.size
        counts = np.bincount(sus(w, rng), minlength=m)
        expected = m * w
        assert counts.sum() == m
        assert (counts >= np.floor(expected - 1e-9)).all()
        assert (counts <= np.ceil(expected + 1e-9)).all()


def test_systematic_is_sus():
    w = np.array([0.1, 0.5, 0.4])
    a = sus(w, np.random.default_rng(3))
    b = systematic(w, np.random.default_rng(3))
    assert (a == b).all()


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_every_scheme_is_unbiased(name):
    # E[copies_i] = M w_i. The multinomial standard error bounds every scheme's.
    rng = np.random.default_rng(1)
    w = np.array([0.002, 0.05, 0.148, 0.3, 0.0, 0.5])
    m, draws = w.size, 4000
    counts = np.zeros(m)
    for _ in range(draws):
        counts += np.bincount(get_resampler(name)(w, rng), minlength=m)
    mean = counts / draws
    se = np.sqrt(m * w * (1 - w) / draws)
    assert np.all(np.abs(mean - m * w) <= 5 * se + 1e-12)
    assert counts[4] == 0  # a zero-weight particle is never drawn


def test_residual_keeps_the_deterministic_copies():
    rng = np.random.default_rng(2)
    for w in _weight_cases(rng, 500):
        counts = np.bincount(residual(w, rng), minlength=w.size)
        assert (counts >= np.floor(w.size * w - 1e-9)).all()
        assert counts.sum() == w.size


def test_stratified_stays_within_one_of_the_expectation():
    rng = np.random.default_rng(3)
    for w in _weight_cases(rng, 500):
        counts = np.bincount(stratified(w, rng), minlength=w.size)
        assert (np.abs(counts - w.size * w) < 2).all()


class _AlmostOne:
    """A generator stand-in whose uniform draws are the largest float below 1."""

    def random(self, size=None):
        top = np.nextafter(1.0, 0.0)
        return top if size is None else np.full(size, top)


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_round_off_never_overruns_the_last_particle(name):
    # cumsum([0.1] * 10) ends at 0.9999999999999999 and (u + 9) / 10 rounds to 1.0:
    # without the guards the last pointer would index particle 10 of 0..9.
    w = np.full(10, 0.1)
    idx = get_resampler(name)(w, _AlmostOne())
    assert idx.max() == 9 and idx.min() >= 0


def test_n_other_than_m():
    idx = sus(np.array([0.25, 0.75]), np.random.default_rng(0), n=8)
    assert np.bincount(idx).tolist() == [2, 6]


def test_ess():
    assert ess(np.ones(50)) == pytest.approx(50.0)
    assert ess(np.array([0.0, 3.0, 0.0])) == pytest.approx(1.0)
    assert ess(np.array([1.0, 1.0, 2.0])) == pytest.approx(1 / (0.25**2 * 2 + 0.5**2))


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        (np.array([0.5, np.nan]), "finite"),
        (np.array([0.5, -0.1]), "≥ 0"),
        (np.zeros(3), "all weights are zero"),
        (np.ones((2, 2)), "1-D"),
    ],
)
def test_bad_weights_are_named(weights, message):
    with pytest.raises(CvgraphError, match=message):
        sus(weights, np.random.default_rng(0))
    with pytest.raises(CvgraphError, match=message):
        ess(weights)


def test_unknown_resampler_lists_the_known_ones():
    with pytest.raises(CvgraphError, match=r"unknown 'bogus'.*sus, systematic"):
        get_resampler("bogus")


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_weights_near_the_float_limit_resample_as_their_proportions(name):
    huge = np.array([1e308, 1e308, 5e307])  # their sum overflows to inf
    rng = np.random.default_rng(0)
    idx = RESAMPLERS[name](huge, rng, 5000)
    counts = np.bincount(idx, minlength=3) / 5000
    np.testing.assert_allclose(counts, [0.4, 0.4, 0.2], atol=0.03)
    assert ess(huge) == pytest.approx(1 / (0.4**2 + 0.4**2 + 0.2**2))
    # SUS gives each particle the floor or ceiling of n·w: here exactly 2, 2, 1.
    assert sus(huge, np.random.default_rng(1), 5).tolist() == [0, 0, 1, 1, 2]


def test_sus_rows_gives_each_row_what_sus_gives_it():
    from cvgraph_pf.resampling import sus_rows

    rng = np.random.default_rng(3)
    w = rng.dirichlet(np.full(200, 0.3), size=6)
    w[2, :150] = 0.0  # dead particles
    w[4] = np.exp(rng.normal(0, 30, 200) - 30)  # unnormalised, tiny
    got = sus_rows(w, [np.random.default_rng(s) for s in range(6)])
    want = [sus(row, np.random.default_rng(s)) for s, row in enumerate(w)]
    np.testing.assert_array_equal(got, np.stack(want))
    huge = np.array([[1e308, 1e308, 5e307], [1.0, 1.0, 0.5]])  # row 0 overflows
    got = sus_rows(huge, [np.random.default_rng(1), np.random.default_rng(1)])
    assert got.tolist() == [[0, 1, 2], [0, 1, 2]]


def test_compiled_sus_is_numpys_sus(monkeypatch):
    """The compiled SUS (a merge into the running sums) picks what numpy's
    cumsum and searchsorted pick, index for index, lone and by rows, on weights
    with dead particles, ties at the strides and sums far from 1."""
    from cvgraph_pf import resampling
    from cvgraph_pf.resampling import sus_rows

    if resampling.compiled(resampling._sus_kernel) is None:
        pytest.skip("numba is not installed: numpy's path is the only one")
    rng = np.random.default_rng(8)
    cases = list(_weight_cases(rng, 400))
    cases += [np.full(8, 0.125), np.r_[np.zeros(5), 1.0, np.zeros(4)]]
    rows = np.exp(rng.normal(0, 30, (5, 200)) - 30)
    got = [sus(w, np.random.default_rng(s)) for s, w in enumerate(cases)]
    got_n = [sus(w, np.random.default_rng(s), 13) for s, w in enumerate(cases)]
    got_rows = sus_rows(rows, [np.random.default_rng(s) for s in range(5)])
    monkeypatch.setattr(resampling, "compiled", lambda kernel: None)
    for s, w in enumerate(cases):
        np.testing.assert_array_equal(got[s], sus(w, np.random.default_rng(s)))
        np.testing.assert_array_equal(got_n[s], sus(w, np.random.default_rng(s), 13))
    want = sus_rows(rows, [np.random.default_rng(s) for s in range(5)])
    np.testing.assert_array_equal(got_rows, want)
