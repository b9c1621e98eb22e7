"""Methods named estimator:model, with today's names as aliases."""

import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph.config import load_config
from cvgraph.errors import CvgraphError
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness import methods


def test_the_factorial_is_every_estimator_with_every_model():
    names = methods.factorial()
    # pf, isam2, fixed-lag, smoother, imu × ppf, capf, fix, mh.
    assert names[0] == "dr" and len(names) == 1 + 5 * 4
    assert {"imu:fix", "imu:capf"} <= set(names)
    assert {"pf:ppf", "pf:capf", "pf:fix", "isam2:capf", "smoother:fix"} <= set(names)
    assert "fixed-lag:ppf" in names


@pytest.mark.parametrize(
    ("alias", "spec"),
    [
        ("ppf", "pf:ppf"),
        ("capf", "pf:capf"),
        ("fg-isam2", "isam2:fix"),
        ("fg-fixed-lag", "fixed-lag:fix"),
        ("fg-smoother", "smoother:fix"),
        ("dr", "dr"),
    ],
)
def test_todays_names_are_aliases_sharing_their_randomness(alias, spec):
    assert methods.canonical(alias) == spec
    assert methods.seed_name(spec) == methods.seed_name(alias) == alias


def test_methods_are_built_from_their_two_halves():
    cfg = load_config(None, ["graph.kernel=cauchy", "capf.max_reach=30"])
    amap = pf.AerialMap([[0.0, 0.0], [5.0, 0.0]], np.eye(2))
    rng = np.random.default_rng(0)
    flt = methods.build("pf:fix", cfg, amap, rng, 0.2)
    assert isinstance(flt, pf.ParticleFilter)
    assert (
        isinstance(flt.likelihood, pf.RobustFix) and flt.likelihood.kernel == "cauchy"
    )
    graph = methods.build("fixed-lag:capf", cfg, amap, rng, 0.2)
    assert isinstance(graph, FactorGraphLocalizer) and graph.mode == "fixed_lag"
    # The graph's compare-all prior: a filter with the CAPF model beside it.
    assert isinstance(graph.model, pf.FilterSite) and graph.aerial_map is amap
    side = graph.model.filt
    assert side.likelihood.max_reach == 30.0 and side.n_particles == 1000
    assert methods.build("smoother:ppf", cfg, amap, rng, 0.2).answers_at_end
    assert not methods.build("isam2:ppf", cfg, amap, rng, 0.2).answers_at_end


def test_the_graphs_compare_all_prior_is_chosen_by_config():
    amap = pf.AerialMap([[0.0, 0.0], [5.0, 0.0]], np.eye(2))
    rng = np.random.default_rng(0)
    grid = load_config(None, ["graph.capf_site=grid"])
    model = methods.build("isam2:capf", grid, amap, rng, 0.2).model
    assert isinstance(model, pf.CAPF)
    many = load_config(None, ["graph.capf_particles=3000"])
    assert (
        methods.build("smoother:capf", many, amap, rng, 0.2).model.filt.n_particles
        == 3000
    )
    same = load_config(None, ["graph.capf_particles=null"])
    assert methods.build("isam2:capf", same, amap, rng, 0.2).model.filt.n_particles == (
        same.filter.n_particles
    )
    with pytest.raises(CvgraphError, match=r"graph\.capf_site"):
        load_config(None, ["graph.capf_site=mixture"])
    with pytest.raises(CvgraphError, match=r"graph\.capf_particles"):
        methods.build(
            "isam2:capf", load_config(None, ["graph.capf_particles=0"]), amap, rng, 0.2
        )


@pytest.mark.parametrize("site", ["filter", "grid"])
def test_the_imu_graph_takes_capf_on_the_configured_site(site):
    # As the velocity graphs do: a filter site by default (its filter moved
    # by the IMU's predictions), the compare-all grid site on request.
    cfg = load_config(None, [f"graph.capf_site={site}"])
    amap = pf.AerialMap(np.zeros((1, 2)), np.zeros((1, 2)))
    est = methods.build("imu:capf", cfg, amap, np.random.default_rng(0), 0.2)
    assert isinstance(est.model, pf.FilterSite if site == "filter" else pf.CAPF)


