import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph.errors import CvgraphError
from cvgraph.graph import (
    MODES,
    FactorGraphLocalizer,
    FixModel,
    PoseMotion,
    world_covariance,
)
from cvgraph_pf.fixes import Fix


class FixedFix:
    """Evidence whose only answer is one given fix (or none)."""

    valid = True

    def __init__(self, mean, support=5, spread=1.0):
        self.mean = None if mean is None else np.asarray(mean, float)
        self.support, self.spread = support, spread

    def fixes(self, k, bandwidth):
        if self.mean is None:
            return ()
        return (
            Fix(
                self.mean,
                np.eye(2) * self.spread,
                self.support,
                np.arange(self.support),
                self.mean,
                k,
            ),
        )


def _chain(n=30, seed=0):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0, 0.1, n))
    steps = 2.0 * np.c_[np.cos(heading), np.sin(heading)]
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def _run(loc, truth, fixes, motion_sigma=1e-3):
    b = [loc.start(pf.Gaussian.isotropic(truth[0], 1e-3))]
    b[0] = loc.step(None, fixes[0])
    for t in range(1, len(truth)):
        m = pf.Motion.isotropic(truth[t] - truth[t - 1], motion_sigma)
        b.append(loc.step(m, fixes[t]))
    return b


@pytest.mark.parametrize("mode", MODES)
def test_a_noise_free_chain_returns_the_ground_truth(mode):
    truth = _chain()
    loc = FactorGraphLocalizer(mode, pf.RobustFix(kernel=None))
    beliefs = _run(loc, truth, [FixedFix(p) for p in truth])
    if mode == "smoother":
        beliefs = loc.track()
    np.testing.assert_allclose([b.mean for b in beliefs], truth, atol=1e-6)
    assert all(np.linalg.eigvalsh(b.cov)[0] > 0 for b in beliefs)


def test_a_robust_kernel_shrugs_off_an_outlier_fix():
    truth = _chain(40)
    fixes = [FixedFix(p) for p in truth]
    fixes[20] = FixedFix(truth[20] + [100.0, 0.0])  # 100 m off
    model = FixModel(floor_sigma=2.0, correlation_steps=1.0)
    moved = {}
    for kernel in ("gm", "cauchy", "dcs", "huber", None):
        loc = FactorGraphLocalizer("isam2", pf.RobustFix(model, kernel))
        beliefs = _run(loc, truth, fixes, motion_sigma=0.5)
        moved[kernel] = np.linalg.norm(beliefs[20].mean - truth[20])
    # Redescending kernels barely move; Huber less than least squares; L2 a lot.
    assert moved["gm"] < 1.0 and moved["dcs"] < 1.0 and moved["cauchy"] < 3.0
    assert moved["huber"] < moved[None] and moved[None] > 10.0


def test_the_online_mode_never_uses_future_evidence():
    truth = _chain(30)
    base = [FixedFix(np.add(p, [0.5, -0.3])) for p in truth]
    changed = list(base)
    changed[20] = FixedFix(truth[20] + [8.0, 8.0])
    a = _run(FactorGraphLocalizer("isam2"), truth, base, motion_sigma=0.5)
    b = _run(FactorGraphLocalizer("isam2"), truth, changed, motion_sigma=0.5)
    for t in range(20):
        np.testing.assert_array_equal(a[t].mean, b[t].mean)
        np.testing.assert_array_equal(a[t].cov, b[t].cov)
    assert np.linalg.norm(a[20].mean - b[20].mean) > 0.01


def test_steps_without_fixes_grow_the_band_like_dead_reckoning():
    truth = _chain(25)
    fixes = [FixedFix(truth[0])] + [FixedFix(None)] * (len(truth) - 1)
    beliefs = _run(FactorGraphLocalizer("isam2"), truth, fixes, motion_sigma=1.0)
    var = [b.cov[0, 0] for b in beliefs]
    assert all(np.diff(var) > 0.9) and all(np.diff(var) < 1.1)  # +1 m² per step


