"""The ``dataset`` and ``record`` sub-commands: parse, dispatch, print."""

from __future__ import annotations

import argparse

from ..errors import CvgraphError

PAPER_ALTITUDES = (30.0, 50.0, 70.0, 90.0, 110.0)
PAPER_FOVS = (90, 120, 150, 360)


def _cmd_dataset_make(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..data.registry import data_root, parse_name
    from ..data.synthcity.make import ensure_synthcity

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
    from ..data.registry import SOURCES, data_root, list_local

    print(f"data root: {data_root()}  (set CVGRAPH_DATA to move it)")
    print(
        "names: "
        + ", ".join(f"{s}, {s}_complete, {s}_train, {s}_test" for s in SOURCES)
    )
    for item in list_local():
        print(f"  {item['source']:10s} {item['path']}")
    return 0


def _cmd_dataset_info(args: argparse.Namespace) -> int:
    import json

    from ..config import load_config
    from ..data.info import dataset_info, format_info

    info = dataset_info(args.name, load_config(args.config, args.overrides))
    print(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def _cmd_dataset_verify(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from ..config import load_config
    from ..data.registry import resolve
    from ..data.verify import describe, verify

    cfg = load_config(args.config, args.overrides)
    resolved = resolve(args.name, cfg)
    if resolved.source == "kitti_imu":
        raise CvgraphError("verify: kitti_imu is the file the gtsam wheel ships")
    report = verify(resolved.load())
    if args.json:
        print(json.dumps(dataclasses.asdict(report), indent=2, default=str))
    if not report.ok:
        raise CvgraphError(
            f"verify: {len(report.problems)} problem(s) in {report.root}; the first: "
            f"{report.problems[0]}"
        )
    if not args.json:
        print(describe(report))
    return 0


def _cmd_dataset_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..config import load_config
    from ..data.registry import resolve
    from ..plots.dataset import show

    resolved = resolve(args.name, load_config(args.config, args.overrides))
    ds = resolved.load()
    out = Path(args.out or f"{ds.name}-overview.png")
    print(show(ds, out, resolved.ground_variant, resolved.aerial_variant))
    return 0


def add_dataset_commands(sub, config_args) -> None:
    """``cvgraph dataset make|list|info|verify|show|import``."""
    data = sub.add_parser("dataset", help="make, list, inspect and show datasets")
    dsub = data.add_subparsers(dest="dataset_command", metavar="ACTION", required=True)
    p = dsub.add_parser("make", help="generate synthcity (the configured variant)")
    p.add_argument("name", help="synthcity")
    p.add_argument(
        "--all-variants",
        action="store_true",
        help="every altitude, pitch and FOV the paper studies",
    )
    config_args(p)
    p.set_defaults(func=_cmd_dataset_make)
    p = dsub.add_parser("list", help="known names and what is on disk")
    p.set_defaults(func=_cmd_dataset_list)
    p = dsub.add_parser("info", help="counts per split and variant, area, path")
    p.add_argument("name", help="a dataset name or directory")
    p.add_argument("--json", action="store_true", help="print JSON")
    config_args(p)
    p.set_defaults(func=_cmd_dataset_info)
    p = dsub.add_parser(
        "verify", help="every file against its recorded SHA-256, every image decoded"
    )
    p.add_argument("name", help="a dataset name or directory")
    p.add_argument("--json", action="store_true", help="print JSON")
    config_args(p)
    p.set_defaults(func=_cmd_dataset_verify)
    p = dsub.add_parser("show", help="write an overview PNG (map, drives, image pairs)")
    p.add_argument("name", help="a dataset name or directory")
    p.add_argument("--out", help="PNG path (default: NAME-overview.png)")
    config_args(p)
    p.set_defaults(func=_cmd_dataset_show)
    add_import_command(dsub, config_args)


# ``cvgraph record airsim`` flags and the ``record.*`` keys they set.
RECORD_FLAGS = {
    "host": "host",
    "port": "port",
    "altitude": "altitude",
    "pitch": "pitch",
    "fov": "fov",
    "ground_height": "ground_height",
}


def _cmd_record_airsim(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..record.recorder import record_airsim, write_settings

    flags = [
        f"record.{key}={getattr(args, flag)}"
        for flag, key in RECORD_FLAGS.items()
        if getattr(args, flag) is not None
    ]
    cfg = load_config(args.config, [*flags, *args.overrides]).record
    if args.settings_only:
        print(write_settings(args.settings_only, cfg))
        return 0
    if not (args.route and args.out):
        raise CvgraphError("record airsim: give --route ROUTE.csv and --out DIR")
    rec = record_airsim(args.route, args.out, cfg, progress=not args.quiet)
    print(
        f"recorded {rec.poses} poses into {rec.path} ({rec.recorded} now, "
        f"{rec.poses_per_s:.1f} poses/s through the client); "
        f"next: cvgraph compare --dataset {rec.path}"
    )
    return 0


def add_record_commands(sub, config_args) -> None:
    """``cvgraph record airsim``."""
    rec = sub.add_parser("record", help="record a dataset from a simulator")
    rsub = rec.add_subparsers(dest="record_command", metavar="SOURCE", required=True)
    p = rsub.add_parser("airsim", help="drive AirSim's client along a route")
    p.add_argument("--route", help="CSV with t,x,y[,yaw,split] (m east/north, s, rad)")
    p.add_argument("--out", help="the dataset folder to write")
    p.add_argument("--host", help="AirSim's address (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="AirSim's ApiServerPort (default 41451)")
    p.add_argument("--altitude", type=float, help="aerial camera, m (default 50)")
    p.add_argument("--pitch", type=float, help="aerial camera, deg (default -50)")
    p.add_argument("--fov", type=int, help="ground camera, deg (default 120)")
    p.add_argument("--ground-height", type=float, help="ground camera, m (default 1)")
    p.add_argument(
        "--settings-only",
        metavar="FILE",
        help="write the AirSim settings.json for these settings and stop",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    config_args(p)
    p.set_defaults(func=_cmd_record_airsim)


def _cmd_dataset_import(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..data.importers import read_layout, write_imported
    from ..data.importers.writer import out_path

    cfg = load_config(args.config, args.overrides).importer
    imported = read_layout(args.layout, args.root, cfg)
    out = out_path(args.out or imported.name)
    path = write_imported(imported, out, cfg, progress=not args.quiet)
    n = len(imported.poses["id"])
    kind = "a drive" if imported.drive else "pairs, no drive"
    print(f"imported {n} poses ({kind}) from {args.root} into {path}")
    return 0


def add_import_command(dsub, config_args) -> None:
    """``cvgraph dataset import LAYOUT ROOT --out NAME``."""
    from ..data.importers import LAYOUTS

    p = dsub.add_parser("import", help="read a public cross-view layout")
    p.add_argument("layout", choices=LAYOUTS)
    p.add_argument("root", help="the layout's top folder")
    p.add_argument("--out", help="a name (under <data root>/imports) or a folder path")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    config_args(p)
    p.set_defaults(func=_cmd_dataset_import)
