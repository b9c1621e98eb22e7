"""The measurement models both estimator families use: robust losses, the
robust fix likelihood, and each model's priors for a factor graph."""

import numpy as np
import pytest

from cvgraph_pf import (
    CAPF,
    PPF,
    AerialMap,
    Belief,
    CvgraphError,
    DescriptorEvidence,
    Fix,
    FixModel,
    Gaussian,
    InformationSite,
    MixtureFix,
    MixturePrior,
    ParticleFilter,
    RobustFix,
    robust_loss,
    site_from_likelihood,
)
from cvgraph_pf.priors import divide_gaussians


class OneFix:
    """Evidence whose only answer is one given fix."""

    valid = True

    def __init__(self, mean, support=4, cov=((100.0, 0.0), (0.0, 16.0))):
        self.fix = Fix(
            np.asarray(mean, float),
            np.asarray(cov, float),
            support,
            np.arange(support),
            np.asarray(mean, float),
            20,
        )

    def fixes(self, k, bandwidth):
        return (self.fix,)

    def distances(self, indices):  # the fix models never ask
        raise AssertionError("distances asked of a fix-only evidence")

    def top_k(self, k):
        raise AssertionError("top_k asked of a fix-only evidence")


# Covariance of OneFix's fix under this model, by hand: spread diag(100, 16)
# over 4 members is diag(25, 4), plus the floor 2² per axis: diag(29, 8).
HAND = FixModel(
    pairing_sigma=3.0, floor_sigma=2.0, spread_weight=1.0, correlation_steps=1.0
)
HAND_COV = np.diag([29.0, 8.0])


@pytest.mark.parametrize(
    ("kernel", "e", "want"),
    [
        (None, 2.0, 2.0),  # e²/2
        ("gm", 1.0, 0.25),  # c²e²/(2(c²+e²)), c = 1
        ("gm", 3.0, 9.0 / 20.0),
        ("huber", 1.0, 0.5),  # quadratic inside c = 1.345
        ("huber", 2.0, 1.345 * (2.0 - 1.345 / 2)),  # linear outside
        ("cauchy", 2.385, 0.5 * 2.385**2 * np.log(2.0)),
        ("dcs", 0.5, 0.125),  # quadratic up to e² = c = 1
        ("dcs", 2.0, (3 * 4.0 - 1.0) / (2 * 5.0)),
    ],
)
def test_robust_losses_by_hand(kernel, e, want):
    assert robust_loss(np.array([e * e]), kernel)[0] == pytest.approx(want, rel=1e-12)


def test_an_unknown_kernel_is_named():
    with pytest.raises(CvgraphError, match="'tukey' is not one of none, huber"):
        robust_loss(np.ones(1), "tukey")


def test_robust_fix_weights_are_minus_the_kernels_loss():
    model = RobustFix(HAND, "gm")
    at = np.array([10.0, -5.0])
    particles = at + np.array(
        [[0.0, 0.0], [np.sqrt(29.0), 0.0], [0.0, 3 * np.sqrt(8.0)]]
    )
    upd = model.log_likelihood(particles, OneFix(at), None)
    # Whitened distances 0, 1, 3: GM losses 0, 1/4, 9/20.
    np.testing.assert_allclose(upd.log_w, [0.0, -0.25, -0.45], atol=1e-12)
    assert upd.fix.support == 4
    flt = ParticleFilter(AerialMap(np.zeros((1, 2)), np.ones((1, 3))), model, 3, rng=0)
    flt.set_particles(particles)
    flt.update(OneFix(at))
    w = np.exp([0.0, -0.25, -0.45])
    np.testing.assert_allclose(flt.weights, w / w.sum(), rtol=1e-12)


