"""``from_config``: a component built from any settings object or mapping."""

from __future__ import annotations

import inspect
from collections.abc import Mapping

_UNSET = object()


def settings_for(fn, conf: object, exclude: tuple[str, ...] = ()) -> dict:
    """The keyword arguments of ``fn`` that ``conf`` sets: its attributes (or
    keys, for a mapping) named like ``fn``'s parameters, but for ``exclude``
    (those the caller passes itself). What ``conf`` does not set keeps
    ``fn``'s own default, so the default lives in one place."""
    names = [
        n
        for n, p in inspect.signature(fn).parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        and n != "self"
        and n not in exclude
    ]
    if isinstance(conf, Mapping):
        return {n: conf[n] for n in names if n in conf}
    out = {}
    for n in names:
        value = getattr(conf, n, _UNSET)
        if value is not _UNSET:
            out[n] = value
    return out
