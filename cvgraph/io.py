"""The project's file chores, each done one way: writing a file or a folder
so that no reader ever sees half of it, and reading YAML with the project's
one-line errors.

A temporary sibling (hidden, named by process and thread, ending ``.tmp`` so
that no ``*.npz`` or ``*.json`` glob picks it up) is written and renamed onto
the target when the block ends; when it raises, the temporary is removed and
the target is left as it was.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import shutil
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

from .errors import CvgraphError

logger = logging.getLogger("cvgraph")


def _sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")


def leftovers(folder: str | Path, of: str | None = None) -> list[Path]:
    """The temporaries that killed writers left in ``folder``; with ``of``,
    only those of the target of that name. Only safe to remove while no
    writer of them can be live, e.g. under the lock that guards their target:
    a folder that holds several targets needs ``of``."""
    return sorted(Path(folder).glob(f".{of}.*.tmp" if of else ".*.tmp"))


def remove_leftovers(folder: str | Path, of: str | None = None) -> None:
    """Remove ``leftovers(folder, of)``, files and folders alike."""
    for stale in leftovers(folder, of):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """``with atomic_file(p) as tmp:`` write ``tmp``; it becomes ``p`` when the
    block ends (replacing any old ``p``), and is removed if the block raises."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """``with atomic_dir(d) as tmp:`` fill the empty folder ``tmp``; it becomes
    ``d`` when the block ends (``d`` must not exist, or be empty), and is
    removed with its contents if the block raises."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(path)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextmanager
def file_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive lock on the file ``path`` (created if need be) for
    the block: one process builds a cached artefact while the others wait
    (saying so), then find it built."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            logger.warning("waiting for another cvgraph process (lock %s)", path)
            fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def lock_beside(path: str | Path) -> Path:
    """The lock file that guards building ``path``: ``path`` + ``.lock``."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


def build_once(path: str | Path, done: Callable[[], bool], build: Callable[[], object]):
    """Run ``build`` unless ``done()``; under ``path``'s lock, so that of two
    processes asking at once one builds and the other waits, then finds it
    done."""
    if done():
        return
    with file_lock(lock_beside(path)):
        if not done():
            build()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_file(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path: str | Path, data: Any, indent: int | None = 2) -> Path:
    """Write ``data`` as JSON atomically (numpy scalars as floats)."""
    return write_text(path, json.dumps(data, indent=indent, default=float))


def read_yaml(path: str | Path, what: str = "") -> Any:
    """The parsed YAML of ``path``; a missing file or bad YAML is a
    ``CvgraphError`` naming the file (``what`` prefixes it, e.g. ``"config"``)."""
    p = Path(path)
    name = f"{what} {p}" if what else str(p)
    try:
        return yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise CvgraphError(f"{name}: file not found") from None
    except IsADirectoryError:
        raise CvgraphError(f"{name}: is a folder, not a YAML file") from None
    except UnicodeDecodeError:
        raise CvgraphError(f"{name}: not a text file") from None
    except yaml.YAMLError as exc:
        raise CvgraphError(f"{name}: not valid YAML ({one_line(exc)})") from None


def thread_map(fn: Callable[[Any], Any], items) -> list:
    """``fn`` over ``items`` in threads, one per core (at most 8), results in
    order: for work that releases the GIL (image codecs, numba, large numpy
    operations)."""
    from concurrent.futures import ThreadPoolExecutor

    workers = max(1, min(8, len(os.sched_getaffinity(0))))
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(fn, items))


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (YAML's span several)."""
    return " ".join(str(exc).split())