def test_gnc_smoother_rejects_outliers_and_reports_them():
    truth = _chain(40)
    fixes = [FixedFix(p) for p in truth]
    for t in (10, 25):
        fixes[t] = FixedFix(truth[t] + [60.0, -40.0])
    model = pf.RobustFix(FixModel(floor_sigma=1.0, correlation_steps=1.0))
    loc = FactorGraphLocalizer("smoother", model, gnc=True)
    _run(loc, truth, fixes, motion_sigma=0.5)
    track = loc.track()
    assert loc.n_outliers == 2
    err = np.linalg.norm(np.array([b.mean for b in track]) - truth, axis=1)
    assert err.max() < 0.5


def test_fix_covariance_model():
    fm = FixModel(
        pairing_sigma=3.0, floor_sigma=2.0, spread_weight=1.0, correlation_steps=1.0
    )
    one = Fix(np.zeros(2), np.zeros((2, 2)), 1, np.arange(1), np.zeros(2), 20)
    np.testing.assert_allclose(fm.covariance(one), np.eye(2) * (9.0 + 4.0))
    wide = Fix(np.zeros(2), np.diag([100.0, 16.0]), 4, np.arange(4), np.zeros(2), 20)
    np.testing.assert_allclose(
        fm.covariance(wide), np.diag([25.0, 4.0]) + 4.0 * np.eye(2)
    )


def test_bad_use_is_a_clear_error():
    with pytest.raises(CvgraphError, match=r"graph\.mode"):
        FactorGraphLocalizer("ekf")
    with pytest.raises(CvgraphError, match=r"RobustFix kernel"):
        FactorGraphLocalizer(model=pf.RobustFix(kernel="tukeyish"))
    with pytest.raises(CvgraphError, match=r"no priors"):
        FactorGraphLocalizer(model=object())
    loc = FactorGraphLocalizer()
    with pytest.raises(CvgraphError, match="call start"):
        loc.step(None, None)
    with pytest.raises(CvgraphError, match="positive definite"):
        loc.start(pf.Gaussian([0.0, 0.0], np.zeros((2, 2))))
    loc.start(pf.Gaussian.isotropic([0.0, 0.0], 1.0))
    with pytest.raises(CvgraphError, match="fix is not finite"):
        loc.step(None, FixedFix([np.nan, 0.0]))
    with pytest.raises(CvgraphError, match="expected a Motion"):
        loc.step(np.ones(2), None)


def test_the_localiser_meets_the_estimator_contract():
    assert isinstance(FactorGraphLocalizer(), pf.Estimator)


