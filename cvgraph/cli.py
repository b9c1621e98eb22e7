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
    if resolved.source == "kitti_imu":
        return {
            "name": name,
            "path": str(ds.root),
            "splits": {"complete": len(ds.gps_t)},
            "imu_samples": len(ds.imu.t),
            "gps_fixes": len(ds.gps_t),
            "duration_s": float(ds.imu.t[-1] - ds.imu.t[0]),
            "variants": {},
            "n_aerial": {},
        }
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
    if "imu_samples" in info:
        print(
            f"  {info['imu_samples']} IMU samples, {info['gps_fixes']} GPS fixes, "
            f"{info['duration_s']:.0f} s"
        )
        return 0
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


def _resolved_dataset(args: argparse.Namespace):
    from .config import load_config
    from .data.registry import resolve

    cfg = load_config(args.config, args.overrides)
    resolved = resolve(args.dataset, cfg)
    return cfg, resolved, resolved.load()


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from .descriptors.pipeline import ensure_model

    cfg, resolved, ds = _resolved_dataset(args)
    logging.getLogger("cvgraph").setLevel(logging.INFO)  # one line per epoch
    out = ensure_model(resolved, ds, cfg.train, progress=not args.quiet)
    meta = json.loads((out / "model.json").read_text())
    last = meta["history"][-1]
    print(f"model: {out}")
    print("last epoch: " + ", ".join(f"{k} {v:.4g}" for k, v in last.items()))
    return 0


def _descriptors(args, cfg, resolved, ds):
    from pathlib import Path

    from .descriptors.pipeline import descriptors_from_file, ensure_descriptors

    if getattr(args, "descriptors", None):
        return descriptors_from_file(resolved, ds, Path(args.descriptors))
    return ensure_descriptors(resolved, ds, cfg.train, progress=not args.quiet)


def _cmd_embed(args: argparse.Namespace) -> int:
    cfg, resolved, ds = _resolved_dataset(args)
    d = _descriptors(args, cfg, resolved, ds)
    print(f"{len(d.ground)} ground and {len(d.aerial)} aerial descriptors, D = {d.dim}")
    return 0


