"""The city regimes the studies run on, and their seed-by-seed loop."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from cvgraph.config import load_config

HARD = Path(__file__).parents[1] / "configs/hard.yaml"
# name -> (config file, overrides): the default varied city, its grid style,
# and the repetitive preset.
REGIMES = {
    "default": (None, []),
    "grid": (None, ["synthcity.style=grid"]),
    "hard": (HARD, []),
}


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


def error_table(names: list[str], regime: str, seeds: str) -> None:
    """Print, seed by seed, each method's mean error (complete / test) from one
    ``compare`` of ``names`` on the ``regime`` city (5 runs, known start)."""
    import tempfile

    from cvgraph.harness.compare import run_comparison

    print("| seed | " + " | ".join(names) + " |  (mean error m, complete / test)")
    print("|---:|" + "---:|" * len(names))
    for s in seeds.split(","):
        cfg = regime_config(regime, int(s))
        out = Path(tempfile.mkdtemp(prefix="cvgraph-errors-")) / "r"
        result = run_comparison(
            cfg, "synthcity", names, cfg.runs, "known", out, progress=False
        )
        by = {(r["method"], r["split"]): r["mean_error"] for r in result["metrics"]}
        cells = [f"{by[(m, 'complete')]:.2f} / {by[(m, 'test')]:.2f}" for m in names]
        print(f"| {s} | " + " | ".join(cells) + " |", flush=True)
