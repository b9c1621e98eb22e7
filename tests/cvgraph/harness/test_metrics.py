import numpy as np
import pytest

from cvgraph.harness.methods import DeadReckoning
from cvgraph.harness.metrics import track_metrics
from cvgraph.harness.runs import draw_runs, run_estimator


def test_metrics_on_a_hand_made_track():
    truth = np.zeros((4, 2))
    mean = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 4.0], [0.0, 0.0]])
    cov = np.array([np.eye(2), np.eye(2) * 4, np.eye(2), np.eye(2)])
    m = track_metrics(truth, mean, cov)
    assert m.n_steps == 4
    assert m.mean_error == pytest.approx((1 + 2 + 5 + 0) / 4)
    assert m.rmse == pytest.approx(np.sqrt((1 + 4 + 25) / 4))
    assert m.max_error == 5.0
    # |ex| ≤ 3σx at every step but the third (3 ≤ 3 holds: inside); y fails there.
    assert m.within_3sigma_x == 1.0 and m.within_3sigma_y == 0.75
    assert m.nees == pytest.approx((1 + 1 + 25 + 0) / 4, rel=1e-4)
    # NEES per step 1, 1, 25, 0: three within 5.99, median 1.
    assert m.nees_within_95 == 0.75 and m.median_nees == pytest.approx(1.0, rel=1e-4)


def test_a_collapsed_wrong_estimate_has_a_huge_nees_not_nan():
    m = track_metrics(np.zeros((2, 2)), np.ones((2, 2)), np.zeros((2, 2, 2)))
    assert np.isfinite(m.nees) and m.nees > 1e5


def test_runs_share_noise_per_run_and_differ_between_runs():
    truth = np.c_[np.arange(10.0), np.zeros(10)]
    a = draw_runs(truth, 3, 1.0, 4.0, seed=7)
    b = draw_runs(truth, 3, 1.0, 4.0, seed=7)

    def dr(run):
        return run_estimator(DeadReckoning(), run, [None] * len(truth)).mean

    np.testing.assert_array_equal(dr(a[1]), dr(b[1]))
    assert not np.allclose(dr(a[0]), dr(a[1]))
    deltas = np.array([m.delta for m in a[1].motions])
    np.testing.assert_allclose(dr(a[1])[-1], a[1].prior.mean + deltas.sum(axis=0))
    np.testing.assert_allclose(a[0].prior.cov, 16 * np.eye(2))


def test_per_step_consistency_on_a_hand_made_track():
    truth = np.zeros((4, 2))
    mean = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 4.0], [0.0, 0.0]])
    cov = np.array([np.eye(2)] * 4)
    m = track_metrics(truth, mean, cov)
    # NEES per step 1, 4, 25, 0: three of four within the χ²₂ 95 % point 5.99.
    assert m.nees_within_95 == 0.75
    assert m.median_nees == pytest.approx(2.5, rel=1e-5)


def test_a_consistent_gaussian_track_has_95_percent_of_steps_inside():
    rng = np.random.default_rng(3)
    cov = np.array([[4.0, 1.0], [1.0, 2.0]])
    err = rng.multivariate_normal([0, 0], cov, 20000)
    m = track_metrics(np.zeros_like(err), err, np.broadcast_to(cov, (len(err), 2, 2)))
    assert m.nees_within_95 == pytest.approx(0.95, abs=0.005)
    assert m.median_nees == pytest.approx(2 * np.log(2), abs=0.03)
