"""A sweep on a real Dask cluster — a scheduler and two workers, each its own
process on 127.0.0.1 — survives a worker killed in the middle of a task: the
table equals a serial run's, nothing lost, nothing counted twice."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cvgraph.sweep.run import run_sweep
from cvgraph.sweep.spec import load_sweep

SMOKE = Path(__file__).resolve().parents[3] / "configs" / "sweeps" / "smoke.yaml"


def _start(args, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        args,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env={**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"},
    )


def _rows(table: Path) -> list[dict]:
    with table.open() as fh:
        return list(csv.DictReader(fh))


def _figures(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("step_ms", "step_ms_p99")}


def _wait_for(what, timeout: float, every: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s")


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers without nannies (a killed
    worker stays dead), as separate processes."""
    from dask.distributed import Client

    file = tmp_path / "scheduler.json"
    procs = [
        _start(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(file),
            ],
            tmp_path / "scheduler.log",
        )
    ]
    _wait_for(file.is_file, 60)
    for i in range(2):
        procs.append(
            _start(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    "--scheduler-file",
                    str(file),
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--name",
                    f"w{i}",
                ],
                tmp_path / f"worker{i}.log",
            )
        )
    client = Client(scheduler_file=str(file), timeout=60)
    client.wait_for_workers(2, timeout=60)
    try:
        yield client, procs
    finally:
        client.close()
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def test_a_worker_killed_mid_task_loses_nothing_and_counts_nothing_twice(
    tmp_path, cluster
):
    client, procs = cluster
    sweep = load_sweep(SMOKE)
    serial = tmp_path / "serial"
    want = run_sweep(sweep, serial, scheduler="serial", progress=False)
    store = tmp_path / "cluster"
    shutil.copytree(
        serial / "data", store / "data"
    )  # the city and networks, not the runs
    address = client.scheduler.address
    result: dict = {}
    driver = threading.Thread(
        target=lambda: result.update(
            run_sweep(sweep, store, scheduler=address, progress=False)
        )
    )
    driver.start()

    def executing(dask_worker):  # local, so that cloudpickle sends it by value
        return [str(ts.key) for ts in dask_worker.state.executing]

    def busy_worker():
        for addr, keys in client.run(executing).items():
            if any(k.startswith("run-") for k in keys):
                return addr
        return None

    victim = _wait_for(busy_worker, 90)
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.kill(pid, signal.SIGKILL)
    driver.join(180)
    assert not driver.is_alive() and not result["failures"], result.get("failures")
    assert sum(p.poll() is not None for p in procs[1:]) == 1  # one worker died
    assert result["rows"] == want["rows"] == 16
    # Every figure equal, row for row, but the measured step time.
    got, ref = _rows(Path(result["table"])), _rows(Path(want["table"]))
    assert [_figures(r) for r in got] == [_figures(r) for r in ref]
    assert all(float(r["step_ms"]) > 0 for r in got)
    names = sorted(p.name for p in (store / "runs").glob("*.json"))
    assert names == sorted(p.name for p in (serial / "runs").glob("*.json"))
    assert len(names) == 8
