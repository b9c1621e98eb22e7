from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import cvgraph_pf as pf
from cvgraph.config import Config, load_config, parse_override
from cvgraph.errors import CvgraphError

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.yaml"


def test_paper_yaml_holds_the_papers_numbers_and_equals_the_defaults():
    cfg = load_config(PAPER)
    assert cfg.to_dict() == Config().to_dict()
    assert cfg.filter.n_particles == 200
    assert cfg.filter.resampler == "sus" and cfg.filter.resample_below_ess is None
    assert cfg.start.sigma == 4.0 and cfg.start.unknown_sigma == 9.0
    assert cfg.start.unknown_k == 20
    assert cfg.odometry.sigma == 1.0
    assert cfg.ppf.k == 20
    np.testing.assert_array_equal(pf.PPF.from_config(cfg.ppf).sigma_o, np.eye(2) * 3)
    assert cfg.runs == 5


def test_sigma_o_read_as_std_squares_it():
    cfg = load_config(overrides=["ppf.sigma_o_is=std"])
    np.testing.assert_array_equal(pf.PPF.from_config(cfg.ppf).sigma_o, np.eye(2) * 9)


def test_overrides_are_typed():
    cfg = load_config(
        PAPER,
        [
            "filter.n_particles=1000",
            "ppf.sigma_o=[2, 5]",
            "filter.resample_below_ess=0.5",
            "imu.gyro_bias_sigma=1e-6",  # YAML 1.1 reads this as a string
        ],
    )
    assert cfg.imu.gyro_bias_sigma == 1e-6
    assert cfg.filter.n_particles == 1000
    assert cfg.ppf.sigma_o == [2.0, 5.0]
    assert cfg.filter.resample_below_ess == 0.5
    assert parse_override("a.b.c=x") == {"a": {"b": {"c": "x"}}}


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("filter.n_particle=3", "unknown key 'filter.n_particle'"),
        ("filter.n_particles=many", "filter.n_particles: expected an integer"),
        ("filter.n_particles=2.5", "expected an integer"),
        ("odometry.sigma=true", "expected a number"),
        ("odometry.sigma=wide", "expected a number"),
        ("odometry.sigma=nan", "expected a number"),
        ("filter.resampler=best", "must be one of sus"),
        ("filter=3", "'filter' must be a mapping"),
        ("nothing", "expected key=value"),
        ("a..b=1", "empty key"),
    ],
)
def test_bad_overrides_are_named(override, message):
    with pytest.raises(CvgraphError, match=message):
        load_config(overrides=[override])


def test_bad_files_are_named(tmp_path):
    with pytest.raises(CvgraphError, match="file not found"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("filter: [unclosed\n")
    with pytest.raises(CvgraphError, match=r"bad\.yaml: not valid YAML"):
        load_config(bad)
    typo = tmp_path / "typo.yaml"
    typo.write_text("ppf:\n  kk: 3\n")
    with pytest.raises(CvgraphError, match=r"typo.yaml: unknown key 'ppf.kk'"):
        load_config(typo)


def test_the_hard_preset_is_the_grid_city_with_the_first_training_coverage():
    cfg = load_config(PAPER.with_name("hard.yaml"))
    assert cfg.synthcity.style == "grid" and cfg.synthcity.extra_poses == 3000
    default = load_config()
    # It keeps the 9 epochs its networks and tables were made with.
    assert cfg.train.epochs == 9 != default.train.epochs
    assert (cfg.ppf, cfg.filter, cfg.train) == (
        default.ppf,
        default.filter,
        replace(default.train, epochs=9),
    )
