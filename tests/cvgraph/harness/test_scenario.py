from types import SimpleNamespace

import numpy as np
import pytest

from cvgraph.config import load_config
from cvgraph.errors import CvgraphError
from cvgraph.harness import methods
from cvgraph.harness.scenario import step_interval


def _seq(t, name="kitti_test"):
    return SimpleNamespace(t=np.asarray(t, dtype=float), name=name)


def test_the_step_interval_comes_from_the_drives_timestamps():
    # A 10 Hz recording with a little jitter, stored to the microsecond.
    t = np.round(np.arange(50) * 0.1 + np.r_[0, 1e-4, -1e-4][np.arange(50) % 3], 6)
    assert step_interval(_seq(t)) == pytest.approx(0.1, abs=2e-4)
    assert step_interval(_seq(np.round(np.arange(400) * 0.2, 6))) == 0.2


def test_the_graph_uses_the_drives_step_interval_not_synthcitys():
    cfg = load_config(None, ["graph.lag_s=3"])
    for name in ("fg-isam2", "fg-fixed-lag", "fg-smoother"):
        est = methods.build(name, cfg, None, None, 0.05)
        assert est.dt == 0.05 and est.lag_s == 3.0
    assert 1.0 / cfg.synthcity.image_rate != 0.05


@pytest.mark.parametrize("t", [[0.0], [0.0, 0.2, 0.2], [0.0, 0.2, np.nan], [1, 0]])
def test_timestamps_that_do_not_increase_are_named(t):
    with pytest.raises(CvgraphError, match=r"kitti_test: timestamps must increase"):
        step_interval(_seq(t))
