import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import X

import cvgraph_pf as pf
from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.errors import CvgraphError
from cvgraph.graph import FixModel
from cvgraph.graph.imu import ImuLocalizer, ImuNoise, world_position_covariance
from cvgraph.graph.imu_gps import fuse_gps
from cvgraph.graph.imu_graph import ImuGraph, widened
from cvgraph.graph.vehicle import chord_heading, nhc_factor


@pytest.fixture(scope="module")
def kitti():
    return resolve("kitti_imu", load_config()).load()


def test_kitti_imu_is_in_the_registry(kitti):
    assert len(kitti.imu.t) > 40_000 and len(kitti.gps_t) > 400
    assert np.median(np.diff(kitti.imu.t)) == pytest.approx(0.01, rel=0.05)


def test_with_gps_the_estimate_follows_gps(kitti):
    out = fuse_gps(kitti, gps_sigma=1.0)
    err = np.linalg.norm(out["mean"] - out["gps"], axis=1)[10:]  # after convergence
    # Measured (GPS σ = 1 m): median 1.2 m, mean 2.2 m, 95th percentile 7.0 m.
    assert np.median(err) < 2.0 and err.mean() < 3.5 and np.percentile(err, 95) < 10.0


def test_without_gps_the_drift_stays_bounded_and_inside_the_band(kitti):
    out = fuse_gps(kitti, gps_sigma=1.0, withhold=(120.0, 150.0))
    held = out["withheld"]
    assert held.sum() >= 25
    err = out["mean"][held] - out["gps"][held]
    sigma = np.sqrt(np.diagonal(out["cov"][held], axis1=1, axis2=2))
    # Measured: 5.7 m mean, 17.6 m at worst after 30 s of IMU alone.
    assert np.linalg.norm(err, axis=1).max() < 30.0
    assert (np.abs(err) <= 3 * sigma).all(axis=1).mean() >= 0.95
    assert sigma[-1].min() > 5 * sigma[0].max()  # the band grows without GPS
    after = np.flatnonzero(held)[-1] + 5
    assert np.linalg.norm(out["mean"][after] - out["gps"][after]) < 5.0  # re-acquired


def test_pose_marginals_are_rotated_into_the_world_frame():
    # Body-frame translation σ = (2, 1): facing north (yaw 90°) it is σ = (1, 2).
    pose = gtsam.Pose3(gtsam.Rot3.Yaw(np.pi / 2), np.zeros(3))
    marginal = np.diag([0.1, 0.1, 0.1, 4.0, 1.0, 9.0])
    np.testing.assert_allclose(
        world_position_covariance(pose, marginal), np.diag([1.0, 4.0]), atol=1e-12
    )


class AtFix:
    """Evidence whose one cluster is at a given point."""

    valid = True

    def __init__(self, xy):
        m = np.asarray(xy, float)
        self.fix = pf.Fix(m, np.zeros((2, 2)), 5, np.arange(5), m, 20)

    def fixes(self, k, bandwidth):
        return (self.fix,)


def _straight_drive(
    est, evidence_at, start_off=(0.0, 0.0), start_sigma=1.0, odometry_after=1.0
):
    """10 s north-east at 10 m/s, images at 5 Hz, IMU at 100 Hz, no noise (a
    level body moving at constant velocity feels gravity alone), through
    ``est`` started ``start_off`` m from the truth with ``evidence_at(truth)``
    per image; its errors in metres. The velocity odometry's increments after
    the first are ``odometry_after`` times the true ones."""
    heading = np.pi / 4
    t_img = np.arange(51) * 0.2
    truth = 10.0 * t_img[:, None] * [np.cos(heading), np.sin(heading)]
    t_imu = np.arange(0.0, 10.0, 0.01)
    acc = np.tile([0.0, 0.0, 9.81], (len(t_imu), 1))
    gyro = np.zeros((len(t_imu), 3))
    est.start(pf.Gaussian.isotropic(truth[0] + np.asarray(start_off), start_sigma))
    beliefs = [est.step(None, evidence_at(truth[0]))]
    for i in range(1, len(t_img)):
        lo, hi = np.searchsorted(t_imu, [t_img[i - 1], t_img[i]])
        seg = pf.ImuSegment(
            t_img[i - 1], t_img[i], t_imu[lo:hi], acc[lo:hi], gyro[lo:hi]
        )
        delta = (truth[i] - truth[i - 1]) * (1.0 if i == 1 else odometry_after)
        motion = pf.ImuMotion.of(pf.Motion.isotropic(delta, 0.1), seg)
        beliefs.append(est.step(motion, evidence_at(truth[i])))
    return np.linalg.norm(np.array([b.mean for b in beliefs]) - truth, axis=1)


