"""Input checks that turn bad arrays into one-line CvgraphErrors."""

from __future__ import annotations

import numpy as np

from .errors import CvgraphError


def float_array(value: object, name: str, ndim: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 array, or a CvgraphError naming ``name``."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise CvgraphError(f"{name}: cannot be read as an array ({exc})") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise CvgraphError(f"{name}: expected numbers, got dtype {arr.dtype}")
    if ndim is not None and arr.ndim != ndim:
        raise CvgraphError(f"{name}: expected {ndim}-D, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    check_finite(arr, name)
    return arr


def check_finite(arr: np.ndarray, name: str, offset: int = 0) -> None:
    """Raise naming the first non-finite entry of ``arr`` (a block of rows
    starting at row ``offset`` of the array the message names)."""
    bad = ~np.isfinite(arr)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        value = arr[where]
        where = (where[0] + offset, *where[1:])
        raise CvgraphError(f"{name}: non-finite value {value} at index {where}")


def vector2(value: object, name: str) -> np.ndarray:
    """A finite 2-vector."""
    arr = float_array(value, name)
    if arr.shape != (2,):
        raise CvgraphError(f"{name}: expected shape (2,), got {arr.shape}")
    return arr


def covariance2(value: object, name: str) -> np.ndarray:
    """A finite, symmetric, positive semi-definite 2×2 matrix."""
    arr = float_array(value, name)
    if arr.shape != (2, 2):
        raise CvgraphError(f"{name}: expected shape (2, 2), got {arr.shape}")
    scale = max(float(np.abs(arr).max()), 1.0)
    if abs(arr[0, 1] - arr[1, 0]) > 1e-9 * scale:
        raise CvgraphError(f"{name}: not symmetric ({arr[0, 1]} != {arr[1, 0]})")
    arr = 0.5 * (arr + arr.T)
    smallest = float(np.linalg.eigvalsh(arr)[0])
    if smallest < -1e-9 * scale:
        raise CvgraphError(
            f"{name}: not positive semi-definite (smallest eigenvalue {smallest:.3g})"
        )
    return arr


def positive(value: float, name: str, allow_zero: bool = False) -> float:
    """A finite float > 0 (or ≥ 0)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise CvgraphError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = "≥ 0" if allow_zero else "> 0"
        raise CvgraphError(f"{name}: must be finite and {bound}, got {value!r}")
    return x


def positive_int(value: object, name: str) -> int:
    """An int ≥ 1 (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise CvgraphError(f"{name}: must be an integer ≥ 1, got {value!r}")
    return int(value)


def one_of(value: object, choices: tuple[str, ...], name: str) -> str:
    """``value`` when it is one of ``choices``."""
    if value not in choices:
        raise CvgraphError(f"{name}: '{value}' is not one of {', '.join(choices)}")
    return value