def test_robust_fix_gives_the_graph_the_same_fix_as_a_prior():
    model = RobustFix(HAND, "cauchy", 2.0)
    answer = model.priors(OneFix([1.0, 2.0]), None, Gaussian.isotropic([0, 0], 5.0))
    (prior,) = answer.priors
    np.testing.assert_allclose(prior.mean, [1.0, 2.0])
    np.testing.assert_allclose(prior.cov, HAND_COV)
    assert (prior.kernel, prior.kernel_width) == ("cauchy", 2.0)


def test_a_thin_cluster_gives_neither_weights_nor_priors():
    model = RobustFix(HAND)  # min_support 3
    thin = OneFix([0.0, 0.0], support=2)
    upd = model.log_likelihood(np.zeros((4, 2)), thin, None)
    assert upd.log_w is None and "2 < 3" in upd.reason
    answer = model.priors(thin, None, Gaussian.isotropic([0, 0], 1.0))
    assert answer.priors == () and "2 < 3" in answer.reason


def test_ppf_prior_is_the_fix_with_sigma_o_and_its_gate_uses_the_prediction():
    ppf = PPF(sigma_o=3.0, gate=3.0)
    near = ppf.priors(OneFix([4.0, 0.0]), None, Gaussian.isotropic([0, 0], 1.0))
    (prior,) = near.priors
    np.testing.assert_allclose(prior.mean, [4.0, 0.0])
    np.testing.assert_allclose(prior.cov, 3.0 * np.eye(2))
    assert prior.kernel is None
    # 4 m against a predicted σ² + Σo = 4 m²: 2 σ, inside; 8 m is 4 σ, outside.
    far = ppf.priors(OneFix([8.0, 0.0]), None, Gaussian.isotropic([0, 0], 1.0))
    assert far.priors == () and "gate" in far.reason


def _product(mu0, p0, mean, cov):
    info = np.linalg.inv(p0) + np.linalg.inv(cov)
    post = np.linalg.inv(info)
    return post @ (np.linalg.solve(p0, mu0) + np.linalg.solve(cov, mean)), post


def test_a_gaussian_likelihoods_site_is_that_gaussian():
    z, r = np.array([1.0, -1.0]), np.diag([2.0, 3.0])
    info = np.linalg.inv(r)
    predicted = Gaussian([0.0, 0.0], np.diag([4.0, 9.0]))

    def ll(points):
        d = points - z
        return -0.5 * np.einsum("ij,jk,ik->i", d, info, d)

    site = site_from_likelihood(ll, predicted, n=41, span=5.0)
    np.testing.assert_allclose(site.mean, z, atol=0.02)
    np.testing.assert_allclose(site.cov, r, rtol=0.02)


