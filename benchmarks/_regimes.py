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
