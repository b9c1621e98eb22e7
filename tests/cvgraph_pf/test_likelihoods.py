import numpy as np
import pytest

from cvgraph_pf import (
    CAPF,
    PPF,
    AerialMap,
    CvgraphError,
    DescriptorEvidence,
    ParticleFilter,
)


@pytest.fixture
def three_plus_outlier():
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [500.0, 500.0]])
    desc = np.array(
        [[1.0, 0.0, 0.0], [0.9, 0.1, 0.0], [0.8, 0.2, 0.0], [0.0, 0.0, 1.0]]
    )
    return AerialMap(xy, desc)


def test_ppf_weights_are_the_papers_gaussian(three_plus_outlier):
    amap = three_plus_outlier
    sigma_o = np.array([[3.0, 1.0], [1.0, 2.0]])
    ppf = PPF(k=4, sigma_o=sigma_o, bandwidth=10.0)
    particles = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, -1.0], [-4.0, 6.0]])
    pf = ParticleFilter(amap, ppf, n_particles=4, rng=0)
    pf.set_particles(particles)
    q = np.array([1.0, 0.05, 0.0])
    pf.update(q)

    z = np.array([2.0, 2.0]) / 3.0  # mean of the three clustered geotags
    r = z - particles
    expected = np.exp(-0.5 * np.einsum("ij,jk,ik->i", r, np.linalg.inv(sigma_o), r))
    np.testing.assert_allclose(pf.weights, expected / expected.sum(), rtol=1e-12)
    np.testing.assert_allclose(ppf.last_fix.mean, z)
    assert ppf.last_fix.support == 3
    assert pf.estimate().fix is ppf.last_fix


def test_ppf_log_likelihood_is_exact(three_plus_outlier):
    ppf = PPF(k=4, sigma_o=[3.0, 3.0], bandwidth=10.0)
    particles = np.array([[1.0, 2.0], [-3.0, 0.5]])
    ev = DescriptorEvidence(three_plus_outlier, np.array([1.0, 0.0, 0.0]))
    upd = ppf.log_likelihood(particles, ev, three_plus_outlier)
    r = particles - np.array([2.0, 2.0]) / 3.0
    np.testing.assert_allclose(upd.log_w, -0.5 * (r**2).sum(axis=1) / 3.0)


def test_capf_weights_are_inverse_descriptor_distance():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    desc = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    amap = AerialMap(xy, desc)
    q = np.array([0.8, 0.6, 0.0])
    particles = np.array([[1.0, 0.0], [9.0, 1.0], [11.0, 0.0], [30.0, 0.0]])
    pf = ParticleFilter(amap, CAPF(), n_particles=4, rng=0)
    pf.set_particles(particles)
    pf.update(q)
    nearest = [0, 1, 1, 2]
    inv_d = 1.0 / np.linalg.norm(q - desc[nearest], axis=1)
    np.testing.assert_allclose(pf.weights, inv_d / inv_d.sum(), rtol=1e-12)


def test_capf_float32_descriptors_agree_with_direct_norm():
    rng = np.random.default_rng(0)
    desc = rng.normal(size=(50, 256)).astype(np.float32)
    desc /= np.linalg.norm(desc, axis=1, keepdims=True)
    amap = AerialMap(rng.uniform(0, 100, (50, 2)), desc)
    q = desc[7] + rng.normal(0, 0.3, 256).astype(np.float32)
    idx = np.arange(50)
    got = DescriptorEvidence(amap, q).distances(idx)
    want = np.linalg.norm(desc.astype(np.float64) - q.astype(np.float64), axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_distances_in_any_order_and_repeated_are_the_direct_ones():
    """The per-step cache (sorted rows touched so far) answers duplicates,
    any order, shapes, and rows asked again, as one pass over the map does
    (to float32's rounding: BLAS sums a block of rows its own way)."""
    rng = np.random.default_rng(1)
    desc = rng.normal(size=(40, 16)).astype(np.float32)
    amap = AerialMap(rng.uniform(0, 100, (40, 2)), desc)
    q = rng.normal(size=16).astype(np.float32)
    ev = DescriptorEvidence(amap, q)
    whole = DescriptorEvidence(amap, q).all_distances()
    for idx in ([5, 3, 5, 39], [[0, 3], [3, 17]], [], [17, 2, 2, 0, 39, 11]):
        got = ev.distances(np.array(idx, dtype=np.intp))
        assert got.shape == np.shape(idx)
        np.testing.assert_allclose(got, whole[np.array(idx, dtype=np.intp)], 1e-6)
    assert len(ev._rows) == 7  # 0, 2, 3, 5, 11, 17, 39: each computed once


def test_a_float16_map_is_kept_in_float16_and_computed_in_float32():
    rng = np.random.default_rng(2)
    desc = rng.normal(size=(300, 64)).astype(np.float16)
    desc.setflags(write=False)  # as a read-only memory map would be
    amap = AerialMap(rng.uniform(0, 100, (300, 2)), desc)
    assert amap.descriptors is desc and amap.compute_dtype == np.float32
    q = rng.normal(size=64).astype(np.float32)
    got = DescriptorEvidence(amap, q).distances(np.arange(300))
    want = np.linalg.norm(desc.astype(np.float64) - q.astype(np.float64), axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-5)
    bad = np.array(desc)
    bad[70_000 % 300, 5] = np.inf
    with pytest.raises(CvgraphError, match=r"non-finite value inf at index \(100, 5\)"):
        AerialMap(amap.xy, bad)


def test_capf_exact_match_is_finite_and_dominant():
    amap = AerialMap(np.array([[0.0, 0.0], [10.0, 0.0]]), np.eye(2))
    pf = ParticleFilter(amap, CAPF(), n_particles=2, rng=0)
    pf.set_particles(np.array([[0.0, 0.0], [10.0, 0.0]]))
    pf.update(np.array([1.0, 0.0]))
    assert np.isfinite(pf.weights).all()
    assert pf.weights[0] > 1 - 1e-9


def test_capf_max_reach_zeroes_particles_off_the_map():
    amap = AerialMap(np.array([[0.0, 0.0], [10.0, 0.0]]), np.eye(2))
    pf = ParticleFilter(amap, CAPF(max_reach=5.0), n_particles=3, rng=0)
    pf.set_particles(np.array([[1.0, 0.0], [9.0, 0.0], [10.0, 40.0]]))
    pf.update(np.array([0.3, 0.7]))
    assert pf.weights[2] == 0.0
    d = np.linalg.norm(np.array([0.3, 0.7]) - np.eye(2), axis=1)
    np.testing.assert_allclose(pf.weights[:2], (1 / d) / (1 / d).sum())


def test_top_k_orders_ties_by_index():
    desc = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    amap = AerialMap(np.arange(10.0).reshape(5, 2), desc)
    idx, d = DescriptorEvidence(amap, np.array([1.0, 0.0])).top_k(4)
    assert idx.tolist() == [0, 2, 4, 1]
    np.testing.assert_allclose(d, [0, 0, 0, np.sqrt(2)], atol=1e-12)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: PPF(k=0), "PPF k"),
        (lambda: PPF(sigma_o=[[1.0, 2.0], [2.0, 1.0]]), "semi-definite"),
        (lambda: PPF(sigma_o=[0.0, 1.0]), "positive definite"),
        (lambda: PPF(bandwidth=-1), "bandwidth"),
        (lambda: PPF(gate=0), "gate"),
        (lambda: CAPF(max_reach=float("nan")), "max_reach"),
    ],
)
def test_bad_settings_are_named(make, message):
    with pytest.raises(CvgraphError, match=message):
        make()


