"""Sweep files: a base of config overrides and grids whose cartesian products,
united, are the cells of the study."""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

from ..config import load_config, parse_override
from ..errors import CvgraphError
from ..harness import methods
from ..io import read_yaml

KNOWN = {"name", "base", "runs", "grids", "splits", "threads"}
_NAME_CHARS = "A-Za-z0-9._=+-"  # what a table's folder name may hold


@dataclass(frozen=True)
class Cell:
    """One point of the study: config overrides and a method name."""

    overrides: tuple[tuple[str, object], ...]
    method: str
    axes: frozenset[str] = frozenset()  # the grid lists that vary it (not in key())

    def as_sets(self) -> list[str]:
        return [f"{k}={json.dumps(v)}" for k, v in self.overrides]

    def label(self) -> dict:
        return {**dict(self.overrides), "method": self.method}

    @property
    def study(self) -> str:
        """The grid axes that vary this cell, e.g. ``dataset.altitude``."""
        return "+".join(sorted(self.axes))

    def key(self) -> str:
        blob = json.dumps([self.overrides, self.method], sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    name: str
    runs: int
    splits: tuple[str, ...]
    threads: int
    cells: tuple[Cell, ...]
    source: Path

    def config(self, cell: Cell):
        """The resolved config of ``cell`` as its tasks run it (strict: a
        mistyped key fails), the sweep's training threads included."""
        return task_config(cell.as_sets(), self.threads)


def task_config(sets: list[str], threads: int):
    """The config a sweep task runs: its overrides, trained with ``threads``."""
    return load_config(None, [*sets, f"train.threads={threads}"])


def _check_overrides(path: Path, items: dict) -> None:
    for key, value in items.items():
        if key in _METHOD_AXES:
            continue
        try:
            load_config(None, [f"{key}={json.dumps(value)}"])
        except CvgraphError as exc:
            raise CvgraphError(f"{path}: {exc}") from None


_METHOD_AXES = ("method", "estimator", "model")


def _method(path: Path, i: int, point: dict, base: dict) -> str:
    """The cell's method: ``method``, or ``estimator:model`` from those two
    axes; checked against the known methods (and the base's custom ones)."""
    if "method" in point:
        name = str(point.pop("method"))
    else:
        name = f"{point.pop('estimator')}:{point.pop('model')}"
    try:
        methods.check([name], base.get("compare.custom") or {})
    except CvgraphError as exc:
        raise CvgraphError(f"{path}: grids[{i}]: {exc}") from None
    return name


def _base_sets(p: Path, sets: list[str], grids: list) -> dict:
    """``--set key=value`` texts as base entries; a key a grid sets, or a
    method axis, cannot be fixed from outside."""
    in_grids = {k for g in grids if isinstance(g, dict) for k in g}
    out = {}
    for text in sets:
        value = parse_override(text)
        key = text.split("=", 1)[0]
        for part in key.split("."):
            value = value[part]
        if key in _METHOD_AXES or key in in_grids:
            raise CvgraphError(
                f"{p}: --set {key}: the sweep's grids set it; choose it there"
            )
        out[key] = value
    return out


def _derived_name(name: str, extra: dict) -> str:
    """The table's name when ``--set`` changed the base: the file's name with
    each override appended, so that each variant keeps its own table."""
    shown = {k: v if isinstance(v, str) else json.dumps(v) for k, v in extra.items()}
    tail = "+".join(f"{k}={v}" for k, v in shown.items())
    return re.sub(f"[^{_NAME_CHARS}]", "_", f"{name}+{tail}")


def load_sweep(
    path: str | Path, sets: list[str] = (), name: str | None = None
) -> Sweep:
    """Parse and validate a sweep file; ``sets`` (``key=value``) override its
    base, and ``name`` its name (by default the name with the overrides)."""
    p = Path(path)
    data = read_yaml(p)
    if not isinstance(data, dict):
        raise CvgraphError(f"{p}: a sweep file is a mapping")
    unknown = set(data) - KNOWN
    if unknown:
        raise CvgraphError(f"{p}: unknown key(s) {', '.join(sorted(unknown))}")
    base = data.get("base") or {}
    grids = data.get("grids")
    if not isinstance(base, dict) or not isinstance(grids, list) or not grids:
        raise CvgraphError(
            f"{p}: needs 'base' (a mapping) and 'grids' (a list of mappings)"
        )
    extra = _base_sets(p, list(sets), grids)
    base = {**base, **extra}
    _check_overrides(p, base)
    cells: dict[str, Cell] = {}
    for i, grid in enumerate(grids):
        if not isinstance(grid, dict) or not (
            "method" in grid or {"estimator", "model"} <= set(grid)
        ):
            raise CvgraphError(
                f"{p}: grids[{i}] must be a mapping with a 'method' list, or "
                "'estimator' and 'model' lists"
            )
        if "method" in grid and ({"estimator", "model"} & set(grid)):
            raise CvgraphError(
                f"{p}: grids[{i}]: give 'method', or 'estimator' and 'model', not both"
            )
        # A list is an axis of the grid's study; a single value, held fixed.
        listed = frozenset(k for k, v in grid.items() if isinstance(v, list))
        axes = {k: v if isinstance(v, list) else [v] for k, v in grid.items()}
        for values in itertools.product(*axes.values()):
            point = dict(zip(axes, values, strict=True))
            _check_overrides(p, point)
            method = _method(p, i, point, base)
            merged = {**base, **point}
            cell = Cell(tuple(sorted(merged.items())), str(method), listed & set(point))
            if cell.key() in cells:  # the same cell from another grid
                old = cells[cell.key()]
                cell = Cell(old.overrides, old.method, old.axes | cell.axes)
            cells[cell.key()] = cell
    if name is None:
        name = str(data.get("name", p.stem))
        name = _derived_name(name, extra) if extra else name
    elif not re.fullmatch(f"[{_NAME_CHARS}]+", name) or set(name) == {"."}:
        raise CvgraphError(
            f"--name {name!r}: a table's folder name (letters, digits, . _ = + -)"
        )
    return Sweep(
        name,
        int(data.get("runs", 5)),
        tuple(data.get("splits", ["complete", "test"])),
        int(data.get("threads", 1)),
        tuple(cells.values()),
        p,
    )
