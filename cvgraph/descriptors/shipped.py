"""Networks that ship with cvgraph, so that the default city's first
``cvgraph compare`` need not train one (≈ 10 min on two cores).

A shipped network is one that ``cvgraph train`` made, its weights rounded to
float16 to stay small; it is named as the model directory it was trained in
(``<dataset key>-<run hash>``), so it serves exactly the data and training
recipe it came from, and it installs into a directory of its own
(``…-shipped``), never into the one a local training fills.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ..io import atomic_file, write_json

NETWORKS = Path(__file__).parent / "networks"
SUFFIX = "-shipped"


def available(name: str) -> bool:
    """Whether a network ships for the model directory name ``name``."""
    return (NETWORKS / f"{name}.json").is_file()


def record(name: str) -> dict:
    """The shipped network's ``model.json``, with its ``shipped`` entry."""
    return json.loads((NETWORKS / f"{name}.json").read_text())


def install(name: str, out: Path) -> None:
    """The shipped network ``name`` as a model directory ``out`` (float32)."""
    from safetensors.torch import load_file, save_file

    weights = load_file(str(NETWORKS / f"{name}.safetensors"))
    out.mkdir(parents=True, exist_ok=True)
    with atomic_file(out / "model.safetensors") as tmp:
        full = {
            k: v.float() if v.is_floating_point() else v for k, v in weights.items()
        }
        save_file({k: v.contiguous() for k, v in full.items()}, str(tmp))
    write_json(out / "model.json", record(name))  # last: marks it finished


def compact(weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``weights`` as a network ships them: the large float tensors in
    float16, the small ones (biases, batch-norm statistics) as they are."""
    return {
        k: v.half() if v.is_floating_point() and v.numel() > 4096 else v
        for k, v in weights.items()
    }


def export(model_dir: Path, entry: dict, dest: Path | None = None) -> Path:
    """Ship the trained model in ``model_dir``: ``compact`` weights and its
    ``model.json`` with a ``shipped`` entry (``entry``: where it was made, the
    data's configuration hash)."""
    from safetensors.torch import load_file, save_file

    meta = json.loads((model_dir / "model.json").read_text())
    weights = compact(load_file(str(model_dir / "model.safetensors")))
    dest = NETWORKS if dest is None else dest
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / f"{model_dir.name}.safetensors"
    save_file({k: v.contiguous() for k, v in weights.items()}, str(path))
    meta["shipped"] = {"from": model_dir.name, "dtype": "float16", **entry}
    write_json(dest / f"{model_dir.name}.json", meta)
    return path
