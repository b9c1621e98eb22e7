"""The ``cvgraph`` command line. Thin: each sub-command imports its stage lazily."""

from __future__ import annotations

import argparse
import logging
import sys

from . import __version__
from .errors import CvgraphError


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-c", "--config", help="a YAML config (default: the paper's)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key, e.g. --set filter.n_particles=1000",
    )


def _cmd_config(args: argparse.Namespace) -> int:
    import yaml

    from .config import load_config

    cfg = load_config(args.config, args.overrides)
    sys.stdout.write(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    return 0


PAPER_ALTITUDES = (30.0, 50.0, 70.0, 90.0, 110.0)
PAPER_FOVS = (90, 120, 150, 360)


def _cmd_dataset_make(args: argparse.Namespace) -> int:
    from .config import load_config
    from .data.registry import data_root, parse_name
    from .data.synthcity.make import ensure_synthcity

    cfg = load_config(args.config, args.overrides)
    source, _ = parse_name(args.name)
    if source != "synthcity":
        raise CvgraphError(f"dataset make: only synthcity is generated, not {source}")
    ds = cfg.dataset
    if args.all_variants:
        fovs = list(PAPER_FOVS)
        aerials = [(a, -50.0) for a in PAPER_ALTITUDES] + [(50.0, -90.0)]
    else:
        fovs, aerials = [ds.fov], [(ds.altitude, ds.pitch)]
    path = ensure_synthcity(cfg.synthcity, fovs, aerials, data_root())
    print(path)
    return 0


def _cmd_dataset_list(args: argparse.Namespace) -> int:
    from .data.registry import SOURCES, data_root, list_local

    print(f"data root: {data_root()}  (set CVGRAPH_DATA to move it)")
    print(
        "names: "
        + ", ".join(f"{s}, {s}_complete, {s}_train, {s}_test" for s in SOURCES)
    )
    for item in list_local():
        print(f"  {item['source']:10s} {item['path']}")
    return 0


def _dataset_info(name: str, cfg) -> dict:
    from .data.registry import resolve

    resolved = resolve(name, cfg)
    ds = resolved.load()
    splits = {s: len(ds.split(s)) for s in ("complete", "train", "test")}
    if ds.extra is not None:
        splits["extra"] = len(ds.extra)
    return {
        "name": name,
        "path": str(ds.root),
        "splits": splits,
        "evaluation_splits": list(resolved.splits),
        "variants": {
            "ground": list(ds.ground_variants),
            "aerial": list(ds.aerial_variants),
        },
        "selected": {
            "ground": resolved.ground_variant,
            "aerial": resolved.aerial_variant,
        },
        "n_aerial": {v: len(ds.aerial(v)) for v in ds.aerial_variants},
        "area_m": ds.manifest.get("area_m"),
    }


def _cmd_dataset_info(args: argparse.Namespace) -> int:
    import json

    from .config import load_config

    info = _dataset_info(args.name, load_config(args.config, args.overrides))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['name']}: {info['path']}")
    print("  poses: " + ", ".join(f"{k} {v}" for k, v in info["splits"].items()))
    print(f"  ground variants: {', '.join(info['variants']['ground'])}")
    for v, n in info["n_aerial"].items():
        print(f"  aerial {v}: {n} images")
    if info["area_m"]:
        print(f"  area: {info['area_m'][0]:.0f} m × {info['area_m'][1]:.0f} m")
    return 0


def _cmd_dataset_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .config import load_config
    from .data.registry import resolve
    from .data.show import show

    resolved = resolve(args.name, load_config(args.config, args.overrides))
    ds = resolved.load()
    out = Path(args.out or f"{ds.name}-overview.png")
    print(show(ds, out, resolved.ground_variant, resolved.aerial_variant))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
        prog="cvgraph",
        description="Cross-view localisation: particle filters and factor graphs.",
    )
    parser.add_argument("--version", action="version", version=f"cvgraph {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("config", help="print the resolved configuration as YAML")
    _add_config_args(p)
    p.set_defaults(func=_cmd_config)

    data = sub.add_parser("dataset", help="make, list, inspect and show datasets")
    dsub = data.add_subparsers(dest="dataset_command", metavar="ACTION", required=True)
    p = dsub.add_parser("make", help="generate synthcity (the configured variant)")
    p.add_argument("name", help="synthcity")
    p.add_argument(
        "--all-variants",
        action="store_true",
        help="every altitude, pitch and FOV the paper studies",
    )
    _add_config_args(p)
    p.set_defaults(func=_cmd_dataset_make)
    p = dsub.add_parser("list", help="known names and what is on disk")
    p.set_defaults(func=_cmd_dataset_list)
    p = dsub.add_parser("info", help="counts per split and variant, area, path")
    p.add_argument("name", help="a dataset name or directory")
    p.add_argument("--json", action="store_true", help="print JSON")
    _add_config_args(p)
    p.set_defaults(func=_cmd_dataset_info)
    p = dsub.add_parser("show", help="write an overview PNG (map, drives, image pairs)")
    p.add_argument("name", help="a dataset name or directory")
    p.add_argument("--out", help="PNG path (default: NAME-overview.png)")
    _add_config_args(p)
    p.set_defaults(func=_cmd_dataset_show)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; a user's mistake prints one line and returns 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except CvgraphError as exc:
        print(f"cvgraph: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cvgraph: interrupted", file=sys.stderr)
        return 130
