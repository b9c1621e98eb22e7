"""Resampling schemes, registered by name, and the effective sample size.

Every scheme takes weights ``(M,)`` (normalised or not) and a generator and
returns ``n`` (default M) ancestor indices. ``validate=False`` skips the input
checks for callers that hold finite weights already (the filter). The cumulative
sum is normalised with its last element forced to exactly 1, and positions are
kept strictly below 1, so round-off can never index past the last particle.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from ._compiled import compiled
from .errors import CvgraphError

_BELOW_ONE = np.nextafter(1.0, 0.0)
_ONES = np.ones(1)

Resampler = Callable[..., np.ndarray]


def _normalised(weights: object, validate: bool = True) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if validate:
        if w.ndim != 1 or w.size == 0:
            raise CvgraphError(
                f"weights: expected a non-empty 1-D array, got {w.shape}"
            )
        if not np.isfinite(w).all() or (w < 0).any():
            raise CvgraphError("weights: every weight must be finite and ≥ 0")
    with np.errstate(over="ignore"):
        total = w.sum()
    if not np.isfinite(total):
        # Finite weights near the float limit overflow their sum: divide by the
        # largest first (what normalising in log space does).
        w = w / w.max()
        total = w.sum()
    if validate and total <= 0:
        raise CvgraphError("weights: all weights are zero")
    return w / total


def _cumulative(w: np.ndarray) -> np.ndarray:
    """The cumulative sum along the last axis (one row of weights, or many)."""
    cs = np.cumsum(w, axis=-1)
    cs /= cs[..., -1:]
    cs[..., -1] = 1.0
    return cs


def _pick(cs: np.ndarray, positions: np.ndarray) -> np.ndarray:
    np.minimum(positions, _BELOW_ONE, out=positions)
    return np.searchsorted(cs, positions, side="right")


def _scheme(core: Callable[[np.ndarray, np.random.Generator, int], np.ndarray]):
    """A public resampler from ``core(normalised_weights, rng, n)``."""

    @functools.wraps(core)
    def resample(
        weights: object,
        rng: np.random.Generator,
        n: int | None = None,
        validate: bool = True,
    ) -> np.ndarray:
        w = _normalised(weights, validate)
        return core(w, rng, w.size if n is None else n)

    return resample


@_scheme
def sus(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """Stochastic universal sampling (Baker 1987): one offset, ``n`` equal strides.

    Particle i gets ⌊n·wᵢ⌋ or ⌈n·wᵢ⌉ copies, never anything else.
    """
    return _sus_picks(w[None], _ONES, np.array([rng.random()]), n)[0]


def sus_rows(weights: np.ndarray, rngs: list[np.random.Generator]) -> np.ndarray:
    """``sus`` of each row of finite, non-negative weights ``(R, M)``, row r
    drawing from ``rngs[r]``: the indices R calls of ``sus`` would give (the
    same sums, row by row), with one pass of arithmetic for all rows."""
    w = np.asarray(weights, dtype=np.float64)
    n = w.shape[1]
    if w.max(initial=0.0) < np.finfo(np.float64).max / n:  # no sum can overflow
        total = w.sum(axis=1)
    else:
        with np.errstate(over="ignore"):
            total = w.sum(axis=1)
    if not np.isfinite(total).all():  # the lone path rescales such rows
        pairs = zip(w, rngs, strict=True)
        return np.stack([sus(row, g, validate=False) for row, g in pairs])
    return _sus_picks(w, total, np.array([g.random() for g in rngs]), n)


def _sus_picks(w, total, offsets, n: int) -> np.ndarray:
    """``n`` SUS picks from each row of ``w / total``, row r from offset
    ``offsets[r]``: compiled where numba is installed, else numpy's
    ``_cumulative`` and ``_pick`` row by row (the same indices)."""
    out = np.empty((len(w), n), dtype=np.intp)
    kernel = compiled(_sus_kernel)
    if kernel is not None:
        kernel(w, total, offsets, out)
        return out
    cs = _cumulative(w / total[:, None])
    positions = (offsets[:, None] + np.arange(n)) / n
    for i in range(len(w)):
        out[i] = _pick(cs[i], positions[i])
    return out


def _sus_kernel(w, total, offsets, out):
    """SUS of each row of ``w`` scaled by ``1 / total``, offsets given, ``n =
    out.shape[1]`` picks a row: the very operations of ``_cumulative`` and
    ``_pick`` (a running sum, one division by its end, positions clipped below
    1), the sorted positions merged into the sums rather than searched."""
    m = w.shape[1]
    n = out.shape[1]
    cs = np.empty(m)
    for r in range(w.shape[0]):
        acc = 0.0
        for i in range(m):
            acc += w[r, i] / total[r]
            cs[i] = acc
        end = cs[m - 1]
        for i in range(m):
            cs[i] /= end
        cs[m - 1] = 1.0
        j = 0
        for i in range(n):
            pos = min((offsets[r] + i) / n, _BELOW_ONE)
            while j < m and cs[j] <= pos:  # searchsorted's side="right"
                j += 1
            out[r, i] = j


# Systematic resampling (Kitagawa 1996) is the same scheme as SUS under another
# name; both names are kept so configs from either literature read naturally.
systematic = sus


@_scheme
def stratified(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """One uniform draw inside each of ``n`` equal strata."""
    positions = (rng.random(n) + np.arange(n)) / n
    return _pick(_cumulative(w), positions)


@_scheme
def multinomial(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` independent draws (returned in ascending index order)."""
    return _pick(_cumulative(w), np.sort(rng.random(n)))


@_scheme
def residual(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """⌊n·wᵢ⌋ copies of each particle, the remainder drawn multinomially."""
    scaled = n * w
    copies = np.floor(scaled).astype(np.intp)
    rest = n - int(copies.sum())
    fixed = np.repeat(np.arange(w.size), copies)
    if rest == 0:
        return fixed
    extra = multinomial(scaled - copies, rng, rest, validate=False)
    return np.sort(np.concatenate([fixed, extra]))


RESAMPLERS: dict[str, Resampler] = {
    "sus": sus,
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
}


def get_resampler(name: str) -> Resampler:
    """The resampler registered as ``name``."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        known = ", ".join(RESAMPLERS)
        raise CvgraphError(f"resampler: unknown '{name}' (known: {known})") from None


def ess(weights: object, validate: bool = True) -> float:
    """Effective sample size ``1 / Σ wᵢ²`` of the normalised weights."""
    w = _normalised(weights, validate)
    return float(1.0 / np.dot(w, w))


def ess_rows(weights: np.ndarray, totals: np.ndarray) -> list[float]:
    """``ess`` of each row of weights ``(R, M)`` whose sums ``totals (R,)``
    are finite and positive (``w.sum(axis=1)``): what R calls of ``ess``
    give, without checking each row again."""
    w = weights / totals[:, None]
    return [float(1.0 / np.dot(row, row)) for row in w]
