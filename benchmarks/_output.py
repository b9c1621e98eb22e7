"""How a benchmark prints its figures: JSON, or one aligned line per figure."""

from __future__ import annotations

import json


def print_figures(figures: dict, as_json: bool, width: int = 32) -> None:
    """Floats rounded to 3 decimals; ``as_json`` prints one JSON object."""
    figures = {
        k: round(v, 3) if isinstance(v, float) else v for k, v in figures.items()
    }
    if as_json:
        print(json.dumps(figures, indent=2))
        return
    for key, value in figures.items():
        print(f"{key:{width}s} {value}")