def _pose_motions(truth, sigma=1e-3, yaw_sigma=1e-3, cov=None):
    d = np.diff(truth, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    yaw = np.r_[yaw[0], yaw]
    return [
        PoseMotion(
            d[i],
            np.eye(2) * sigma**2 if cov is None else cov,
            yaw_from=yaw[i],
            yaw_to=yaw[i + 1],
            yaw_sigma=yaw_sigma,
        )
        for i in range(len(d))
    ]


@pytest.mark.parametrize("mode", MODES)
def test_pose2_odometry_on_a_noise_free_chain_returns_the_truth(mode):
    truth = _chain(25)
    loc = FactorGraphLocalizer(mode, pf.RobustFix(kernel=None), odometry="pose2")
    loc.start(pf.Gaussian.isotropic(truth[0], 1e-3))
    beliefs = [loc.step(None, FixedFix(truth[0]))]
    for t, m in enumerate(_pose_motions(truth), start=1):
        beliefs.append(loc.step(m, FixedFix(truth[t])))
    if mode == "smoother":
        beliefs = loc.track()
    np.testing.assert_allclose([b.mean for b in beliefs], truth, atol=1e-5)


def test_pose2_marginals_come_back_in_the_world_frame():
    # Driving north with odometry noise σx = 2, σy = 0.5 m in the world frame:
    # the band must stay wide in x, narrow in y (a body-frame marginal would swap).
    truth = np.c_[np.zeros(11), 2.0 * np.arange(11)]
    loc = FactorGraphLocalizer("isam2", odometry="pose2")
    loc.start(pf.Gaussian.isotropic(truth[0], 0.1))
    b = None
    for m in _pose_motions(truth, cov=np.diag([4.0, 0.25])):
        b = loc.step(m, None)
    np.testing.assert_allclose(np.diag(b.cov), [0.01 + 40.0, 0.01 + 2.5], rtol=0.02)


def test_world_covariance_turns_with_the_heading():
    body = np.diag([4.0, 1.0, 0.1])
    np.testing.assert_allclose(
        world_covariance(np.pi / 2, body), np.diag([1.0, 4.0]), atol=1e-12
    )
    np.testing.assert_allclose(world_covariance(0.0, body), np.diag([4.0, 1.0]))


def test_pose2_needs_headings():
    loc = FactorGraphLocalizer(odometry="pose2")
    loc.start(pf.Gaussian.isotropic([0.0, 0.0], 1.0))
    with pytest.raises(CvgraphError, match="needs a PoseMotion"):
        loc.step(pf.Motion.isotropic([1.0, 0.0], 1.0), None)
    with pytest.raises(CvgraphError, match=r"graph\.odometry"):
        FactorGraphLocalizer(odometry="se3")


def test_an_isam2_window_restarts_from_the_marginal_and_changes_little():
    """``window_steps`` bounds what iSAM2 holds on a long drive: a window
    longer than the drive changes nothing; a short one re-anchors and moves
    the causal track by little; ``track`` still covers every node."""
    from cvgraph.evidence.steps import DriveEvidence
    from cvgraph.harness.runs import draw_runs
    from cvgraph_pf.toy import toy_world

    world = toy_world(n_steps=600, dim=64, query_noise=0.5, seed=3)
    ev = DriveEvidence(world.aerial_map, world.queries)
    run = draw_runs(world.truth, 1, 1.0, 4.0, seed=0)[0]

    def causal(window):
        loc = FactorGraphLocalizer("isam2", window_steps=window)
        loc.start(run.prior)
        out = [loc.step(None, ev[0]).mean]
        out += [loc.step(m, ev[t]).mean for t, m in enumerate(run.motions, 1)]
        return np.array(out), loc

    whole, _ = causal(None)
    same, _ = causal(600)
    short, loc = causal(100)
    np.testing.assert_array_equal(whole, same)
    err = [np.linalg.norm(x - world.truth, axis=1).mean() for x in (whole, short)]
    assert abs(err[1] - err[0]) < 0.05 * err[0]
    assert not np.array_equal(whole, short)
    assert len(loc.track()) == 600
    for bad in (0, "sometimes", 2.5, True):
        with pytest.raises(CvgraphError, match="window_steps"):
            FactorGraphLocalizer("isam2", window_steps=bad)


def test_the_automatic_window_holds_a_paper_drive_whole_then_restarts(monkeypatch):
    """``window_steps: auto`` (the default): no restart in the first
    AUTO_HOLD_STEPS steps (5000: a paper drive is 2546), then one every
    AUTO_WINDOW_STEPS (here made 50 and 20 to keep the test short)."""
    from cvgraph.graph import localizer as lz

    assert lz.AUTO_HOLD_STEPS > 2546
    monkeypatch.setattr(lz, "AUTO_HOLD_STEPS", 50)
    monkeypatch.setattr(lz, "AUTO_WINDOW_STEPS", 20)

    def anchors(window, steps):
        loc = FactorGraphLocalizer("isam2", window_steps=window)
        loc.start(pf.Gaussian.isotropic([0.0, 0.0], 1.0))
        seen = []
        for _ in range(steps):
            loc.step(pf.Motion.isotropic([1.0, 0.0], 0.5), None)
            seen.append(loc._anchored_at)
        return sorted(set(seen) - {0})

    hold, window = lz.AUTO_HOLD_STEPS, lz.AUTO_WINDOW_STEPS
    assert FactorGraphLocalizer("isam2").window_steps == "auto"
    assert anchors("auto", hold - 1) == []
    assert anchors("auto", hold + 2 * window) == [
        hold,
        hold + window,
        hold + 2 * window,
    ]
    assert anchors(None, hold + window) == []
