import copy
import logging

import numpy as np
import pytest
from testdata import run_filter

import cvgraph_pf as pf
from cvgraph_pf.resampling import sus
from cvgraph_pf.toy import PAPER_PAIRING_SIGMA, curved_drive, toy_world

# Mean magnitude of the simulated pairing noise: the error floor of perfect retrieval.
PAIRING_FLOOR = PAPER_PAIRING_SIGMA * np.sqrt(np.pi / 2)  # 4.58 m


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_perfect_evidence_tracks_within_the_pairing_noise(seed):
    # Queries equal their pose's aerial descriptor; geotags carry 3.65 m of pairing
    # noise. Measured over seeds 0-2: PPF 1.7-2.1 m, CAPF 3.8-4.1 m, DR 16-23 m.
    world = toy_world(n_steps=300, query_noise=0.0, seed=seed)
    rng = np.random.default_rng(seed + 100)
    motions = world.odometry(1.0, rng)
    prior = world.prior(4.0, rng)
    for lik, bound in [
        (pf.PPF(), 0.7 * PAIRING_FLOOR),
        (pf.CAPF(), 1.25 * PAIRING_FLOOR),
    ]:
        filt = pf.ParticleFilter(world.aerial_map, lik, rng=seed)
        est, _, dr = run_filter(filt, world.truth, motions, world.queries, prior)
        err = np.linalg.norm(est - world.truth, axis=1)[20:]
        dr_err = np.linalg.norm(dr - world.truth, axis=1)[20:]
        assert err.mean() < bound, lik
        assert err.mean() < 0.35 * dr_err.mean(), lik
        assert filt.degenerate_steps == 0


def _uninformative_world(seed):
    # A 2 km square of aerial images every 25 m with random descriptors, and random
    # queries: descriptor distances say nothing about place.
    rng = np.random.default_rng(seed)
    g = np.arange(-1000.0, 1001.0, 25.0)
    xy = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    desc = rng.normal(size=(len(xy), 256)).astype(np.float32)
    amap = pf.AerialMap(xy, desc / np.linalg.norm(desc, axis=1, keepdims=True))
    truth = curved_drive(300, 2.0, rng)
    queries = rng.normal(size=(300, 256)).astype(np.float32)
    d = np.diff(truth, axis=0)
    motions = [pf.Motion.isotropic(x, 1.0) for x in d + rng.normal(0, 1, d.shape)]
    return amap, truth, queries, motions


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_uninformative_evidence_follows_dead_reckoning(seed):
    amap, truth, queries, motions = _uninformative_world(seed)
    prior = pf.Gaussian.isotropic(truth[0], 4.0)
    # Measured gaps between filter mean and dead reckoning over seeds 0-3: mean
    # 0.6-1.5 m, max 1.3-3.1 m; dead reckoning itself is 7-33 m off on average.
    # PPF needs its support gate: the top-20 of random descriptors scatter over
    # the map, and a largest "cluster" of one or two images is no consensus.
    for lik in (pf.CAPF(), pf.PPF(min_support=3)):
        filt = pf.ParticleFilter(amap, lik, rng=seed)
        est, _, dr = run_filter(filt, truth, motions, queries, prior)
        gap = np.linalg.norm(est - dr, axis=1)
        assert gap.mean() < 2.5 and gap.max() < 5.0, lik
    # The paper's PPF believes every fix, junk included, and is dragged away.
    filt = pf.ParticleFilter(amap, pf.PPF(), rng=seed)
    est, _, dr = run_filter(filt, truth, motions, queries, prior)
    assert np.linalg.norm(est - dr, axis=1).mean() > 20.0


def test_unknown_start_converges_when_most_of_the_top_20_is_right():
    # Start mid-way along the drive, so the first query has aerial neighbours on
    # both sides (at a drive's very first pose the top-20 lie all ahead of it).
    world = toy_world(n_steps=350, query_noise=0.3, seed=4)
    s0 = 100
    truth, queries, amap = world.truth[s0:], world.queries[s0:], world.aerial_map
    # Five aerial images far from the start look exactly like the first query.
    far = np.flatnonzero(np.linalg.norm(amap.xy - truth[0], axis=1) > 150)[:5]
    desc = amap.descriptors.copy()
    desc[far] = queries[0]
    amap = pf.AerialMap(amap.xy, desc)
    idx, _ = pf.DescriptorEvidence(amap, queries[0]).top_k(20)
    assert set(far) <= set(idx.tolist())  # the decoys are among the top 20

    filt = pf.ParticleFilter(amap, pf.CAPF(), rng=1)
    belief = filt.start_from_query(queries[0], k=20, sigma=9.0)
    assert belief.fix.support >= 12
    assert not set(far) & set(belief.fix.members.tolist())
    assert np.linalg.norm(belief.mean - truth[0]) < 6.0
    np.testing.assert_allclose(np.sqrt(np.diag(belief.cov)), 9.0, rtol=0.15)

    rng = np.random.default_rng(2)
    d = np.diff(truth, axis=0)
    motions = [pf.Motion.isotropic(x, 1.0) for x in d + rng.normal(0, 1, d.shape)]
    est = [belief.mean] + [
        filt.step(motions[t - 1], queries[t]).mean for t in range(1, len(truth))
    ]
    known = pf.ParticleFilter(amap, pf.CAPF(), rng=1)
    known_prior = pf.Gaussian.isotropic(truth[0], 4.0)
    ref, _, dr = run_filter(known, truth, motions, queries, known_prior)
    # Converged: over the last 100 steps as good as a filter that knew the start.
    err = np.linalg.norm(np.array(est) - truth, axis=1)[-100:].mean()
    ref_err = np.linalg.norm(ref - truth, axis=1)[-100:].mean()
    assert err < ref_err + 1.5
    assert err < 0.5 * np.linalg.norm(dr - truth, axis=1)[-100:].mean()