def _east_drive(est, start_off, fix_at, evidence=AtFix, seen=None):
    """12 s east at 10 m/s, noise-free IMU, through ``est`` started ``start_off``
    m from the truth (σ 0.5 m), with ``evidence(fix_at(i, truth_i))`` per
    image (a fix there); the truth and the last belief (every step's appended
    to ``seen`` when given)."""
    t_img = np.arange(61) * 0.2
    truth = 10.0 * t_img[:, None] * [1.0, 0.0]
    t_imu = np.arange(0.0, 12.0, 0.01)
    acc = np.tile([0.0, 0.0, 9.81], (len(t_imu), 1))
    gyro = np.zeros((len(t_imu), 3))
    est.start(pf.Gaussian.isotropic(truth[0] + start_off, 0.5))
    est.step(None, evidence(fix_at(0, truth[0])))
    for i in range(1, len(t_img)):
        lo, hi = np.searchsorted(t_imu, [t_img[i - 1], t_img[i]])
        seg = pf.ImuSegment(
            t_img[i - 1], t_img[i], t_imu[lo:hi], acc[lo:hi], gyro[lo:hi]
        )
        motion = pf.ImuMotion.of(pf.Motion.isotropic(truth[i] - truth[i - 1], 0.1), seg)
        belief = est.step(motion, evidence(fix_at(i, truth[i])))
        if seen is not None:
            seen.append(belief)
    return truth, belief


def test_the_imu_method_recovers_a_straight_noise_free_drive():
    model = pf.RobustFix(FixModel(correlation_steps=1.0, floor_sigma=1.0))
    est = ImuGraph(model, ImuNoise(gravity=9.81, gyro_bias_prior=1e-3))
    err = _straight_drive(est, AtFix)
    # Each fix alone is good to 3.4 m (σ); the IMU graph holds to 11 cm.
    assert err.max() < 0.25 and err.mean() < 0.1


def _tiles_every_2_m():
    g = np.arange(-10.0, 81.0, 2.0)
    tiles = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    return pf.AerialMap(tiles, tiles)


@pytest.mark.parametrize("site", ["grid", "filter"])
def test_the_imu_method_follows_the_compare_all_evidence(site):
    # Aerial images every 2 m around the drive, each described by its own
    # geotag, and the query by the truth: the compare-all likelihood peaks
    # at the truth. Started 3 m off (σ 4 m), the sites pull the chain in.
    amap = _tiles_every_2_m()
    model = pf.CAPF()
    if site == "filter":
        model = pf.FilterSite(pf.ParticleFilter(amap, model, 500, rng=0))
    est = ImuGraph(model, ImuNoise(gravity=9.81, gyro_bias_prior=1e-3), amap)
    err = _straight_drive(
        est, lambda xy: pf.DescriptorEvidence(amap, xy), (3.0, -3.0), 4.0
    )
    assert err[0] > 4.0 and err[-10:].max() < 1.0


def test_the_imu_methods_filter_site_moves_by_the_velocity_odometry():
    # The velocity odometry says the car stopped after its first increment;
    # the noise-free IMU says it goes on at 10 m/s. The site's filter moves by
    # the odometry, as the velocity graphs' does, so it stays near the start;
    # the chain, which takes its sites, is drawn after it: imu:capf trusts
    # the odometry as well as the IMU (with a true odometry both stay on the
    # truth, the test above).
    amap = _tiles_every_2_m()
    site = pf.FilterSite(pf.ParticleFilter(amap, pf.CAPF(), 500, rng=0))
    est = ImuGraph(site, ImuNoise(gravity=9.81, gyro_bias_prior=1e-3), amap)
    err = _straight_drive(
        est, lambda xy: pf.DescriptorEvidence(amap, xy), odometry_after=0.0
    )
    first = 2.0 * np.array([np.cos(np.pi / 4), np.sin(np.pi / 4)])
    assert np.linalg.norm(site.filt.estimate().mean - first) < 5.0
    assert err[-1] > 50.0 and err[:3].max() < 1.0


