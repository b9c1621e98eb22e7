"""Running a sweep: on a Dask ``LocalCluster`` (default), on an existing
cluster (``scheduler``), or serially in this process — one code path of tasks.
The tidy table is assembled from the finished (cell, run) artefacts."""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
import time
from pathlib import Path

from tqdm import tqdm

from ..errors import CvgraphError
from ..io import atomic_file, write_json
from .spec import Sweep
from .tasks import descriptor_sets, prepare, run_cell

logger = logging.getLogger("cvgraph")


def _group(sets: list[str]) -> str:
    """The descriptor identity of a cell, from its resolved settings (so that a
    default spelt out and a default left out share one network)."""
    import dataclasses

    from ..config import load_config

    cfg = load_config(None, descriptor_sets(sets))
    blob = json.dumps(
        [
            dataclasses.asdict(cfg.dataset),
            dataclasses.asdict(cfg.synthcity),
            dataclasses.asdict(cfg.train),
        ],
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _client(scheduler: str | None, workers: int | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    n = workers or min(2, os.cpu_count() or 1)
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.WARNING,
    )
    return Client(cluster), cluster


def run_sweep(
    sweep: Sweep,
    store: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    data_root: str | Path | None = None,
) -> dict:
    """Compute every (cell, run) not already done; write the tidy table.

    Datasets, networks and descriptors live in the store's own ``data`` folder
    unless ``data_root`` names another (e.g. the one ``cvgraph compare`` uses,
    so that the sweep reuses the networks it already trained)."""
    store = Path(store)
    data_root = str(Path(data_root) if data_root else store / "data")
    threads = sweep.threads
    cells = sweep.cells
    group_of = {c.key(): _group(c.as_sets()) for c in cells}
    groups = {group_of[c.key()]: descriptor_sets(c.as_sets()) for c in cells}
    jobs = [(c, r) for c in cells for r in range(sweep.runs)]
    bar = tqdm(
        total=len(jobs), desc=f"sweep {sweep.name}", disable=not progress or None
    )
    done, failures = [], []
    t0 = time.perf_counter()
    if scheduler == "serial":
        preps = {}
        for g, sets in groups.items():
            try:
                preps[g] = prepare(sets, data_root, threads)
            except Exception as exc:
                preps[g] = exc
        for cell, r in jobs:
            prep = preps[group_of[cell.key()]]
            try:
                if isinstance(prep, Exception):
                    raise prep
                done.append(
                    (
                        cell.study,
                        run_cell(
                            cell.as_sets(),
                            cell.method,
                            r,
                            list(sweep.splits),
                            data_root,
                            threads,
                            prep,
                            str(store),
                            cell.label(),
                        ),
                    )
                )
            except Exception as exc:
                failures.append(
                    {**cell.label(), "run": r, "error": f"{type(exc).__name__}: {exc}"}
                )
            bar.update(1)
    else:
        from dask.distributed import as_completed

        client, cluster = _client(scheduler, workers)
        try:
            pf = {
                g: client.submit(
                    prepare, sets, data_root, threads, key=f"prepare-{g}", pure=False
                )
                for g, sets in groups.items()
            }
            futures = {}
            for cell, r in jobs:
                fut = client.submit(
                    run_cell,
                    cell.as_sets(),
                    cell.method,
                    r,
                    list(sweep.splits),
                    data_root,
                    threads,
                    pf[group_of[cell.key()]],
                    str(store),
                    cell.label(),
                    key=f"run-{cell.key()}-{r}",
                    pure=False,
                )
                futures[fut] = (cell, r)
            for fut in as_completed(futures):
                cell, r = futures[fut]
                try:
                    done.append((cell.study, fut.result()))
                except Exception as exc:
                    failures.append(
                        {
                            **cell.label(),
                            "run": r,
                            "error": f"{type(exc).__name__}: {exc}",
                        }
                    )
                bar.update(1)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    bar.close()
    wall = time.perf_counter() - t0
    for f in failures:
        logger.warning("sweep: cell failed: %s", f)
    table = write_table(store / sweep.name, done)
    write_json(store / sweep.name / "failures.json", failures)
    return {
        "table": str(table),
        "rows": sum(1 for _ in open(table)) - 1,
        "failures": failures,
        "wall_s": wall,
        "jobs": len(jobs),
    }


def write_table(folder: Path, done: list[tuple[str, str]]) -> Path:
    """results.csv and results.parquet: a row per cell × run × split × method;
    ``done`` pairs each finished artefact with its cell's ``study`` (grid axes)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = [
        {"study": study, **row}
        for study, p in sorted(done)
        for row in json.loads(Path(p).read_text())
    ]
    if not rows:
        raise CvgraphError("sweep: no cell finished; nothing to tabulate")
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_file(folder / "results.csv") as tmp, tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, columns)
        w.writeheader()
        w.writerows(rows)
    data = {c: [r.get(c) for r in rows] for c in columns}
    with atomic_file(folder / "results.parquet") as tmp:
        pq.write_table(pa.table(data), tmp)
    return folder / "results.csv"