def test_prior_from_query_is_the_same_start_for_every_method():
    world = toy_world(n_steps=50, seed=0)
    prior, fix = pf.prior_from_query(world.aerial_map, world.queries[0], 20, 9.0)
    np.testing.assert_allclose(prior.mean, fix.mean)
    np.testing.assert_allclose(prior.cov, 81.0 * np.eye(2))


def test_resampling_keeps_particles_and_weights_aligned():
    world = toy_world(n_steps=5, seed=0)
    filt = pf.ParticleFilter(world.aerial_map, pf.CAPF(), n_particles=300, rng=3)
    filt.start(world.prior(4.0, np.random.default_rng(0)))
    filt.update(world.queries[0])
    before, weights = filt.particles.copy(), filt.weights
    twin = copy.deepcopy(filt.rng)
    filt.resample()
    idx = sus(weights, twin)
    np.testing.assert_array_equal(filt.particles, before[idx])
    np.testing.assert_allclose(filt.weights, 1 / 300)
    # Heavier particles got more copies: floor/ceil of M·w.
    counts = np.bincount(idx, minlength=300)
    assert (counts >= np.floor(300 * weights - 1e-9)).all()
    assert (counts <= np.ceil(300 * weights + 1e-9)).all()


def test_estimate_is_weighted_mean_and_covariance(small_map):
    filt = pf.ParticleFilter(small_map, pf.CAPF(), n_particles=3, rng=0)
    p = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 4.0]])
    w = np.array([0.5, 0.25, 0.25])
    b = filt.set_particles(p, w)
    mean = w @ p
    np.testing.assert_allclose(b.mean, mean)
    np.testing.assert_allclose(b.cov, ((p - mean).T * w) @ (p - mean))
    assert b.ess == pytest.approx(1 / (w**2).sum())


def test_resample_below_ess_skips_resampling_while_weights_are_even():
    world = toy_world(n_steps=20, query_noise=1.0, seed=0)
    filt = pf.ParticleFilter(
        world.aerial_map, pf.CAPF(), resample_below_ess=0.01, rng=0
    )
    filt.start(world.prior(4.0, np.random.default_rng(0)))
    b = filt.step(pf.Motion.isotropic([1.0, 0.0], 1.0), world.queries[1])
    assert b.ess > 2  # above 1 % of 200: no resampling, weights stay uneven
    assert filt.weights.std() > 0
    always = pf.ParticleFilter(world.aerial_map, pf.CAPF(), rng=0)
    always.start(world.prior(4.0, np.random.default_rng(0)))
    always.step(pf.Motion.isotropic([1.0, 0.0], 1.0), world.queries[1])
    np.testing.assert_allclose(always.weights, 1 / 200)


def test_same_seed_same_track():
    world = toy_world(n_steps=40, query_noise=0.5, seed=0)
    motions = world.odometry(1.0, np.random.default_rng(1))
    prior = world.prior(4.0, np.random.default_rng(2))
    runs = [
        run_filter(
            pf.ParticleFilter(world.aerial_map, pf.PPF(), rng=9),
            world.truth,
            motions,
            world.queries,
            prior,
        )[0]
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0], runs[1])


def test_particle_filter_meets_the_estimator_contract(small_map):
    assert isinstance(pf.ParticleFilter(small_map, pf.CAPF()), pf.Estimator)


# --- degenerate steps ---------------------------------------------------------


def _twins(amap, likelihood):
    a = pf.ParticleFilter(amap, likelihood, n_particles=50, rng=5)
    b = pf.ParticleFilter(amap, likelihood, n_particles=50, rng=5)
    prior = pf.Gaussian.isotropic([5.0, 5.0], 2.0)
    a.start(prior)
    b.start(prior)
    return a, b


