"""Components own their defaults: the config is built from them, and
``from_config`` fills only what a settings object sets."""

import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph.config import load_config
from cvgraph.graph import FactorGraphLocalizer, FixModel


def test_the_config_takes_its_defaults_from_the_components():
    cfg = load_config()
    assert cfg.ppf.bandwidth == pf.PPF().bandwidth == FixModel().bandwidth == 20.0
    assert cfg.graph.pairing_sigma == FixModel().pairing_sigma == 3.65
    assert cfg.synthcity.pairing_sigma == pf.PAPER_PAIRING_SIGMA
    filt = pf.ParticleFilter.from_config(cfg.filter, _map(), pf.CAPF(), rng=0)
    assert filt.n_particles == 200


def _map():
    return pf.AerialMap(np.zeros((1, 2)), np.ones((1, 3), dtype=np.float32))


def test_settings_for_reads_objects_and_mappings_and_keeps_the_rest():
    ppf = pf.PPF.from_config({"k": 7, "sigma_o": [2.0, 3.0], "unrelated": 1})
    assert ppf.k == 7 and ppf.bandwidth == pf.DEFAULT_BANDWIDTH
    np.testing.assert_array_equal(ppf.sigma_o, np.diag([2.0, 3.0]))
    std = pf.PPF.from_config({"sigma_o": [2.0, 3.0], "sigma_o_is": "std"})
    np.testing.assert_array_equal(std.sigma_o, np.diag([4.0, 9.0]))
    with pytest.raises(pf.CvgraphError, match="sigma_o_is"):
        pf.PPF.from_config({"sigma_o_is": "stdev"})
    assert (
        pf.CAPF.from_config(load_config(None, ["capf.max_reach=30"]).capf).max_reach
        == 30
    )


def test_the_graph_shares_the_ppfs_fix_and_reads_its_own_settings():
    cfg = load_config(
        None,
        [
            "ppf.k=12",
            "ppf.bandwidth=15",
            "graph.floor_sigma=2",
            "graph.kernel=none",
            "graph.lag_s=4",
        ],
    )
    model = FixModel.from_config(cfg.graph, cfg.ppf)
    assert (model.k, model.bandwidth, model.floor_sigma) == (12, 15.0, 2.0)
    loc = FactorGraphLocalizer.from_config(cfg.graph, "fixed_lag", 0.1, cfg.ppf)
    assert loc.model.kernel is None and loc.lag_s == 4.0 and loc.dt == 0.1
    assert loc.model.fixes == model