def test_a_filter_sites_site_is_its_update_over_its_own_prediction():
    # The chain gets N(filter posterior) / N(filter prediction), about the
    # IMU's prediction: with the filter's moments read at each step, the
    # prior handed to the chain is exactly that division.
    amap = _tiles_every_2_m()
    site = pf.FilterSite(pf.ParticleFilter(amap, pf.CAPF(), 500, rng=0))
    seen, posteriors = [], []
    real, update = site.priors, site.filt.update

    def updated(evidence):
        update(evidence)
        posteriors.append(site.filt.estimate())  # before any resampling

    def spy(evidence, aerial_map, predicted):
        before = site.prediction()
        out = real(evidence, aerial_map, predicted)
        seen.append((before, predicted, posteriors[-1], out))
        return out

    site.priors, site.filt.update = spy, updated
    est = ImuGraph(site, ImuNoise(gravity=9.81, gyro_bias_prior=1e-3), amap)
    _straight_drive(est, lambda xy: pf.DescriptorEvidence(amap, xy))
    for before, divisor, after, out in seen[1:]:
        assert np.allclose(divisor.mean, before.mean)
        assert np.allclose(divisor.cov, before.cov)
        (s,) = out.priors
        want = np.linalg.inv(after.cov) - np.linalg.inv(before.cov)
        assert np.allclose(s.info, want, rtol=1e-6, atol=1e-9)


def test_the_imu_localizer_predicts_where_its_next_key_starts():
    # A level body at 10 m/s east, noise-free: the prediction 0.2 s on is 2 m
    # east, and it is where step() then puts the key without a fix.
    loc = ImuLocalizer(ImuNoise(gravity=9.81))
    loc.start(0.0, np.zeros(3), np.eye(3) * 0.01, np.array([10.0, 0.0, 0.0]), 0.0, 0.01)
    t_imu = np.arange(0.0, 0.2, 0.01)
    acc = np.tile([0.0, 0.0, 9.81], (len(t_imu), 1))
    gyro = np.zeros((len(t_imu), 3))
    ahead = loc.predict(0.2, t_imu, acc, gyro)
    np.testing.assert_allclose(ahead, [2.0, 0.0], atol=1e-6)
    belief = loc.step(0.2, t_imu, acc, gyro)
    np.testing.assert_allclose(belief.mean, ahead, atol=1e-3)


def test_the_imu_method_needs_the_imu_and_position_priors():
    with pytest.raises(CvgraphError, match="models with position priors"):
        ImuGraph(pf.CAPF().log_likelihood)
    est = ImuGraph(pf.RobustFix())
    est.start(pf.Gaussian.isotropic([0.0, 0.0], 1.0))
    with pytest.raises(CvgraphError, match="needs the drive's IMU"):
        est.step(pf.Motion.isotropic([1.0, 0.0], 0.1), None)


@pytest.mark.parametrize("lost_steps", [25, None])
def test_an_imu_graph_that_is_off_re_anchors_on_fixes_that_agree(lost_steps):
    # Started 80 m off with a confident prior: every fix is far beyond the
    # kernel's reach, the stiff IMU chain would never come back by itself.
    model = pf.RobustFix(FixModel(correlation_steps=1.0))
    est = ImuGraph(model, ImuNoise(gravity=9.81), lost_steps=lost_steps)
    truth, belief = _east_drive(est, [0.0, 80.0], lambda i, xy: xy)
    if lost_steps is None:  # no re-anchor: still far off
        assert est.reanchors == 0
        assert np.linalg.norm(belief.mean - truth[-1]) > 20.0
    else:
        assert est.reanchors == 1
        assert np.linalg.norm(belief.mean - truth[-1]) < 2.0


def _site_chain(max_jump_m=50.0, relocate=True):
    """An IMU chain with a compare-all filter site over 2-m tiles around the
    east drive (each tile described by its geotag), and a fix relocaliser."""
    g = np.arange(-10.0, 131.0, 2.0)
    tiles = np.stack(np.meshgrid(g, g[:51]), axis=-1).reshape(-1, 2)
    amap = pf.AerialMap(tiles, tiles)
    site = pf.FilterSite(pf.ParticleFilter(amap, pf.CAPF(), 500, rng=0))
    relocaliser = pf.RobustFix(FixModel(correlation_steps=1.0)) if relocate else None
    est = ImuGraph(
        site,
        ImuNoise(gravity=9.81),
        amap,
        max_jump_m=max_jump_m,
        relocaliser=relocaliser,
    )
    return est, site, amap