def _cmd_recall(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from .evidence.report import evidence_report, split_inputs
    from .plots.evidence import draw_evidence

    cfg, resolved, ds = _resolved_dataset(args)
    d = _descriptors(args, cfg, resolved, ds)
    train_xy = ds.split("train").xy
    if ds.extra is not None:
        train_xy = np.vstack([train_xy, ds.extra.xy])
    reports = {}
    for s in resolved.splits:
        inputs = split_inputs(ds, s, resolved.aerial_variant, d, cfg.evidence)
        far = train_xy if s == "test" else None
        reports[s] = evidence_report(
            ds, s, resolved.aerial_variant, d, inputs, cfg, far_from=far
        )
    splits = {s: {**r.recall, **r.accuracy.as_dict()} for s, r in reports.items()}
    head = splits.get("test") or next(iter(splits.values()))
    out = {**head, "dataset": str(ds.root), "descriptors": d.model, "splits": splits}
    plot = Path(args.plot or f"recall-{Path(args.dataset).name}.png")
    out["plot"] = str(draw_evidence(reports, plot))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for s, r in splits.items():
        line = (
            f"{s:9s} recall@top-1% {r['recall_top1pct']:.3f}  "
            f"@top-10% {r['recall_top10pct']:.3f}  ({r['n_queries']} queries, "
            f"{r['n_aerial']} aerial images: database {r['database']})"
        )
        far = r.get("beyond_50m")
        if far and far["n_queries"]:
            line += (
                f"\n          >50 m from training: {far['recall_top1pct']:.3f} / "
                f"{far['recall_top10pct']:.3f} ({far['n_queries']} queries)"
            )
        print(line)
        print(
            f"          fix within 10 / 25 / 50 m: {r['fix_within_10m']:.3f} / "
            f"{r['fix_within_25m']:.3f} / {r['fix_within_50m']:.3f}  "
            f"top-1 within 25 m: {r['top1_within_25m']:.3f}  median fix error "
            f"{r['median_fix_error']:.1f} m  runs > 25 m off: mean "
            f"{r['mean_bad_run']:.1f}, longest {r['longest_bad_run']} steps"
        )
    print(f"figure: {plot}")
    return 0


def _cmd_descriptors_import(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .descriptors.pipeline import import_descriptors

    _, resolved, ds = _resolved_dataset(args)
    aerial = Path(args.aerial) if args.aerial else None
    d, where = import_descriptors(resolved, ds, Path(args.file), aerial)
    print(
        f"imported {len(d.ground)} ground and {len(d.aerial)} aerial descriptors "
        f"(D = {d.dim}) into {where}"
    )
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    import json
    import time
    from datetime import datetime
    from pathlib import Path

    from .config import load_config
    from .harness.compare import run_comparison

    cfg = load_config(args.config, args.overrides)
    methods = args.methods.split(",") if args.methods else cfg.compare.methods
    runs = args.runs if args.runs is not None else cfg.runs
    start = args.start or cfg.start.mode
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out or f"results/compare-{Path(args.dataset).name}-{stamp}")
    t0 = time.perf_counter()
    result = run_comparison(
        cfg,
        args.dataset,
        methods,
        runs,
        start,
        out,
        args.descriptors,
        progress=not (args.quiet or args.json),
    )
    wall = time.perf_counter() - t0
    if args.json:
        from .harness.metrics import METRIC_KEYS

        keep = ("method", "split", "runs", *METRIC_KEYS, "nees_bounds")
        metrics = [{k: r[k] for k in keep if k in r} for r in result["metrics"]]
        print(
            json.dumps(
                {
                    "metrics": metrics,
                    "out": result["out"],
                    "wall_s": wall,
                    "start": start,
                    "dataset": result["dataset"],
                    "evidence": result["evidence"],
                },
                indent=2,
            )
        )
        return 0
    _print_table(result, wall)
    return 0


def _print_table(result: dict, wall: float) -> None:
    splits = result["splits"]
    by = {(r["method"], r["split"]): r for r in result["metrics"]}
    runs = result["metrics"][0]["runs"]
    print(f"Localisation error, m (mean ± std over steps, averaged over {runs} runs)")
    head = "| method | " + " | ".join(
        f"{s} ({by[(result['methods'][0], s)]['n_steps']} steps)" for s in splits
    )
    print(head + " |")
    print("|---|" + "---:|" * len(splits))
    for m in result["methods"]:
        cells = [
            f"{by[(m, s)]['mean_error']:.2f} ± {by[(m, s)]['std_error']:.2f}"
            for s in splits
        ]
        print(f"| {m} | " + " | ".join(cells) + " |")
    print()
    print(f"Evidence (evidence.database = {result['dataset']['database']})")
    print(
        "| split | database | recall@1 % / 10 % | fix within 10 / 25 / 50 m "
        "| median fix error | longest run > 25 m |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for s in splits:
        e = result["evidence"][s]
        print(
            f"| {s} | {e['n_aerial']} images "
            f"| {e['recall_top1pct']:.3f} / {e['recall_top10pct']:.3f} "
            f"| {e['fix_within_10m']:.2f} / {e['fix_within_25m']:.2f} / "
            f"{e['fix_within_50m']:.2f} | {e['median_fix_error']:.1f} m "
            f"| {e['longest_bad_run']} steps |"
        )
    print()
    print("Consistency and speed")
    print(
        "| method | split | inside ±3σ x / y | NEES (95 % bounds) "
        "| within 5 / 10 / 25 m | ms/step |"
    )
    print("|---|---|---:|---:|---:|---:|")
    for m in result["methods"]:
        for s in splits:
            r = by[(m, s)]
            lo, hi = r["nees_bounds"]
            band = f"{r['within_3sigma_x']:.3f} / {r['within_3sigma_y']:.3f}"
            near = (
                f"{r['within_5m']:.2f} / {r['within_10m']:.2f} / {r['within_25m']:.2f}"
            )
            nees = f"{r['nees']:.3g} ({lo:.2f}–{hi:.2f})"
            print(f"| {m} | {s} | {band} | {nees} | {near} | {r['step_ms']:.2f} |")
    print()
    print(f"results: {result['out']}  ({wall:.0f} s)")


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plots.compare import draw_all

    for path in draw_all(args.results):
        print(path)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from .data.registry import data_root
    from .sweep.run import run_sweep
    from .sweep.spec import load_sweep

    sweep = load_sweep(args.sweep)
    store = Path(args.store) if args.store else data_root() / "sweeps"
    out = run_sweep(sweep, store, args.scheduler, args.workers, progress=not args.quiet)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        jobs, wall, failed = out["jobs"], out["wall_s"], len(out["failures"])
        print(
            f"{out['rows']} rows from {jobs} (cell, run) jobs in {wall:.0f} s; "
            f"{failed} failed"
        )
        print(f"table: {out['table']} (and results.parquet)")
    return 1 if out["failures"] else 0


def _cmd_sweep_plot(args: argparse.Namespace) -> int:
    from .plots.sweep import draw_sweep

    for path in draw_sweep(args.folder):
        print(path)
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

    def dataset_command(name: str, help: str, default: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help)
        p.add_argument(
            "--dataset", default=default, help=f"name or path (default {default})"
        )
        p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
        _add_config_args(p)
        return p

    p = dataset_command(
        "train", "train CVM-Net-I on a dataset's training pairs", "synthcity_train"
    )
    p.set_defaults(func=_cmd_train)
    p = dataset_command(
        "embed", "compute and cache descriptors (training if needed)", "synthcity"
    )
    p.add_argument("--descriptors", help="use this descriptor file instead")
    p.set_defaults(func=_cmd_embed)
    p = dataset_command(
        "recall",
        "retrieval recall at top-1 % / top-10 % and its curve",
        "synthcity_test",
    )
    p.add_argument("--descriptors", help="use this descriptor file instead")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument(
        "--plot",
        help="recall curve and fix error along the drive, PNG "
        "(default recall-NAME.png)",
    )
    p.set_defaults(func=_cmd_recall)
    p = dataset_command(
        "compare", "every estimator on the same descriptors and noise", "synthcity"
    )
    p.add_argument("--methods", help="comma-separated (default: compare.methods)")
    p.add_argument(
        "--runs", type=int, help="runs with common random numbers (default 5)"
    )
    p.add_argument("--start", choices=("known", "unknown"), help="start prior")
    p.add_argument("--out", help="results folder (default results/compare-NAME-TIME)")
    p.add_argument("--descriptors", help="use this descriptor file")
    p.add_argument("--json", action="store_true", help="metrics as JSON on stdout")
    p.set_defaults(func=_cmd_compare)
    p = sub.add_parser("sweep", help="a design-choice study on Dask (resumable)")
    p.add_argument("sweep", help="a sweep YAML, e.g. configs/sweeps/smoke.yaml")
    p.add_argument("--scheduler", help="ADDRESS of a Dask scheduler, or 'serial'")
    p.add_argument("--workers", type=int, help="local worker processes (default ≤ 2)")
    p.add_argument("--store", help="artefact store shared by all workers")
    p.add_argument("-q", "--quiet", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_sweep)
    p = sub.add_parser("sweep-plot", help="the paper's figures from a sweep's table")
    p.add_argument("folder", help="the sweep's folder (holding results.csv)")
    p.set_defaults(func=_cmd_sweep_plot)
    p = sub.add_parser("plot", help="redraw a results folder's figures from its files")
    p.add_argument("results")
    p.set_defaults(func=_cmd_plot)
    desc = sub.add_parser("descriptors", help="descriptors made by another network")
    dsc = desc.add_subparsers(
        dest="descriptors_command", metavar="ACTION", required=True
    )
    p = dsc.add_parser("import", help="check and store .npy/.npz/.h5/.mat descriptors")
    p.add_argument("file")
    p.add_argument("--aerial", help="the aerial .npy when FILE is the ground .npy")
    p.add_argument("--dataset", default="synthcity", help="name or path")
    _add_config_args(p)
    p.set_defaults(func=_cmd_descriptors_import)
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