def test_dividing_gaussians_by_hand():
    # N((1, 0), I/2) / N(0, I): information 2 - 1 = 1 a direction, and the
    # site's mean (2 (1, 0) - 0) / 1.
    site = divide_gaussians(np.array([1.0, 0.0]), np.eye(2) / 2, np.zeros(2), np.eye(2))
    np.testing.assert_allclose(site.mean, [2.0, 0.0])
    np.testing.assert_allclose(site.cov, np.eye(2))
    # Along y the posterior is the prediction: the floor, and no pull.
    site = divide_gaussians(
        np.array([1.0, 5.0]), np.diag([0.5, 1.0]), np.zeros(2), np.eye(2)
    )
    np.testing.assert_allclose(site.mean, [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(site.cov, np.diag([1.0, 1e3]))
    assert divide_gaussians(np.zeros(2), np.eye(2), np.zeros(2), np.eye(2)) is None


def test_an_information_site_is_posterior_over_prediction_by_hand():
    # N((1, 2), diag(2, ½)) / N(0, I): information diag(½, 2) − I, vector
    # info₁ μ₁ = (½, 4); cost + the prediction's = the posterior's, so zero
    # at the posterior mean.
    post, pred = (
        Gaussian([1.0, 2.0], np.diag([2.0, 0.5])),
        Gaussian.isotropic([0.0, 0.0], 1.0),
    )
    site = InformationSite.between(post, pred)
    np.testing.assert_allclose(site.info, np.diag([-0.5, 1.0]))
    np.testing.assert_allclose(site.vector, [0.5, 4.0])
    for x in ([0.0, 0.0], [1.0, 2.0], [-3.0, 7.5]):
        x = np.array(x)
        cost = 0.5 * x @ site.info @ x - site.vector @ x + 0.5 * site.constant
        want = 0.5 * (x - post.mean) @ np.linalg.inv(post.cov) @ (x - post.mean)
        assert cost + 0.5 * x @ x == pytest.approx(want)
    # As a Gaussian prior: y exact (information 1, mean 4), x widened → floor.
    prior = site.as_position_prior(pred)
    np.testing.assert_allclose(prior.cov, np.diag([1e3, 1.0]))
    np.testing.assert_allclose(prior.mean, [0.0, 4.0], atol=1e-12)
    singular = Belief(np.zeros(2), np.zeros((2, 2)))
    assert InformationSite.between(singular, pred) is None


def test_capf_site_pulls_toward_the_closer_descriptor_and_not_across():
    # Two images 10 m apart on the x axis; the query matches the left one better
    # (distance 1 against 2), so the likelihood is 1 left of x = 0, ½ right of it.
    amap = AerialMap([[-5.0, 0.0], [5.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]])
    evidence = DescriptorEvidence(amap, np.array([1.0, 0.0]))
    sigma = 6.0
    predicted = Gaussian.isotropic([0.1, 0.0], sigma)
    answer = CAPF().priors(evidence, amap, predicted)
    (site,) = answer.priors
    mu1, p1 = _product(
        np.array(predicted.mean), np.array(predicted.cov), site.mean, site.cov
    )
    # A step likelihood (a left, b right) under N(0, σ²): the posterior mean is
    # 2 (b − a) σ / ((a + b) √(2π)) = −0.266 σ; the grid gets it to a few %.
    want = 2 * (0.5 - 1.0) * sigma / (1.5 * np.sqrt(2 * np.pi))
    assert mu1[0] == pytest.approx(0.1 + want, rel=0.1)
    assert abs(mu1[1]) < 1e-9  # no pull along y, where the likelihood is flat
    assert site.cov[1, 1] > 100 * sigma**2  # and (almost) no information
    assert p1[0, 0] < sigma**2


def test_capf_priors_need_the_map_and_a_flat_likelihood_gives_none():
    amap = AerialMap([[0.0, 0.0]], [[1.0, 0.0]])
    evidence = DescriptorEvidence(amap, np.array([0.0, 1.0]))
    predicted = Gaussian.isotropic([0.0, 0.0], 3.0)
    with pytest.raises(CvgraphError, match="needs the aerial map"):
        CAPF().priors(evidence, None, predicted)
    answer = CAPF().priors(evidence, amap, predicted)  # one image: flat
    assert answer.priors == () and "flat" in answer.reason


class TwoFixes(OneFix):
    """The largest cluster wrong (support 10), the second right (support 5)."""

    def __init__(self, wrong, right):
        super().__init__(wrong, support=10, cov=np.zeros((2, 2)))
        self.second = OneFix(right, support=5, cov=np.zeros((2, 2))).fix

    def fixes(self, k, bandwidth):
        return (self.fix, self.second)


def test_the_mixture_density_by_hand():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=1.0
    )
    model = MixtureFix(fm, hypotheses=2, null_weight=0.25, null_area=1e4)
    evidence = TwoFixes([100.0, 0.0], [0.0, 0.0])
    (mix,) = model.priors(evidence, None, Gaussian.isotropic([0, 0], 1.0)).priors
    # Covariances: pairing 2² / support + floor 1²: 4/10 + 1 and 4/5 + 1.
    np.testing.assert_allclose(mix.covs, [np.eye(2) * 1.4, np.eye(2) * 1.8])
    np.testing.assert_allclose(mix.weights, [0.75 * 10 / 15, 0.75 * 5 / 15])
    x = np.array([[1.0, 0.0]])
    want = (
        0.5 * np.exp(-0.5 * 99.0**2 / 1.4) / (2 * np.pi * 1.4)
        + 0.25 * np.exp(-0.5 / 1.8) / (2 * np.pi * 1.8)
        + 0.25 / 1e4
    )
    upd = model.log_likelihood(x, evidence, None)
    assert upd.log_w[0] == pytest.approx(np.log(want), rel=1e-12)
    assert upd.fix.support == 10
    with pytest.raises(CvgraphError, match="null_area"):
        MixtureFix(fm).priors(evidence, None, Gaussian.isotropic([0, 0], 1.0))


def test_the_hypotheses_may_have_their_own_correlated_fix_inflation():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=3.0
    )
    evidence = TwoFixes([100.0, 0.0], [0.0, 0.0])
    prior = Gaussian.isotropic([0, 0], 1.0)
    (same,) = MixtureFix(fm, 2, 0.25, 1e4).priors(evidence, None, prior).priors
    (own,) = (
        MixtureFix(fm, 2, 0.25, 1e4, hypothesis_correlation_steps=0.5)
        .priors(evidence, None, prior)
        .priors
    )
    # (4/10 + 1) and (4/5 + 1) per axis, times the fix model's 3, or times the
    # mixture's own 0.5 in its place.
    np.testing.assert_allclose(same.covs, [np.eye(2) * 4.2, np.eye(2) * 5.4])
    np.testing.assert_allclose(own.covs, [np.eye(2) * 0.7, np.eye(2) * 0.9])
    assert fm.correlation_steps == 3.0  # the fix model it was given is untouched
    with pytest.raises(CvgraphError, match="hypothesis_correlation_steps"):
        MixtureFix(fm, hypothesis_correlation_steps=0.0)


