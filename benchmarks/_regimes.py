"""The city regimes the studies run on, and their seed-by-seed loop."""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import cvgraph_pf as pf
from cvgraph.config import load_config
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness import methods

HARD = Path(__file__).parents[1] / "configs/hard.yaml"
# name -> (config file, overrides): the default varied city, its grid style,
# and the repetitive preset.
REGIMES = {
    "default": (None, []),
    "grid": (None, ["synthcity.style=grid"]),
    "hard": (HARD, []),
}


@contextmanager
def scratch_results(prefix: str) -> Iterator[Path]:
    """A results folder for one ``run_comparison`` that a study reads and
    drops (the folder does not exist yet; its parent goes on exit)."""
    with tempfile.TemporaryDirectory(prefix=f"cvgraph-{prefix}-") as tmp:
        yield Path(tmp) / "r"


def study_parser(doc: str, seeds: str = "0,1,2", regime: str = "default"):
    """An argument parser with a study's ``--seeds`` and ``--regime``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--seeds", default=seeds)
    ap.add_argument("--regime", default=regime)
    return ap


def graph_method(
    model_of: Callable, mode: str = "isam2", localizer=FactorGraphLocalizer
):
    """A method factory: the graph (``localizer`` class) in ``mode`` with the
    model ``model_of(cfg)``."""

    def build(cfg, amap, rng, step_s):
        return localizer.from_config(
            cfg.graph, mode, step_s, cfg.ppf, model_of(cfg), amap
        )

    return build


def split_estimator(spec: str) -> tuple[str, str]:
    """A mixture study's variant ``E/REST`` as (E, REST): E ``isam2`` (also
    when ``spec`` names none) or ``imu``."""
    head, sep, rest = spec.partition("/")
    if sep and head in ("isam2", "imu"):
        return head, rest
    if sep and head.isalpha():
        raise SystemExit(f"{spec}: the estimator is isam2 or imu, not {head}")
    return "isam2", spec  # a variant of isam2's, e.g. 6/raw


def mixture_method(spec: str, wrap: Callable):
    """A method factory for a study of the ``mh`` mixture: ``spec`` is
    ``E/…`` with E ``isam2`` (also when absent) or ``imu``
    (``split_estimator``), and the model is ``wrap(cfg, mixture)`` around
    that estimator's own ``MixtureFix`` (the IMU chain's with its own
    inflation). The IMU chain's gate at the prediction, its default since
    stop 43, is left off: it is one of the rules these studies compare
    (``mh_gate.py``), and their figures were measured without it."""
    if split_estimator(spec)[0] == "isam2":
        return graph_method(
            lambda cfg: wrap(cfg, pf.MixtureFix.from_config(cfg.graph, cfg.ppf))
        )

    def build(cfg, amap, rng, step_s):
        cfg = replace(cfg, imu=replace(cfg.imu, hypothesis_gate=None))
        chain = methods.build("imu:mh", cfg, amap, rng, step_s)
        chain.model = wrap(cfg, chain.model)
        return chain

    return build


def grid_site_method(mode: str = "isam2"):
    """A method factory: ``mode:capf`` on the grid site (``graph.capf_site:
    grid``), the Gaussian site the capf studies of generators 2–3 start from
    (register it with ``timed=True``)."""

    def build(cfg, amap, rng, step_s):
        cfg = replace(cfg, graph=replace(cfg.graph, capf_site="grid"))
        return methods.build(f"{mode}:capf", cfg, amap, rng, step_s)

    return build


def variant_study(
    doc: str, prefix: str, factory: Callable, variants: str, baselines: list[str]
) -> None:
    """A study's command line: ``--variants`` (comma list of specs, each
    registered as ``prefix`` + its spec with ``/`` as ``-`` from
    ``factory(spec)``), ``--nees``, ``--seeds`` and ``--regime`` (development
    seed 7 of the hard city by default), and their error table beside
    ``baselines`` (``--baselines`` other methods, or none)."""
    ap = study_parser(doc, "7", "hard")
    ap.add_argument("--variants", default=variants)
    ap.add_argument("--nees", action="store_true", help="also NEES and ±3σ shares")
    ap.add_argument("--baselines", default=",".join(baselines), help="'' for none")
    args = ap.parse_args()
    names = [b for b in args.baselines.split(",") if b]
    for v in args.variants.split(","):
        name = prefix + v.replace("/", "-")
        if prefix.startswith("isam2:") and v.startswith("imu/"):
            # an isam2 study's variant of the IMU chain's mh is named for the chain
            name = "imu:" + prefix.removeprefix("isam2:") + v[4:].replace("/", "-")
        methods.register(name, factory(v), timed=True)
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=args.nees)


def imu_method(model: str = "fix", **imu_fields):
    """A method factory: ``imu:model`` with ``imu_fields`` set in the config's
    ``imu`` section (register it with ``timed=True``)."""

    def build(cfg, amap, rng, step_s):
        cfg = replace(cfg, imu=replace(cfg.imu, **imu_fields))
        return methods.build(f"imu:{model}", cfg, amap, rng, step_s)

    return build


def regime_config(regime: str, seed: int):
    """The config of ``regime`` for city seed ``seed``."""
    path, sets = REGIMES[regime]
    return load_config(path, [*sets, f"synthcity.seed={seed}"])


def every_seed(
    one: Callable[[str, int], list[dict]],
    regimes: str,
    seeds: str,
    json_path: str | None,
) -> list[dict]:
    """``one(regime, seed)``'s rows for every regime and seed (comma lists),
    written to ``json_path`` after each so that a long study keeps its rows."""
    rows: list[dict] = []
    for regime in regimes.split(","):
        for s in seeds.split(","):
            rows += one(regime, int(s))
            if json_path:
                Path(json_path).write_text(json.dumps(rows, indent=1))
    return rows


def error_table(
    names: list[str],
    regime: str,
    seeds: str,
    nees: bool = False,
    runs: int | None = None,
    ms: bool = False,
) -> None:
    """Print, seed by seed, each method's mean error (complete / test) from one
    ``compare`` of ``names`` on the ``regime`` city (the config's 5 runs unless
    ``runs``, known start); with ``nees``, each cell also gives the share of
    steps with NEES ≤ 5.99 and inside ±3σ on the worse axis (complete / test);
    with ``ms``, the median and 99th-percentile milliseconds per step
    (complete / test; comparable only within one seed's row, the first
    method also pays for the evidence's memoised fixes)."""
    from cvgraph.harness.compare import run_comparison

    print("| seed | " + " | ".join(names) + " |  (mean error m, complete / test)")
    print("|---:|" + "---:|" * len(names))
    for s in seeds.split(","):
        cfg = regime_config(regime, int(s))
        with scratch_results("errors") as out:
            result = run_comparison(
                cfg, "synthcity", names, runs or cfg.runs, "known", out, progress=False
            )
        by = {(r["method"], r["split"]): r for r in result["metrics"]}
        for r in by.values():
            r["worse_3sigma"] = min(r["within_3sigma_x"], r["within_3sigma_y"])

        cells = [
            _pair(by, m, "mean_error")
            + (
                f" (NEES {_pair(by, m, 'nees_within_95')}, "
                f"3σ {_pair(by, m, 'worse_3sigma')})"
                if nees
                else ""
            )
            + (
                f" ({_pair(by, m, 'step_ms')} ms, p99 {_pair(by, m, 'step_ms_p99')})"
                if ms
                else ""
            )
            for m in names
        ]
        print(f"| {s} | " + " | ".join(cells) + " |", flush=True)


def _pair(by: dict, method: str, key: str) -> str:
    """``key`` of ``method`` on the complete and the test drive."""
    return f"{by[(method, 'complete')][key]:.2f} / {by[(method, 'test')][key]:.2f}"
