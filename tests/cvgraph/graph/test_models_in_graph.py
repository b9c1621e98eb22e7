"""The graph with each measurement model: its losses are GTSAM's, and its
priors do what the model says."""

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import X

import cvgraph_pf as pf
from cvgraph.graph import FactorGraphLocalizer, FixModel
from cvgraph.graph.mixture import max_mixture_factor
from cvgraph.graph.noise import gaussian, robust


@pytest.mark.parametrize("kernel", ["huber", "cauchy", "gm", "dcs", "none"])
def test_the_filters_losses_are_gtsams(kernel):
    cov = np.array([[4.0, 1.0], [1.0, 3.0]])
    info = np.linalg.inv(cov)
    noise = robust(gaussian(cov), kernel, None)
    values = gtsam.Values()
    values.insert(X(0), np.zeros(2))
    for r in ([0.3, 0.1], [2.0, -1.0], [10.0, 4.0], [-40.0, 25.0]):
        factor = gtsam.PriorFactorPoint2(X(0), np.array(r), noise)
        maha2 = np.array(r) @ info @ np.array(r)
        want = factor.error(values)
        assert pf.robust_loss(np.array([maha2]), kernel)[0] == pytest.approx(want)


class OneFix:
    valid = True

    def __init__(self, mean, support=5):
        m = np.asarray(mean, float)
        self.fix = pf.Fix(m, np.zeros((2, 2)), support, np.arange(support), m, 20)

    def fixes(self, k, bandwidth):
        return (self.fix,)


