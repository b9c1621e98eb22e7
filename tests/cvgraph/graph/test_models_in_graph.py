"""The graph with each measurement model: its losses are GTSAM's, and its
priors do what the model says."""

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import X

import cvgraph_pf as pf
from cvgraph.graph import FactorGraphLocalizer, FixModel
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