def test_a_gate_keeps_later_hypotheses_only_near_the_prediction():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=3.0
    )
    evidence = TwoFixes([100.0, 0.0], [10.0, 0.0])
    prior = Gaussian.isotropic([0, 0], 1.0)

    def mix(gate):
        model = MixtureFix(fm, 2, 0.25, 1e4, hypothesis_gate=gate)
        return model.priors(evidence, None, prior).priors[0]

    # The second's one-step covariance 4/5 + 1 (before the inflation × 3) plus
    # the prediction's 1: g² = 10² / 2.8 = 35.7. The largest, 100 m off, stays.
    near, cut = mix(36.0), mix(35.0)
    np.testing.assert_allclose(near.means, [[100, 0], [10, 0]])
    np.testing.assert_allclose(near.weights, [0.5, 0.25])
    np.testing.assert_allclose(cut.means, [[100, 0]])
    np.testing.assert_allclose(cut.weights, [0.75])  # scaled back to the total
    np.testing.assert_allclose(cut.covs, [np.eye(2) * 4.2])
    # A filter has no prediction to gate by: its density is the ungated one.
    x = np.array([[9.0, 0.0]])
    ungated = MixtureFix(fm, 2, 0.25, 1e4).log_likelihood(x, evidence, None)
    gated = MixtureFix(fm, 2, 0.25, 1e4, hypothesis_gate=1.0)
    assert gated.log_likelihood(x, evidence, None).log_w == pytest.approx(
        ungated.log_w, rel=1e-12
    )
    with pytest.raises(CvgraphError, match="hypothesis_gate"):
        MixtureFix(fm, hypothesis_gate=0.0)


def test_a_reweighted_mixture_keeps_the_nulls_share():
    mix = MixturePrior(
        np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]),
        np.array([np.eye(2)] * 3),
        np.array([0.5, 0.25, 0.05]),
        0.2,
        1e4,
    )
    soft = mix.reweighted(np.array([1.0, 0.1, 0.0]))
    # 0.5 and 0.025, scaled back to the hypotheses' 0.8; the third dropped.
    np.testing.assert_allclose(soft.means, [[0, 0], [10, 0]])
    np.testing.assert_allclose(soft.weights, np.array([0.5, 0.025]) * 0.8 / 0.525)
    as_given = mix.reweighted(np.array([True, False, True]), renormalise=False)
    np.testing.assert_allclose(as_given.weights, [0.5, 0.05])
    assert soft.null_weight == as_given.null_weight == 0.2


