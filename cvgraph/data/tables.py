"""Small CSV tables with strict columns and one-line errors naming file, row, field."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..errors import CvgraphError

# A column's type: float (finite), int, or str.
Columns = dict[str, type]
# Tables this large are parsed in one vectorised pass (a region's aerial.csv
# of 10⁶ rows: 2.5 s instead of 16 s); smaller ones need no pyarrow import.
VECTORISED_BYTES = 1 << 20


def read_table(
    path: Path,
    columns: Columns,
    optional: Columns | None = None,
    allow_empty: bool = False,
) -> dict[str, np.ndarray]:
    """Read ``path``; its header must hold every column of ``columns`` and nothing
    outside ``columns`` and ``optional``; it must have rows unless ``allow_empty``.

    A large table is parsed in one vectorised pass (pyarrow); one that this pass
    cannot take as it is (a bad or non-finite number, an empty or padded
    field, a short row, an integer written as 3.0) is read again cell by
    cell, which accepts what the format allows and names what it does not."""
    optional = optional or {}
    if not path.is_file():
        raise CvgraphError(f"{path}: file not found")
    header = _header(path, columns, optional)
    types = {**columns, **optional}
    fast = None
    if path.stat().st_size >= VECTORISED_BYTES:
        fast = _read_vectorised(path, header, types)
    out = fast if fast is not None else _read_cell_by_cell(path, header, types)
    if not len(out[header[0]]) and not allow_empty:
        raise CvgraphError(f"{path}: no rows")
    return out


def _header(path: Path, columns: Columns, optional: Columns) -> list[str]:
    with path.open(newline="") as fh:
        try:
            header = [h.strip() for h in next(csv.reader(fh))]
        except StopIteration:
            raise CvgraphError(f"{path}: empty file (no header)") from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise CvgraphError(f"{path}: missing column(s) {', '.join(missing)}")
    extra = [h for h in header if h not in columns and h not in optional]
    if extra:
        raise CvgraphError(f"{path}: unexpected column(s) {', '.join(extra)}")
    if len(set(header)) != len(header):
        raise CvgraphError(f"{path}: a column name appears twice")
    return header


def _read_vectorised(
    path: Path, header: list[str], types: Columns
) -> dict[str, np.ndarray] | None:
    """The table in one pass, or None where the cell-by-cell reader must
    decide (it gives the same values wherever both accept a table)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrow = {float: pa.float64(), int: pa.int64(), str: pa.string()}
    try:
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(column_names=header, skip_rows=1),
            parse_options=pacsv.ParseOptions(newlines_in_values=False),
            convert_options=pacsv.ConvertOptions(
                column_types={h: arrow[types[h]] for h in header},
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
                null_values=[],
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    out = {}
    for name in header:
        col = table.column(name)
        if types[name] is str:
            values = np.array(col.to_pylist(), dtype=str)
            if len(values) and (
                (np.char.str_len(values) == 0).any()
                or (np.char.strip(values) != values).any()
            ):
                return None
        else:
            values = col.to_numpy()
            if types[name] is float and not np.isfinite(values).all():
                return None
        out[name] = values.astype(np.float64 if types[name] is float else types[name])
    return out


def _read_cell_by_cell(
    path: Path, header: list[str], types: Columns
) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        next(reader)
        values: dict[str, list] = {h: [] for h in header}
        for row_no, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(header):
                raise CvgraphError(
                    f"{path} line {row_no}: {len(row)} fields, header has {len(header)}"
                )
            for name, text in zip(header, row, strict=True):
                values[name].append(
                    _parse(text.strip(), types[name], path, row_no, name)
                )
    out = {}
    for name, vals in values.items():
        kind = types[name]
        out[name] = np.array(vals, dtype=np.float64 if kind is float else kind)
    return out


def _parse(text: str, kind: type, path: Path, row_no: int, name: str):
    where = f"{path} line {row_no}, column '{name}'"
    if kind is str:
        if not text:
            raise CvgraphError(f"{where}: empty")
        return text
    try:
        value = float(text)
    except ValueError:
        raise CvgraphError(f"{where}: not a number ({text!r})") from None
    if not math.isfinite(value):
        raise CvgraphError(f"{where}: non-finite value {text}")
    if kind is int:
        if value != int(value):
            raise CvgraphError(f"{where}: not an integer ({text!r})")
        return int(value)
    return value


def write_table(path: Path, table: dict[str, np.ndarray], float_format: str = "%.6f"):
    """Write columns of equal length as CSV (floats with ``float_format``)."""
    names = list(table)
    n = len(table[names[0]])
    cols = []
    for name in names:
        col = np.asarray(table[name])
        if len(col) != n:
            raise ValueError(f"column {name} has {len(col)} rows, expected {n}")
        if col.dtype.kind == "f":
            cols.append([float_format % v for v in col])
        else:
            cols.append([str(v) for v in col])
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        writer.writerows(zip(*cols, strict=True))


# The columns of the format's tables, in their order (docs/dataset-format.md).
def pose_rows(ids, t, xy, z, yaw, split, aerial_id) -> dict[str, np.ndarray]:
    """The columns of poses.csv (or extra_poses.csv), in the format's order."""
    n = len(ids)
    return {
        "id": np.asarray(ids),
        "t": np.asarray(t),
        "x": xy[:, 0],
        "y": xy[:, 1],
        "z": np.broadcast_to(np.asarray(z, dtype=float), (n,)),
        "yaw": np.asarray(yaw),
        "split": np.broadcast_to(np.asarray(split), (n,)),
        "aerial_id": np.asarray(aerial_id),
    }


def aerial_rows(
    ids, position: dict, z, yaw, pitch, altitude, variant: str
) -> dict[str, np.ndarray]:
    """The columns of aerial.csv for one variant; ``position`` is ``{x, y}``
    or ``{lat, lon}``, the other values arrays or one value for every row."""
    n = len(ids)

    def column(v, dtype=float):
        return np.broadcast_to(np.asarray(v, dtype=dtype), (n,))

    return {
        "id": np.asarray(ids),
        **position,
        "z": column(z),
        "yaw": column(yaw),
        "pitch": column(pitch),
        "altitude": column(altitude),
        "variant": column(variant, str),
    }


def velocity_rows(t, vel) -> dict[str, np.ndarray]:
    """The columns of velocity.csv: world-frame velocity ``(T, 3)`` at ``t``."""
    return {"t": np.asarray(t), "vx": vel[:, 0], "vy": vel[:, 1], "vz": vel[:, 2]}


def imu_rows(t, acc, gyro) -> dict[str, np.ndarray]:
    """The columns of imu.csv."""
    axes = {f"a{k}": acc[:, j] for j, k in enumerate("xyz")}
    return {
        "t": np.asarray(t),
        **axes,
        **{f"g{k}": gyro[:, j] for j, k in enumerate("xyz")},
    }