def test_nan_query_falls_back_to_prediction(small_map, caplog):
    a, b = _twins(small_map, pf.CAPF())
    motion = pf.Motion.isotropic([1.0, 0.0], 0.5)
    with caplog.at_level(logging.WARNING, logger="cvgraph_pf"):
        got = a.step(motion, np.full(4, np.nan, dtype=np.float32))
    b.predict(motion)
    b.resample()  # uniform weights: SUS returns each particle once
    want = b.estimate()
    assert got.degenerate and "not finite" in got.reason
    np.testing.assert_allclose(got.mean, want.mean)
    np.testing.assert_allclose(got.cov, want.cov)
    assert np.isfinite(got.mean).all() and np.isfinite(got.cov).all()
    assert "prediction only" in caplog.text and a.degenerate_steps == 1


class _Broken:
    def __init__(self, value):
        self.value = value

    def log_likelihood(self, particles, evidence, aerial_map):
        return pf.Update(np.full(len(particles), self.value))


@pytest.mark.parametrize(
    ("value", "reason"),
    [(np.nan, "non-finite"), (np.inf, "non-finite"), (-np.inf, "every particle")],
)
def test_broken_weights_fall_back_to_prediction(small_map, value, reason):
    filt = pf.ParticleFilter(small_map, _Broken(value), n_particles=20, rng=0)
    filt.start(pf.Gaussian.isotropic([5.0, 5.0], 1.0))
    b = filt.step(None, np.ones(4, dtype=np.float32))
    assert b.degenerate and reason in b.reason
    assert np.isfinite(b.mean).all()
    np.testing.assert_allclose(filt.weights, 1 / 20)


def test_no_aerial_image_within_reach_falls_back(small_map):
    filt = pf.ParticleFilter(small_map, pf.CAPF(max_reach=5.0), n_particles=20, rng=0)
    filt.start(pf.Gaussian.isotropic([500.0, 500.0], 1.0))
    b = filt.step(None, np.ones(4, dtype=np.float32))
    assert b.degenerate and "within 5.0 m" in b.reason
    np.testing.assert_allclose(b.mean, [500.0, 500.0], atol=1.0)


def test_far_fix_collapses_without_nan_thanks_to_log_weights():
    # exp(-½·d²/3) underflows to 0 for every particle 1 km away; log-sum-exp does not.
    xy = np.array([[1000.0, 1000.0], [1001.0, 1000.0]])
    amap = pf.AerialMap(xy, np.eye(2))
    filt = pf.ParticleFilter(amap, pf.PPF(k=2), n_particles=30, rng=0)
    filt.start(pf.Gaussian.isotropic([0.0, 0.0], 4.0))
    b = filt.step(None, np.array([1.0, 0.0]))
    assert not b.degenerate and np.isfinite(b.mean).all()
    far = pf.ParticleFilter(amap, pf.PPF(k=2, gate=5.0), n_particles=30, rng=0)
    far.start(pf.Gaussian.isotropic([0.0, 0.0], 4.0))
    b = far.step(None, np.array([1.0, 0.0]))
    assert b.degenerate and "gate" in b.reason


def test_no_evidence_is_not_degenerate(small_map):
    filt = pf.ParticleFilter(small_map, pf.CAPF(), n_particles=10, rng=0)
    filt.start(pf.Gaussian.isotropic([5.0, 5.0], 1.0))
    b = filt.step(pf.Motion.isotropic([1.0, 1.0], 0.1), None)
    assert not b.degenerate and b.reason == "no evidence"


class _Counting:
    """A likelihood whose reason carries a changing count, as PPF's does."""

    def __init__(self):
        self.calls = 0

    def log_likelihood(self, particles, evidence, aerial_map):
        self.calls += 1
        return pf.Update(None, None, f"largest cluster has {self.calls} < 99")


def test_a_kind_of_degenerate_step_warns_once(small_map, caplog):
    filt = pf.ParticleFilter(small_map, _Counting(), n_particles=20, rng=0)
    filt.start(pf.Gaussian.isotropic([5.0, 5.0], 1.0))
    q = np.ones(4, dtype=np.float32)
    with caplog.at_level(logging.WARNING, logger="cvgraph_pf"):
        for _ in range(5):
            filt.step(None, q)
        filt.step(None, np.full(4, np.nan, dtype=np.float32))
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 2, warnings  # one per kind, not one per count
    assert "has 1 < 99" in warnings[0] and "not finite" in warnings[1]
    assert filt.degenerate_steps == 6


def test_isotropic_motion_is_the_general_one():
    for sigma in (0.0, 1.0, 3.7, 1e-3):
        fast = pf.Motion.isotropic([1.0, -2.0], sigma)
        general = pf.Motion([1.0, -2.0], np.eye(2) * sigma * sigma)
        assert np.array_equal(fast.cov, general.cov)
        assert np.array_equal(fast.chol, general.chol)
        assert np.array_equal(fast.delta, general.delta)
        assert not fast.cov.flags.writeable and not fast.delta.flags.writeable
    with pytest.raises(pf.CvgraphError, match="Motion sigma"):
        pf.Motion.isotropic([0.0, 0.0], -1.0)
    with pytest.raises(pf.CvgraphError, match=r"Motion\.delta"):
        pf.Motion.isotropic([0.0, np.nan], 1.0)