@pytest.mark.parametrize("relocate", [True, False])
def test_a_filter_sites_chain_that_is_off_re_anchors_with_its_filter(relocate):
    # Started 80 m off with a confident prior, the site's filter beside the
    # chain: both are off, so they agree, and the compare-all evidence is
    # flat that far out. The relocaliser's fixes (the same evidence's
    # mean-shift clusters, here at the truth) find the pair lost, and both
    # restart there; without one nothing tells them.
    est, site, amap = _site_chain(relocate=relocate)
    truth, belief = _east_drive(
        est, [0.0, 80.0], lambda i, xy: xy, lambda xy: pf.DescriptorEvidence(amap, xy)
    )
    if not relocate:  # the compare-all pull alone: still 18 m off after 12 s
        assert est.reanchors == 0 and np.linalg.norm(belief.mean - truth[-1]) > 10.0
        return
    assert est.reanchors == 1 and est.reanchor_jumps[0] > 50.0
    assert np.linalg.norm(belief.mean - truth[-1]) < 2.0
    assert np.linalg.norm(site.filt.estimate().mean - truth[-1]) < 2.0


class _ComparedAt(pf.DescriptorEvidence):
    """Compare-all evidence at the query's place, its one cluster at ``fix``."""

    def __init__(self, amap, query, fix):
        super().__init__(amap, np.asarray(query, float))
        self._fix = AtFix(fix).fix

    def fixes(self, k, bandwidth):
        return (self._fix,)


@pytest.mark.parametrize("max_jump_m", [None, 400.0, 200.0])
def test_a_filter_sites_chain_obeys_the_fix_chains_jump_bound(max_jump_m):
    # The parallel-street run of the next test, a site's chain: the one bound
    # (imu.reanchor_max_m) decides whether it follows 25 agreeing fixes 300 m
    # off, as it does for a fix chain.
    est, _, amap = _site_chain(max_jump_m=max_jump_m)
    north = np.array([0.0, 300.0])
    _east_drive(
        est,
        [0.0, 0.0],
        lambda i, xy: (xy, xy + north if i > 30 else xy),
        lambda pair: _ComparedAt(amap, *pair),
    )
    if max_jump_m is None or max_jump_m > 300.0:
        assert est.reanchors == 1
        assert est.reanchor_jumps[0] == pytest.approx(300.0, abs=5.0)
    else:
        assert est.reanchors == 0 and len(est.refused_jumps) == 6


@pytest.mark.parametrize("max_jump_m", [100.0, None])
def test_a_sound_imu_chain_does_not_jump_to_a_far_run_of_wrong_fixes(max_jump_m):
    # Right fixes for 6 s, then 6 s of fixes 300 m north that agree with each
    # other (a parallel street of a repetitive city): a chain that agreed with
    # 30 fixes is not carried away when the jump is bounded.
    model = pf.RobustFix(FixModel(correlation_steps=1.0))
    est = ImuGraph(model, ImuNoise(gravity=9.81), max_jump_m=max_jump_m)
    truth, belief = _east_drive(
        est, [0.0, 0.0], lambda i, xy: xy + np.array([0.0, 300.0]) if i > 30 else xy
    )
    off = np.linalg.norm(belief.mean - truth[-1])
    if max_jump_m is None:
        assert est.reanchors == 1 and off > 250.0
        assert est.reanchor_jumps[0] == pytest.approx(300.0, abs=5.0)
    else:
        assert est.reanchors == 0 and off < 2.0
        assert min(est.refused_jumps) == pytest.approx(300.0, abs=5.0)


def test_a_chain_that_never_agreed_may_jump_any_distance():
    # The 80 m wrong start of the re-anchor test, the jump bounded to 50 m:
    # the chain never took a fix inside the gate, so it still re-anchors.
    model = pf.RobustFix(FixModel(correlation_steps=1.0))
    est = ImuGraph(model, ImuNoise(gravity=9.81), max_jump_m=50.0)
    truth, belief = _east_drive(est, [0.0, 80.0], lambda i, xy: xy)
    assert est.reanchors == 1 and est.reanchor_jumps[0] > 50.0
    assert np.linalg.norm(belief.mean - truth[-1]) < 2.0
    with pytest.raises(CvgraphError, match=r"imu\.reanchor_max_m"):
        ImuGraph(model, max_jump_m=0.0)


