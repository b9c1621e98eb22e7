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