def test_the_imu_chains_hypotheses_take_their_own_inflation():
    # The velocity graphs' and the filter's mh hypotheses are inflated by
    # graph.hypothesis_correlation_steps, the IMU chain's by its own setting;
    # null hands it the graph's.
    amap = pf.AerialMap(np.zeros((1, 2)), np.zeros((1, 2)))
    rng = np.random.default_rng(0)

    def steps(name, sets=()):
        est = methods.build(name, load_config(None, list(sets)), amap, rng, 0.2)
        model = getattr(est, "model", None) or est.likelihood
        return model.fixes.correlation_steps

    assert steps("isam2:mh") == steps("pf:mh") == 7.35
    assert steps("imu:mh") == 15.0
    assert steps("imu:mh", ["imu.hypothesis_correlation_steps=4"]) == 4.0
    assert steps("imu:mh", ["imu.hypothesis_correlation_steps=null"]) == 7.35
    assert steps("isam2:mh", ["graph.hypothesis_correlation_steps=null"]) == 15.0
    assert steps("imu:fix") == steps("isam2:fix") == 15.0
    with pytest.raises(CvgraphError, match=r"imu\.hypothesis_correlation_steps"):
        steps("imu:mh", ["imu.hypothesis_correlation_steps=0"])


def test_the_imu_chains_hypotheses_may_have_their_own_gate():
    amap = pf.AerialMap(np.zeros((1, 2)), np.zeros((1, 2)))
    rng = np.random.default_rng(0)

    def gate(name, sets=()):
        est = methods.build(name, load_config(None, list(sets)), amap, rng, 0.2)
        return est.model.hypothesis_gate

    assert gate("isam2:mh") is None and gate("imu:mh") == 6.0
    assert gate("imu:mh", ["imu.hypothesis_gate=9"]) == 9.0
    assert gate("isam2:mh", ["imu.hypothesis_gate=9"]) is None
    assert gate("imu:mh", ["graph.hypothesis_gate=2"]) == 6.0  # its own first
    assert gate("imu:mh", ["imu.hypothesis_gate=null"]) is None  # null: the graph's
    both = ["imu.hypothesis_gate=null", "graph.hypothesis_gate=2"]
    assert gate("imu:mh", both) == 2.0
    with pytest.raises(CvgraphError, match=r"imu\.hypothesis_gate"):
        gate("imu:mh", ["imu.hypothesis_gate=-1"])


@pytest.mark.parametrize("bad", ["ekf", "pf:gps", "ekf:capf", "pf"])
def test_an_unknown_method_names_what_is_known(bad):
    with pytest.raises(CvgraphError, match=r"unknown method.*ESTIMATOR:MODEL"):
        methods.canonical(bad)


def test_the_factorial_table_has_estimators_as_rows_and_models_as_columns():
    from cvgraph.harness.report import factorial_table

    names = ["dr", "pf:capf", "pf:fix", "isam2:capf", "isam2:fix"]
    result = {
        "splits": ["complete", "test"],
        "method_specs": {m: methods.canonical(m) for m in names},
        "metrics": [
            {
                "method": m,
                "split": s,
                "mean_error": float(i) + (0.5 if s == "test" else 0),
            }
            for i, m in enumerate(names)
            for s in ("complete", "test")
        ],
    }
    lines = factorial_table(result)
    assert lines[1] == "| estimator | capf | fix |"
    assert lines[3] == "| pf | 1.00 / 1.50 | 2.00 / 2.50 |"
    assert lines[4] == "| isam2 | 3.00 / 3.50 | 4.00 / 4.50 |"
    # A sparse grid (today's default methods) prints no table.
    result["method_specs"] = {"dr": "dr", "capf": "pf:capf", "fg-isam2": "isam2:fix"}
    assert factorial_table(result) == []


@pytest.mark.parametrize("bad", ["mine/2", "a b", "x\\y", ""])
def test_a_method_name_that_cannot_be_a_file_name_is_refused(bad):
    with pytest.raises(CvgraphError, match=r"methods\.register: method name"):
        methods.register(bad, lambda cfg, amap, rng: None)
    with pytest.raises(CvgraphError, match=r"compare\.custom: method name"):
        methods.check([bad], custom={bad: "m:f"})