def test_a_sound_chain_judges_its_fixes_where_the_imu_puts_the_key():
    # Fixes at the truth, σ 0.5 m, on a drive that moves 2 m between images:
    # judged against the last key instead of this one's prediction, every
    # right fix would lie 4σ off (beyond the 3σ gate), and 25 of them,
    # agreeing, would re-anchor a sound chain.
    fixes = FixModel(correlation_steps=1.0, floor_sigma=0.5, pairing_sigma=0.0)
    est = ImuGraph(pf.RobustFix(fixes), ImuNoise(gravity=9.81))
    truth, belief = _east_drive(est, [0.0, 0.0], lambda i, xy: xy)
    assert est.reanchors == 0 and est._agreed == len(truth) - 1
    assert est.runaways == 0
    assert np.linalg.norm(belief.mean - truth[-1]) < 0.5


def test_a_chain_pulled_into_running_away_starts_again_where_it_is():
    # One fix 300 m north of the truth (σ 1 m, no kernel, as the paper's ppf
    # Gaussian has none) on the east drive whose other fixes are at the
    # truth: the pull gives the chain hundreds of m/s, and left alone it
    # swings up to 430 m off and ends 7.3 m off (measured); started again
    # once it is faster than a road vehicle, it is 14.5 m off at worst and
    # ends 0.16 m off.
    def far_once(i, xy):
        return xy + ([0.0, 300.0] if i == 30 else 0.0)

    fixes = FixModel(correlation_steps=1.0, floor_sigma=1.0, pairing_sigma=0.0)
    errors = {}
    for cap in (ImuGraph.MAX_SPEED, np.inf):
        est = ImuGraph(  # no lost test: the guard alone
            pf.RobustFix(fixes, kernel=None), ImuNoise(gravity=9.81), lost_steps=None
        )
        est.MAX_SPEED = cap
        seen = []
        truth, _ = _east_drive(est, [0.0, 0.0], far_once, seen=seen)
        errors[cap] = np.linalg.norm([b.mean for b in seen] - truth[1:], axis=1)
        assert est.runaways == (1 if cap < np.inf else 0)
    guarded, loose = errors[ImuGraph.MAX_SPEED], errors[np.inf]
    assert guarded.max() < 20.0 and guarded[-1] < 1.0
    assert loose.max() > 100.0 and loose[-1] > 3.0


def test_an_innovation_kernel_widens_by_the_worst_directions_ratio():
    # Fix σ 1 m east, 2 m north; prediction variance 3 m² east, none north:
    # east's innovation is 2σ of the fix, north's 1σ, so the width doubles.
    fix = pf.PositionPrior(np.zeros(2), np.diag([1.0, 4.0]), "gm", 1.5)
    assert widened(fix, np.diag([3.0, 0.0])).kernel_width == pytest.approx(3.0)
    assert widened(fix, np.zeros((2, 2))).kernel_width == pytest.approx(1.5)
    plain = pf.PositionPrior(np.zeros(2), np.eye(2))
    assert widened(plain, np.eye(2) * 8.0) is plain
    with pytest.raises(CvgraphError, match=r"imu\.kernel_by"):
        ImuGraph(pf.RobustFix(), kernel_by="state")


class WrongThenRight:
    """Evidence whose largest cluster lies ``off`` from the truth and whose
    second is at it."""

    valid = True

    def __init__(self, xy, off):
        m = np.asarray(xy, float)
        self.found = (
            pf.Fix(m + off, np.zeros((2, 2)), 10, np.arange(10), m + off, 20),
            pf.Fix(m, np.zeros((2, 2)), 5, np.arange(5), m, 20),
        )

    def fixes(self, k, bandwidth):
        return self.found