def test_the_paper_gaussian_in_the_graph_is_a_kalman_update():
    # Prior N(0, 4 I), a fix at (3, 0) with Σo = 3 I: mean 4/7 · 3, variance 12/7.
    loc = FactorGraphLocalizer("isam2", pf.PPF(sigma_o=3.0))
    loc.start(pf.Gaussian.isotropic([0.0, 0.0], 2.0))
    b = loc.step(None, OneFix([3.0, 0.0]))
    np.testing.assert_allclose(b.mean, [12.0 / 7.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(b.cov, np.eye(2) * 12.0 / 7.0, atol=1e-9)


class FilterFix(OneFix):
    """``OneFix`` as a whole ``Evidence`` (a filter checks the protocol); the
    paper's Gaussian asks only for its fixes."""

    def distances(self, indices):
        raise AssertionError("not asked")

    def top_k(self, k):
        raise AssertionError("not asked")


def _filter_site(n=20_000):
    """A FilterSite whose filter weighs by the paper's Gaussian (Σo = 3 I)."""
    amap = pf.AerialMap([[0.0, 0.0], [5.0, 0.0]], np.eye(2))
    filt = pf.ParticleFilter(amap, pf.PPF(sigma_o=3.0), n_particles=n, rng=0)
    return pf.FilterSite(filt)


def test_the_filter_site_is_what_the_filter_gained():
    # The filter's prediction N(0, 4 I) times a fix at (3, 0) of Σo = 3 I gives
    # N(12/7, 12/7 I); divided by the prediction, the site is the fix itself
    # (tolerances: 20 000 particles' moments).
    model = _filter_site()
    prior = pf.Gaussian.isotropic([0.0, 0.0], 2.0)
    model.started(prior)
    (site,) = model.priors(FilterFix([3.0, 0.0]), None, prior).priors
    cov = np.linalg.inv(site.info)
    np.testing.assert_allclose(cov @ site.vector, [3.0, 0.0], atol=0.2)
    np.testing.assert_allclose(cov, 3.0 * np.eye(2), rtol=0.1, atol=0.3)


class SpreadingModel:
    """A model whose one site turns the graph's prediction into ``posterior``
    — wider than the prediction along x, narrower along y."""

    posterior = pf.Gaussian([1.0, -0.5], np.diag([2.0, 0.5]))

    def priors(self, evidence, aerial_map, predicted):
        return pf.Priors((pf.InformationSite.between(self.posterior, predicted),))


@pytest.mark.parametrize("mode", ["isam2", "fixed_lag", "smoother"])
def test_an_information_site_may_widen_the_graphs_belief(mode):
    # Prediction N((0, 0), I) after one odometry step from N(0, 0.5 I): the
    # site is indefinite, and the graph's belief is exactly the posterior
    # (a clipped Gaussian prior could only narrow it, and would miss x).
    loc = FactorGraphLocalizer(mode, SpreadingModel())
    loc.start(pf.Gaussian([0.0, 0.0], 0.5 * np.eye(2)))
    b = loc.step(pf.Motion([0.0, 0.0], 0.5 * np.eye(2)), OneFix([0.0, 0.0]))
    if mode == "smoother":
        b = loc.track()[-1]
    np.testing.assert_allclose(b.mean, [1.0, -0.5], atol=1e-9)
    np.testing.assert_allclose(b.cov, np.diag([2.0, 0.5]), atol=1e-9)


def test_a_pose_graph_takes_the_information_site_clipped():
    # Prediction N(0, I), the same site diag(−½, 1): a pose's position is not
    # linear in the pose, so the graph takes the site as a Gaussian prior —
    # y exact, x at the floor of 10⁻³ of the prediction's information, no pull.
    loc = FactorGraphLocalizer("isam2", SpreadingModel(), odometry="pose2")
    loc.start(pf.Gaussian([0.0, 0.0], np.eye(2)))
    b = loc.step(None, OneFix([0.0, 0.0]))
    np.testing.assert_allclose(b.mean, [0.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(b.cov, np.diag([1 / 1.001, 0.5]), rtol=1e-6)


@pytest.mark.parametrize("mode", ["isam2", "smoother"])
def test_the_graph_on_filter_sites_is_the_kalman_filter(mode):
    # Two steps of a linear Gaussian problem: the graph, told the start and the
    # odometry, ends where the Kalman filter does (tolerances: particles).
    loc = FactorGraphLocalizer(mode, _filter_site())
    loc.start(pf.Gaussian.isotropic([0.0, 0.0], 2.0))
    loc.step(None, FilterFix([3.0, 0.0]))
    b = loc.step(pf.Motion.isotropic([5.0, 0.0], 0.5), FilterFix([8.0, 0.0]))
    mean, var = 12.0 / 7.0 + 5.0, 12.0 / 7.0 + 0.25  # predicted
    gain = var / (var + 3.0)
    want_mean, want_var = mean + gain * (8.0 - mean), (1 - gain) * var
    # The filter beside the graph was moved by the odometry too.
    np.testing.assert_allclose(
        loc.model.filt.estimate().mean, [want_mean, 0], atol=0.15
    )
    if mode == "smoother":
        assert loc.answers_at_end
        b = loc.track()[-1]
    np.testing.assert_allclose(b.mean, [want_mean, 0.0], atol=0.15)
    np.testing.assert_allclose(b.cov, want_var * np.eye(2), rtol=0.1, atol=0.1)


def test_the_robust_fix_scores_a_position_alike_in_filter_and_graph():
    model = pf.RobustFix(FixModel(correlation_steps=2.0), "gm")
    evidence = OneFix([5.0, -3.0])
    points = np.array([[0.0, 0.0], [5.0, -3.0], [30.0, 10.0]])
    ll = model.log_likelihood(points, evidence, None).log_w
    (prior,) = model.priors(evidence, None, pf.Gaussian.isotropic([0, 0], 1)).priors
    noise = robust(gaussian(prior.cov), prior.kernel, prior.kernel_width)
    factor = gtsam.PriorFactorPoint2(X(0), prior.mean, noise)
    for p, want in zip(points, -ll, strict=True):
        values = gtsam.Values()
        values.insert(X(0), p)
        assert factor.error(values) == pytest.approx(want)


@pytest.mark.parametrize("mode", ["isam2", "smoother"])
def test_the_graph_follows_the_compare_all_evidence(mode):
    # Images every 2 m along x; the query's descriptor is nearest the images
    # around x = 20, so a graph predicted at x = 14 moves toward 20.
    xs = np.arange(0.0, 41.0, 2.0)
    amap = pf.AerialMap(np.c_[xs, np.zeros_like(xs)], np.c_[xs, np.zeros_like(xs)])
    query = np.array([20.0, 0.0])
    loc = FactorGraphLocalizer(mode, pf.CAPF(), aerial_map=amap)
    loc.start(pf.Gaussian.isotropic([14.0, 0.0], 4.0))
    b = loc.step(None, pf.DescriptorEvidence(amap, query))
    for _ in range(5):
        b = loc.step(
            pf.Motion.isotropic([0.0, 0.0], 0.5), pf.DescriptorEvidence(amap, query)
        )
    final = loc.track()[-1] if mode == "smoother" else b
    assert 16.0 < final.mean[0] < 22.0
    assert abs(final.mean[1]) < 1.0


class TwoFixes(OneFix):
    """The largest cluster (support 10) and a second one (support 5)."""

    def __init__(self, largest, second):
        super().__init__(largest, support=10)
        self.second = OneFix(second, support=5).fix

    def fixes(self, k, bandwidth):
        return (self.fix, self.second)


def _chain(n=30):
    return np.c_[np.arange(n) * 2.0, np.zeros(n)]


def _drive(loc, truth, evidence, sigma=0.3):
    loc.start(pf.Gaussian.isotropic(truth[0], 0.5))
    out = [loc.step(None, evidence[0])]
    for t in range(1, len(truth)):
        m = pf.Motion.isotropic(truth[t] - truth[t - 1], sigma)
        out.append(loc.step(m, evidence[t]))
    return out


@pytest.mark.parametrize("mode", ["isam2", "smoother"])
def test_the_mixture_follows_the_second_cluster_when_the_first_is_wrong(mode):
    truth = _chain()
    evidence = [OneFix(p) for p in truth]
    for t in range(10, 20):  # ten steps whose largest cluster is 60 m off
        evidence[t] = TwoFixes(truth[t] + [0.0, 60.0], truth[t])
    fm = FixModel(correlation_steps=1.0)
    mh = pf.MixtureFix(fm, hypotheses=3, null_area=1e6)
    single = pf.RobustFix(fm, kernel=None)
    err = {}
    for name, model in (("mh", mh), ("single", single)):
        loc = FactorGraphLocalizer(mode, model)
        beliefs = _drive(loc, truth, evidence)
        if mode == "smoother":
            beliefs = loc.track()
        err[name] = max(
            np.linalg.norm(b.mean - p) for b, p in zip(beliefs, truth, strict=True)
        )
    assert err["mh"] < 1.5  # on the second cluster, i.e. on the truth
    assert err["single"] > 10.0


def test_the_mixture_pulls_nothing_when_no_cluster_agrees():
    truth = _chain()
    evidence = [OneFix(p) for p in truth]
    for t in range(10, 20):
        evidence[t] = TwoFixes(truth[t] + [0.0, 80.0], truth[t] + [0.0, -90.0])
    mh = pf.MixtureFix(FixModel(correlation_steps=1.0), null_area=1e6)
    beliefs = _drive(FactorGraphLocalizer("isam2", mh), truth, evidence)
    err = [np.linalg.norm(b.mean - p) for b, p in zip(beliefs, truth, strict=True)]
    assert max(err) < 1.5


def test_a_heavy_far_cluster_does_not_silence_the_light_near_one():
    truth = _chain()
    # Every step: the largest cluster 40 m off, the second on the truth; the
    # odometry (σ 1 m) drifts 0.3 m a step sideways.
    evidence = [TwoFixes(p + np.array([0.0, 40.0]), p) for p in truth]
    fm = FixModel(correlation_steps=1.0)
    err = {}
    for choose_by in ("kernel", "gaussian"):
        mh = pf.MixtureFix(fm, null_area=1e6, kernel="gm", choose_by=choose_by)
        loc = FactorGraphLocalizer("isam2", mh)
        loc.start(pf.Gaussian.isotropic(truth[0], 0.5))
        beliefs = [loc.step(None, evidence[0])]
        for t in range(1, len(truth)):
            step = truth[t] - truth[t - 1] + [0.0, 0.3]
            beliefs.append(loc.step(pf.Motion.isotropic(step, 1.0), evidence[t]))
        err[choose_by] = np.linalg.norm(beliefs[-1].mean - truth[-1])
    # By the kernelled cost the heavy cluster's plateau wins and pulls nothing:
    # the track drifts (10.2 m after 30 steps); by the Gaussian the near
    # cluster holds it (1.3 m).
    assert err["kernel"] > 5.0
    assert err["gaussian"] < 2.0


def test_the_factor_and_the_filter_choose_alike_by_the_gaussian():
    fm = FixModel(correlation_steps=1.0)
    mh = pf.MixtureFix(
        fm, null_weight=0.1, null_area=1e5, kernel="gm", choose_by="gaussian"
    )
    (mix,) = mh.priors(TwoFixes([0.0, 0.0], [8.0, 0.0]), None, None).priors
    factor = FactorGraphLocalizer()._nodes.mixture_prior(X(0), mix)
    points = np.array([[0.5, 0.0], [7.0, 1.0], [4.0, 40.0]])  # first, second, null
    costs = []
    for p in points:
        values = gtsam.Values()
        values.insert(X(0), p)
        costs.append(factor.error(values))
    log_density = mix.log_density(points)
    np.testing.assert_allclose(
        np.array(costs) + log_density, costs[0] + log_density[0], atol=1e-9
    )


def test_the_max_mixture_factor_costs_the_best_terms_minus_log():
    fm = FixModel(correlation_steps=1.0)
    mh = pf.MixtureFix(fm, null_weight=0.1, null_area=1e5)
    (mix,) = mh.priors(TwoFixes([0.0, 0.0], [8.0, 0.0]), None, None).priors
    factor = FactorGraphLocalizer()._nodes.mixture_prior(X(0), mix)
    costs = []
    for p in ([0.5, 0.0], [7.0, 1.0], [4.0, 40.0]):
        values = gtsam.Values()
        values.insert(X(0), np.array(p))
        costs.append(factor.error(values))
    best = mix.log_terms(np.array([[0.5, 0.0], [7.0, 1.0], [4.0, 40.0]])).max(axis=1)
    # Each cost is −log(best term) up to one shared constant.
    np.testing.assert_allclose(np.array(costs) + best, costs[0] + best[0], atol=1e-9)


def test_a_kernelled_max_mixture_costs_the_kernels_loss():
    fm = FixModel(correlation_steps=1.0)
    mh = pf.MixtureFix(fm, hypotheses=1, null_weight=1e-9, null_area=1e9, kernel="gm")
    (mix,) = mh.priors(OneFix([0.0, 0.0]), None, None).priors
    factor = FactorGraphLocalizer()._nodes.mixture_prior(X(0), mix)
    info = np.linalg.inv(mix.covs[0])
    costs, losses = [], []
    for p in ([0.5, 0.0], [3.0, 1.0], [20.0, -5.0]):
        values = gtsam.Values()
        values.insert(X(0), np.array(p))
        costs.append(factor.error(values))
        losses.append(
            pf.robust_loss(np.array([np.array(p) @ info @ np.array(p)]), "gm")[0]
        )
    # The factor's cost is the GM loss plus one constant (its weight's offset).
    np.testing.assert_allclose(
        np.array(costs) - losses, costs[0] - losses[0], atol=1e-9
    )


@pytest.mark.parametrize("irls", [False, True])
def test_a_kernelled_max_mixtures_linear_step_by_its_loss_or_by_irls(irls):
    # One GM hypothesis (c = 1σ), σ 2 m, the position 4 m off (e = 2σ): the
    # Jacobian is √w·W with w = c⁴/(c² + e²)² = 1/25; the residual √(2ρ) = √0.8
    # (½‖r‖² the loss), or with IRLS √w·e = 0.4 — a lone step of 4 m, to the fix.
    mix = pf.MixturePrior(
        np.array([[4.0, 0.0]]),
        np.array([np.eye(2) * 4.0]),
        np.array([0.8]),
        0.2,
        1e6,
        "gm",
        None,
        "gaussian",
    )

    def position(values, key):
        return values.atPoint2(key), np.eye(2)

    factor = max_mixture_factor(X(0), mix, position, 2, irls=irls)
    values = gtsam.Values()
    values.insert(X(0), np.zeros(2))
    a, b = factor.linearize(values).jacobian()
    np.testing.assert_allclose(a[:2], 0.1 * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(b[:2], [0.4 if irls else np.sqrt(0.8), 0.0], atol=1e-12)
    step = np.linalg.lstsq(a[:2], b[:2], rcond=None)[0]
    assert step[0] == pytest.approx(4.0 if irls else 4.0 * np.sqrt(5.0))
    # The cost it reports is the loss either way: ½ · 4 / 5 plus the offset.
    assert factor.error(values) - 0.5 * b[2] ** 2 == pytest.approx(0.4)