def test_evidence_is_computed_once_and_only_where_needed(monkeypatch):
    rng = np.random.default_rng(0)
    amap = AerialMap(rng.uniform(0, 1000, (500, 2)), rng.normal(size=(500, 16)))
    computed = []
    original = DescriptorEvidence._compute

    def counting(self, rows):
        out = original(self, rows)
        computed.append(len(out))
        return out

    monkeypatch.setattr(DescriptorEvidence, "_compute", counting)
    ev = DescriptorEvidence(amap, rng.normal(size=16))
    particles = rng.normal([500.0, 500.0], 5.0, (200, 2))
    CAPF().log_likelihood(particles, ev, amap)
    needed = len(np.unique(amap.nearest(particles)[0]))
    assert computed == [needed]  # only the rows the particles point at
    CAPF().log_likelihood(particles, ev, amap)
    assert computed == [needed]  # a second filter on the same step: nothing new
    PPF(k=20).log_likelihood(particles, ev, amap)
    PPF(k=20).log_likelihood(particles, ev, amap)
    assert computed == [needed, 500]  # one full pass for the top-k, shared


def test_nearest_by_walks_is_the_kd_trees_answer():
    """Walks on local triangulations: the KD-tree's nearest image for crowded,
    spread and far-off points, across blocks, walking on from earlier calls."""
    rng = np.random.default_rng(4)
    along = np.arange(0, 400, 1.6)
    xy = np.r_[
        np.c_[along, np.zeros_like(along)], np.c_[np.full_like(along, 200.0), along]
    ]
    xy = xy + rng.uniform(-0.3, 0.3, xy.shape)
    amap = AerialMap(xy, np.zeros((len(xy), 4), np.float32))
    for spread in (0.5, 5.0, 40.0, 2000.0):
        for _ in range(3):
            pts = xy[rng.integers(len(xy))] + rng.normal(0, spread, (500, 2))
            want = amap.nearest(pts)[0]
            np.testing.assert_array_equal(amap.nearest_index(pts), want)
    walks = amap._walks
    assert len(walks._keys) > 4  # several blocks were triangulated
    few = xy[:10] + 0.7  # a small query goes to the KD-tree itself
    np.testing.assert_array_equal(amap.nearest_index(few), amap.nearest(few)[0])


def test_nearest_by_walks_on_awkward_maps():
    """Images on one line (no triangulation: the KD-tree), fewer than three,
    and coincident images (the lowest index, as a sorted argmin gives)."""
    rng = np.random.default_rng(5)
    line = np.c_[np.arange(0, 300, 2.0), np.zeros(150)]
    pair = np.array([[0.0, 0.0], [3.0, 1.0]])
    twins = rng.uniform(0, 100, (200, 2))
    twins = np.r_[twins, twins[:50], twins[:20]]  # 70 images placed twice or more
    for xy in (line, pair, twins):
        amap = AerialMap(xy, np.zeros((len(xy), 4), np.float32))
        pts = xy.mean(axis=0) + rng.normal(0, 30, (400, 2))
        pts[: min(20, len(xy))] = xy[:20]  # on an image, coincident ones included
        d2 = ((pts[:, None, :] - xy[None]) ** 2).sum(axis=2)
        np.testing.assert_array_equal(amap.nearest_index(pts), d2.argmin(axis=1))


def test_nearest_without_numba_is_the_kd_tree(monkeypatch):
    import cvgraph_pf.nearest as nearest

    monkeypatch.setattr(nearest, "walk_kernel", lambda: None)
    rng = np.random.default_rng(6)
    xy = rng.uniform(0, 100, (300, 2))
    amap = AerialMap(xy, np.zeros((len(xy), 4), np.float32))
    pts = rng.uniform(-20, 120, (200, 2))
    np.testing.assert_array_equal(amap.nearest_index(pts), amap.nearest(pts)[0])
    assert amap._walks is False