def test_the_imu_mixture_follows_a_second_cluster_where_the_fix_runs_off():
    # The straight drive; each step's largest cluster 5 m north of the truth
    # (2σ of its 2.5 m), its second at the truth.
    fm = FixModel(correlation_steps=1.0, floor_sigma=1.0)
    errors, reanchors = {}, {}
    for name, model in [
        ("fix", pf.RobustFix(fm)),
        ("mh", pf.MixtureFix(fm, null_area=1e6, kernel="gm")),
    ]:
        est = ImuGraph(model, ImuNoise(gravity=9.81, gyro_bias_prior=1e-3))
        errors[name] = _straight_drive(est, lambda xy: WrongThenRight(xy, [0.0, 5.0]))
        reanchors[name] = est.reanchors
    # Measured: mh within 11 cm throughout. The fix's pull turns the chain's
    # heading, past the kernel's reach it runs off, and the re-anchor (25
    # fixes that agree) puts it back on the wrong cluster, 5 m off.
    assert errors["mh"].max() < 0.25 and reanchors["mh"] == 0
    assert errors["fix"].max() > 20.0 and errors["fix"][-1] > 4.0
    assert reanchors["fix"] == 1


def test_the_non_holonomic_constraint_by_hand():
    # An arc of radius 20 m turning 0.4 rad: its chord, 2R sin 0.2 long at
    # 0.2 rad, costs nothing; a step 1 m longer along it nothing either (the
    # length is the IMU's to say); 0.3 m across it and 0.2 m up cost
    # ½ (0.3² + 0.2²) / 0.1² = 6.5.
    radius, turn = 20.0, 0.4
    length = 2 * radius * np.sin(turn / 2)
    factor = nhc_factor(1, gtsam.Rot3.Yaw(turn), length, 0.1)
    along = np.array([np.cos(turn / 2), np.sin(turn / 2), 0.0])
    across = np.array([-np.sin(turn / 2), np.cos(turn / 2), 0.0])
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3())
    for end, cost in [
        (along * length, 0.0),
        (along * (length + 1.0), 0.0),
        (along * length + 0.3 * across + [0.0, 0.0, 0.2], 6.5),
    ]:
        values.insert_or_assign(X(1), gtsam.Pose3(gtsam.Rot3.Yaw(turn), end))
        assert factor.error(values) == pytest.approx(cost, abs=1e-5)


