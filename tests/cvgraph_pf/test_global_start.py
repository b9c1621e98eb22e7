"""The global start: hypotheses from the first queries' clusters, scored by the
evidence, the wrapped estimator started where one hypothesis wins."""

import numpy as np

from cvgraph_pf import AerialMap, Fix, FixModel, Gaussian, MixtureFix, Motion
from cvgraph_pf.global_start import GlobalStart


class Clusters:
    """Evidence whose fixes are given clusters (support 8, then 4)."""

    valid = True

    def __init__(self, *means):
        self.found = tuple(
            Fix(
                np.asarray(m, float),
                np.zeros((2, 2)),
                s,
                np.arange(s),
                np.asarray(m, float),
                20,
            )
            for m, s in zip(means, (8, 4, 4), strict=False)
        )

    def fixes(self, k, bandwidth):
        return self.found

    def distances(self, indices):
        raise AssertionError

    def top_k(self, k):
        raise AssertionError


class Recorder:
    """A stand-in estimator that records how it was started and stepped."""

    def start(self, prior):
        self.prior, self.seen = prior, []
        return None

    def step(self, motion, evidence):
        from cvgraph_pf import Belief

        self.seen.append((motion, evidence))
        return Belief(np.asarray(self.prior.mean), np.asarray(self.prior.cov))


AMAP = AerialMap(np.array([[0.0, 0.0], [1000.0, 1000.0]]), np.eye(2))
MODEL = MixtureFix(FixModel(correlation_steps=1.0), null_area=1e6)


def _drive(start, evidence_at):
    truth = np.c_[np.arange(40) * 3.0, np.zeros(40)] + [200.0, 300.0]
    inner = Recorder()
    gs = GlobalStart(lambda: inner, AMAP, MODEL, min_steps=5, margin=20.0)
    gs.start(Gaussian.isotropic([0.0, 0.0], 1.0))
    given = [(None, evidence_at(0, truth[0]))]
    gs.step(*given[0])
    for t in range(1, len(truth)):
        given.append(
            (Motion.isotropic(truth[t] - truth[t - 1], 0.1), evidence_at(t, truth[t]))
        )
        gs.step(*given[-1])
    gs.given = given
    return gs, inner, truth


def test_wrong_first_fixes_do_not_decide_and_the_right_start_wins():
    def evidence_at(t, here):
        if t < 3:  # the first three queries retrieve somewhere else
            return Clusters(here + np.array([400.0, -250.0]), here - [300.0, -90.0])
        # then right, with a second cluster that the odometry does not follow
        return Clusters(
            here + np.array([1.0, -1.0]), here + np.array([0.0, 150.0 + 40 * t])
        )

    gs, inner, truth = _drive("global", evidence_at)
    assert gs.converged_step is not None and 5 <= gs.converged_step < 15
    step = gs.converged_step
    # Started where the winning hypothesis puts step 0, then replayed over
    # every step seen: the same motions and evidence, in order, none twice.
    assert np.linalg.norm(inner.prior.mean - truth[0]) < 3.0
    assert len(inner.seen) == len(truth)
    for (m, e), (gm, ge) in zip(inner.seen, gs.given, strict=True):
        assert m is gm and e is ge
    assert gs.converged_metres == np.sum(
        np.linalg.norm(np.diff(truth[: step + 1], axis=0), axis=1)
    )


def test_evidence_that_never_agrees_never_converges():
    rng = np.random.default_rng(0)

    def evidence_at(t, here):  # a fix anywhere on the map, every step
        return Clusters(rng.uniform(0, 1000, 2), rng.uniform(0, 1000, 2))

    gs, inner, _ = _drive("global", evidence_at)
    assert gs.converged_step is None and not hasattr(inner, "prior")
    assert len(gs.beliefs) == 40 and np.isfinite(gs.beliefs[-1].cov).all()
