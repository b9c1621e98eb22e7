import numpy as np
import pytest

import cvgraph_pf as pf


def run_filter(filt, truth, motions, queries, prior):
    """Run ``filt`` over a drive; return estimates, stds and dead reckoning."""
    b = filt.start(prior)
    est, std, dr = [b.mean], [b.std], [prior.mean.copy()]
    for t in range(1, len(truth)):
        b = filt.step(motions[t - 1], queries[t])
        est.append(b.mean)
        std.append(b.std)
        dr.append(dr[-1] + motions[t - 1].delta)
    return np.array(est), np.array(std), np.array(dr)


@pytest.fixture
def small_map():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    return pf.AerialMap(xy, np.eye(4, dtype=np.float32))
