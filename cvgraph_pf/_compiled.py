"""numba's compilation where numba is installed; cvgraph_pf needs it nowhere.

A kernel is written once as plain Python over arrays (so that it reads, and
runs, without numba too) and compiled on first use.
"""

from __future__ import annotations

import functools
from collections.abc import Callable


@functools.cache
def compiled(kernel: Callable) -> Callable | None:
    """``kernel`` compiled by numba (cached on disk), or None without numba."""
    try:
        import numba
    except ImportError:
        return None
    return numba.njit(cache=True, nogil=True)(kernel)
