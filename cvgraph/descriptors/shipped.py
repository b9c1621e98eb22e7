"""Networks that ship with cvgraph, so that the default city's first
``cvgraph compare`` need not train one (≈ 10 min on two cores).

A shipped network is one that ``cvgraph train`` made, its weights rounded to
float16 to stay small; it is named as the model directory it was trained in
(``<dataset key>-<run hash>``), so it serves exactly the data and training
recipe it came from, and it installs into a directory of its own
(``…-shipped``), never into the one a local training fills.

To ship the network trained here for a configuration (after ``cvgraph
train`` or a compare with ``train.shipped=false``)::

    python -m cvgraph.descriptors.shipped [--set KEY=VALUE …] [--made TEXT]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..io import write_json

if TYPE_CHECKING:
    import torch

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
    from safetensors.torch import load_file

    from .train import save_weights

    weights = load_file(str(NETWORKS / f"{name}.safetensors"))
    out.mkdir(parents=True, exist_ok=True)
    full = {k: v.float() if v.is_floating_point() else v for k, v in weights.items()}
    save_weights(full, out / "model.safetensors")
    write_json(out / "model.json", record(name))  # last: marks it finished


HALF_ABOVE = 4096  # float tensors with more values than this ship as float16


def compact(weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``weights`` as a network ships them: the large float tensors in
    float16, the small ones (biases, batch-norm statistics) as they are."""
    return {
        k: v.half() if v.is_floating_point() and v.numel() > HALF_ABOVE else v
        for k, v in weights.items()
    }


def export(model_dir: Path, entry: dict, dest: Path | None = None) -> Path:
    """Ship the trained model in ``model_dir``: ``compact`` weights and its
    ``model.json`` with a ``shipped`` entry (``entry``: where it was made, the
    data's configuration hash)."""
    from safetensors.torch import load_file

    from .train import save_weights

    meta = json.loads((model_dir / "model.json").read_text())
    weights = compact(load_file(str(model_dir / "model.safetensors")))
    dest = NETWORKS if dest is None else dest
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / f"{model_dir.name}.safetensors"
    save_weights(weights, path)
    meta["shipped"] = {
        "from": model_dir.name,
        "dtype": f"float16 for float tensors of over {HALF_ABOVE} values",
        **entry,
    }
    write_json(dest / f"{model_dir.name}.json", meta)
    return path


def main(argv: list[str] | None = None) -> int:
    """Ship the network trained here for the configuration the ``--set``
    overrides give (synthcity data only)."""
    from ..config import load_config
    from ..data.registry import resolve
    from ..data.synthcity.make import config_hash
    from ..errors import CvgraphError
    from .pipeline import model_dir

    ap = argparse.ArgumentParser(prog="python -m cvgraph.descriptors.shipped")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--made", default="cvgraph train", help="where and how")
    args = ap.parse_args(argv)
    cfg = load_config(None, args.overrides)
    train_cfg = dataclasses.replace(cfg.train, shipped=False)
    trained = model_dir(resolve("synthcity", cfg), train_cfg)
    if not (trained / "model.json").is_file():
        raise CvgraphError(f"{trained}: no network trained here to ship")
    entry = {"synthcity_config": config_hash(cfg.synthcity), "made": args.made}
    path = export(trained, entry)
    print(f"shipped: {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