def test_a_kernel_in_the_mixture_bounds_each_hypothesis_loss():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=1.0
    )
    model = MixtureFix(
        fm,
        hypotheses=1,
        null_weight=0.25,
        null_area=1e4,
        kernel="gm",
        choose_by="kernel",
    )
    evidence = OneFix([0.0, 0.0], support=4, cov=np.zeros((2, 2)))
    # One hypothesis, covariance 4/4 + 1 = 2 I; at 2 m its whitened error² is 2,
    # and GM's loss c²e²/(2(c² + e²)) = 1/3 takes the place of e²/2 = 1.
    x = np.array([[2.0, 0.0]])
    want = 0.75 * np.exp(-1.0 / 3.0) / (2 * np.pi * 2.0) + 0.25 / 1e4
    upd = model.log_likelihood(x, evidence, None)
    assert upd.log_w[0] == pytest.approx(np.log(want), rel=1e-12)


def test_choosing_by_the_gaussian_keeps_a_light_near_cluster():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=1.0
    )
    evidence = TwoFixes([100.0, 0.0], [0.0, 0.0])  # heavy far, light near
    by_kernel, by_gaussian = (
        MixtureFix(fm, 2, 0.25, 1e4, kernel="gm", choose_by=c)
        for c in ("kernel", "gaussian")
    )
    x = np.array([[1.0, 0.0], [50.0, 50.0]])
    # Near the light cluster (covariance 1.8 I) its plain term is the largest,
    # so it alone counts, under GM: e² = 1/1.8, ρ = e²/(2(1 + e²)).
    e2 = 1.0 / 1.8
    near = np.log(0.25 / (2 * np.pi * 1.8)) - e2 / (2 * (1 + e2))
    # Far from both, the null's plain term is the largest: the null alone.
    far = np.log(0.25 / 1e4)
    got = by_gaussian.log_likelihood(x, evidence, None).log_w
    np.testing.assert_allclose(got, [near, far], rtol=1e-12)
    # Under the kernel every far hypothesis keeps a bounded term: at (50, 50)
    # the heavy cluster's plateau outweighs the null.
    summed = by_kernel.log_likelihood(x, evidence, None).log_w
    assert summed[1] > far + 5
    with pytest.raises(CvgraphError, match="choose_by"):
        MixtureFix(fm, choose_by="nearest")


def test_a_mixture_commits_at_a_point_to_the_hypothesis_it_is_assigned():
    fm = FixModel(
        pairing_sigma=2.0, floor_sigma=1.0, spread_weight=1.0, correlation_steps=1.0
    )
    evidence = TwoFixes([100.0, 0.0], [0.0, 0.0])  # heavy far, light near
    model = MixtureFix(fm, 2, 0.25, 1e4, kernel="gm", choose_by="gaussian")
    (mix,) = model.priors(evidence, None, Gaussian.isotropic([0, 0], 1.0)).priors
    near = mix.chosen_at(np.array([1.0, 0.0]))
    # The light cluster's plain term is the largest at (1, 0): it, under GM.
    np.testing.assert_allclose(near.mean, [0.0, 0.0])
    np.testing.assert_allclose(near.cov, np.eye(2) * 1.8)
    assert (near.kernel, near.kernel_width) == ("gm", None)
    np.testing.assert_allclose(mix.chosen_at(np.array([99.0, 0.0])).mean, [100.0, 0.0])
    # Far from both the null's term 0.25 / 10⁴ is the largest: nothing.
    assert mix.chosen_at(np.array([50.0, 50.0])) is None