def test_a_steps_chord_goes_the_way_the_vehicle_went():
    # 0.2 s in 1001 samples. An arc at a steady 10 m/s turning 1 rad/s: half
    # the turn, 0.1 rad. A 90° corner taken at the step's middle sample at a
    # steady speed: 45°. The same corner from rest at a steady 5 m/s²: the
    # distance after the corner is 3 times that before it, atan 3 = 71.57°
    # (the midpoint rule is exact for the speed; 0.01° for the corner sample).
    n = 1001
    dt = np.full(n, 0.2 / n)
    assert chord_heading(np.ones(n), np.zeros(n), dt, 10.0) == pytest.approx(0.1)
    corner = np.zeros(n)
    corner[n // 2] = (np.pi / 2) / dt[0]
    assert np.degrees(chord_heading(corner, np.zeros(n), dt, 10.0)) == pytest.approx(
        45.0
    )
    from_rest = np.degrees(chord_heading(corner, np.full(n, 5.0), dt, 0.0))
    assert from_rest == pytest.approx(np.degrees(np.arctan(3.0)), abs=0.02)
    assert chord_heading(np.ones(n), np.zeros(n), dt, 0.0) is None  # standing


def test_a_ground_vehicles_constraints_keep_a_pulled_chain_from_running_off():
    # The straight drive whose every fix is 5 m north of the truth (2σ): the
    # plain chain turns and runs off (test above); level at the start, or
    # held to its heading by the non-holonomic constraint, it follows the
    # fixes' offset and no farther. Measured: 5.95 / 6.12 / 6.00 m at worst.
    fm = FixModel(correlation_steps=1.0, floor_sigma=1.0)
    for vehicle in [
        {"level_sigma": 0.02},
        {"nhc_sigma": 0.1},
        {"level_sigma": 0.02, "nhc_sigma": 0.1},
    ]:
        noise = ImuNoise(gravity=9.81, gyro_bias_prior=1e-3, **vehicle)
        est = ImuGraph(pf.RobustFix(fm), noise, lost_steps=None)
        err = _straight_drive(est, lambda xy: WrongThenRight(xy, [0.0, 5.0]))
        assert err.max() < 7.0, vehicle
        est = ImuGraph(pf.RobustFix(fm), noise)
        assert _straight_drive(est, AtFix).max() < 0.25, vehicle  # right fixes


@pytest.mark.parametrize("plane_sigma, height", [(None, 4.0), (0.1, 0.5)])
def test_on_a_plane_a_keys_height_stays_the_starts(plane_sigma, height):
    # An accelerometer reading 0.1 m/s² too much upwards that the bias prior
    # (1e-4) cannot absorb: alone the chain climbs ½·0.1·10² = 5 m in 10 s;
    # on a plane (σ 0.1 m) it stays within 0.5 m (measured: 4.90 m, 0.25 m).
    noise = ImuNoise(gravity=9.81, acc_bias_prior=1e-4, plane_sigma=plane_sigma)
    loc = ImuLocalizer(noise)
    loc.start(0.0, np.zeros(3), np.eye(3), velocity=np.zeros(3), velocity_sigma=0.01)
    t_imu = np.arange(0.0, 10.0, 0.01)
    acc = np.tile([0.0, 0.0, 9.91], (len(t_imu), 1))
    for k in range(1, 51):
        lo, hi = np.searchsorted(t_imu, [(k - 1) * 0.2, k * 0.2])
        loc.step(k * 0.2, t_imu[lo:hi], acc[lo:hi], np.zeros((hi - lo, 3)))
    z = loc._isam.calculateEstimatePose3(X(loc.k)).translation()[2]
    assert (abs(z) > height) if plane_sigma is None else (abs(z) < height)


def _curving_drive(window_steps, n=60):
    """12 s at 10 m/s on a gently weaving road, synthcity's IMU noise and 3 m
    fixes every 0.2 s, through an ``ImuLocalizer``: its beliefs and the truth."""
    rng = np.random.default_rng(3)
    noise = ImuNoise.from_config(load_config().imu)
    loc = ImuLocalizer(noise, kernel="gm", window_steps=window_steps)
    loc.start(0.0, np.zeros(3), np.eye(3), np.array([10.0, 0, 0]), 0.0, 0.5)
    t_imu = np.arange(0.0, n * 0.2 + 1, 0.01)
    rate = 0.1 * np.sin(t_imu / 3)
    acc = np.c_[np.zeros(len(t_imu)), 10.0 * rate, np.full(len(t_imu), 9.81)]
    acc += rng.normal(0, 0.05, acc.shape)
    gyro = np.c_[np.zeros((len(t_imu), 2)), rate] + rng.normal(0, 0.004, acc.shape)
    yaw = np.cumsum(rate) * 0.01
    xy = np.cumsum(10 * np.c_[np.cos(yaw), np.sin(yaw)] * 0.01, axis=0)
    beliefs, truth = [], []
    for k in range(1, n + 1):
        lo, hi = np.searchsorted(t_imu, [(k - 1) * 0.2, k * 0.2])
        fix = xy[hi] + rng.normal(0, 3, 2)
        beliefs.append(
            loc.step(k * 0.2, t_imu[lo:hi], acc[lo:hi], gyro[lo:hi], fix, np.eye(2) * 9)
        )
        truth.append(xy[hi])
    return beliefs, np.array(truth)


def test_a_windowed_imu_graph_restarts_from_its_marginal_and_changes_little():
    # Restarted every 10 keys from the newest key's joint marginal, the
    # localizer gives the whole drive's beliefs to within 0.25 m and 2 % in σ
    # (measured: 0.14 m, 1.1 %; identical until the whole graph relinearises
    # keys the window no longer holds), and no worse an error.
    whole, truth = _curving_drive(None)
    windowed, _ = _curving_drive(10)
    for a, b in zip(whole, windowed, strict=True):
        assert np.linalg.norm(a.mean - b.mean) < 0.25
        assert np.sqrt(np.diag(b.cov)) == pytest.approx(
            np.sqrt(np.diag(a.cov)), rel=0.02
        )
    for a, b in zip(whole[:10], windowed[:10], strict=True):
        assert np.linalg.norm(a.mean - b.mean) < 1e-3
    err = [
        np.linalg.norm(np.array([b.mean for b in bs]) - truth, axis=1).mean()
        for bs in (whole, windowed)
    ]
    assert err[1] < 1.1 * err[0]
    with pytest.raises(CvgraphError, match=r"imu\.window_steps"):
        ImuLocalizer(window_steps=0)


def _alias_then_truth(redecide_steps, n=20):
    """4 s east at 10 m/s, noise-free IMU, through an ``ImuLocalizer`` started
    10 m north of the truth (σ 10 m): each key a plain fix at the truth (σ
    1 m) and a two-hypothesis mixture (σ 3 m), the truth and an alias 12 m
    north of it. The last error, each held mixture's choice, the localizer."""
    loc = ImuLocalizer(
        ImuNoise(gravity=9.81, gyro_bias_prior=1e-3), redecide_steps=redecide_steps
    )
    t_img = np.arange(n + 1) * 0.2
    truth = np.c_[10.0 * t_img, np.zeros_like(t_img)]
    t_imu = np.arange(0.0, t_img[-1], 0.01)
    acc = np.tile([0.0, 0.0, 9.81], (len(t_imu), 1))
    gyro = np.zeros((len(t_imu), 3))
    cov = np.diag([100.0, 100.0, 1.0])
    loc.start(0.0, np.r_[0.0, 10.0, 0.0], cov, np.r_[10.0, 0, 0], 0.0, 0.1)
    for i in range(1, n + 1):
        lo, hi = np.searchsorted(t_imu, [t_img[i - 1], t_img[i]])
        mix = pf.MixturePrior(
            np.array([truth[i], truth[i] + [0.0, 12.0]]),
            np.array([np.eye(2) * 9.0] * 2),
            np.array([0.5, 0.5]),
            null_weight=0.01,
            null_area=1e6,
        )
        b = loc.step(
            t_img[i], t_imu[lo:hi], acc[lo:hi], gyro[lo:hi], truth[i], np.eye(2), (mix,)
        )
    return np.linalg.norm(b.mean - truth[-1]), [h.choice for h in loc._held], loc


def test_a_committed_hypothesis_is_chosen_again_at_the_keys_new_estimate():
    # The first key's prediction, 10 m north, lies nearer the alias; the
    # plain fixes then pull the chain to the truth. Committed, key 1 keeps the
    # alias (measured: 0.10 m off at the end); chosen again over the last 5
    # keys, its factor is swapped once for the truth's (0.05 m).
    err_kept, kept, loc = _alias_then_truth(None)
    assert kept == [0] and loc.redecisions == 0  # only the newest key is held
    err_again, again, loc = _alias_then_truth(5)
    assert set(again) == {0} and len(again) == 6 and loc.redecisions == 1
    assert err_again < 0.7 * err_kept
    for bad in (
        lambda: ImuLocalizer(redecide_steps=0),
        lambda: ImuGraph(pf.MixtureFix(FixModel()), redecide_steps=-1),
    ):
        with pytest.raises(CvgraphError, match=r"imu\.redecide_steps"):
            bad()


def _pulled_once(optimizer):
    """2 s east at 10 m/s, noise-free IMU, a fix at the truth every key (σ 1
    m) until the last, whose fix lies 100 m north (σ 0.1 m, no kernel): the
    last key's belief after that one update."""
    loc = ImuLocalizer(
        ImuNoise(gravity=9.81, gyro_bias_prior=1e-3), optimizer=optimizer
    )
    t = np.arange(0.0, 2.01, 0.01)
    acc, gyro = np.tile([0.0, 0.0, 9.81], (len(t), 1)), np.zeros((len(t), 3))
    loc.start(0.0, np.zeros(3), np.eye(3) * 0.01, np.r_[10.0, 0, 0], 0.0, 0.1)
    for k in range(1, 11):
        lo, hi = np.searchsorted(t, [(k - 1) * 0.2, k * 0.2])
        fix, cov = (
            (np.r_[2.0 * k, 0.0], np.eye(2))
            if k < 10
            else ([20.0, 100.0], np.eye(2) * 0.01)
        )
        belief = loc.step(k * 0.2, t[lo:hi], acc[lo:hi], gyro[lo:hi], fix, cov)
    return belief.mean - [20.0, 0.0]


def test_a_dogleg_step_moves_a_pulled_chain_less_than_gauss_newton():
    # Measured: Gauss–Newton's one step overshoots to (16.4, 5.8) m off the
    # truth; Powell's dogleg, its trust region starting at 1, to (0.2, 1.7).
    gn, dogleg = _pulled_once("gauss-newton"), _pulled_once("dogleg")
    assert np.linalg.norm(dogleg) < 3.0 < 10.0 < np.linalg.norm(gn)
    for bad in (
        lambda: ImuLocalizer(optimizer="lm"),
        lambda: ImuGraph(pf.MixtureFix(FixModel()), optimizer="lm"),
    ):
        with pytest.raises(CvgraphError, match=r"imu\.optimizer"):
            bad()
