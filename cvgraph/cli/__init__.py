"""The ``cvgraph`` command line. Thin: each sub-command imports its stage lazily."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys

from .. import __version__
from ..errors import CvgraphError
from .data import add_dataset_commands, add_record_commands


def _add_set_arg(p: argparse.ArgumentParser, help: str) -> None:
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help=help,
    )  # fmt: skip


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-c", "--config", help="a YAML config (default: the paper's)")
    _add_set_arg(p, "override one config key, e.g. --set filter.n_particles=1000")


def _cmd_config(args: argparse.Namespace) -> int:
    import yaml

    from ..config import load_config

    cfg = load_config(args.config, args.overrides)
    sys.stdout.write(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    return 0


def _resolved_dataset(args: argparse.Namespace):
    from ..config import load_config
    from ..data.registry import resolve

    cfg = load_config(args.config, args.overrides)
    resolved = resolve(args.dataset, cfg)
    return cfg, resolved, resolved.load()


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from ..descriptors.pipeline import ensure_model

    cfg, resolved, ds = _resolved_dataset(args)
    logging.getLogger("cvgraph").setLevel(logging.INFO)  # one line per epoch
    # `train` trains: a shipped network never stands in for it here.
    train_cfg = dataclasses.replace(cfg.train, shipped=False)
    out = ensure_model(resolved, ds, train_cfg, progress=not args.quiet)
    meta = json.loads((out / "model.json").read_text())
    last = meta["history"][-1]
    print(f"model: {out}")
    print("last epoch: " + ", ".join(f"{k} {v:.4g}" for k, v in last.items()))
    return 0


def _descriptors(args, cfg, resolved, ds):
    from pathlib import Path

    from ..descriptors.pipeline import descriptors_from_file, ensure_descriptors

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

    from ..evidence.report import format_recall, recall_json, recall_reports
    from ..plots.evidence import draw_evidence

    cfg, resolved, ds = _resolved_dataset(args)
    d = _descriptors(args, cfg, resolved, ds)
    reports = recall_reports(ds, resolved, d, cfg)
    out = recall_json(reports, ds, d)
    plot = Path(args.plot or f"recall-{Path(args.dataset).name}.png")
    out["plot"] = str(draw_evidence(reports, plot))
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(format_recall(out["splits"]))
        print(f"figure: {plot}")
    return 0


def _cmd_descriptors_import(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..descriptors.pipeline import import_descriptors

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

    from ..config import load_config
    from ..harness.compare import run_comparison
    from ..harness.methods import factorial
    from ..harness.report import compare_json, compare_tables
    from ..plots.compare import draw_all

    cfg = load_config(args.config, args.overrides)
    if args.factorial and args.methods:
        raise CvgraphError("compare: give --methods or --factorial, not both")
    methods = args.methods.split(",") if args.methods else cfg.compare.methods
    if args.factorial:
        methods = factorial()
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
        finish=draw_all,
    )
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps(compare_json(result, wall, start), indent=2))
    else:
        print(compare_tables(result, wall))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from ..plots.compare import draw_all

    for path in draw_all(args.results):
        print(path)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ..data.registry import data_root
    from ..sweep.run import run_sweep
    from ..sweep.spec import load_sweep

    sweep = load_sweep(args.sweep, args.overrides, args.name)
    store = Path(args.store) if args.store else data_root() / "sweeps"
    out = run_sweep(
        sweep,
        store,
        args.scheduler,
        args.workers,
        progress=not args.quiet,
        data_root=args.data_root,
    )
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
    from ..plots.sweep import draw_sweep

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

    add_dataset_commands(sub, _add_config_args)
    add_record_commands(sub, _add_config_args)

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
        "retrieval recall at top-1 %% / top-10 %% and its curve",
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
    p.add_argument("--methods", help="comma-separated ESTIMATOR:MODEL, dr or alias")
    p.add_argument("--factorial", action="store_true", help="every estimator × model")
    p.add_argument(
        "--runs", type=int, help="runs with common random numbers (default 5)"
    )
    p.add_argument("--start", choices=("known", "unknown", "global"), help="start")
    p.add_argument("--out", help="results folder (default results/compare-NAME-TIME)")
    p.add_argument("--descriptors", help="use this descriptor file")
    p.add_argument("--json", action="store_true", help="metrics as JSON on stdout")
    p.set_defaults(func=_cmd_compare)
    p = sub.add_parser("sweep", help="a design-choice study on Dask (resumable)")
    p.add_argument("sweep", help="a sweep YAML, e.g. configs/sweeps/smoke.yaml")
    p.add_argument("--scheduler", help="ADDRESS of a Dask scheduler, or 'serial'")
    p.add_argument("--workers", type=int, help="local worker processes (default ≤ 2)")
    p.add_argument("--store", help="artefact store shared by all workers")
    p.add_argument(
        "--data-root",
        help="datasets, networks and descriptors from this data root (default: "
        "the store's own; e.g. $CVGRAPH_DATA to reuse what compare trained)",
    )
    _add_set_arg(p, "override a key of the sweep file's base, e.g. synthcity.seed=1")
    p.add_argument(
        "--name",
        help="the table's name (default: the file's, with the --set overrides)",
    )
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
