"""Recording through the real AirSim client against the stand-in server, then
``cvgraph compare --factorial`` on the recording.

Prints poses per second through the client (one pose = two pose sets and two
image requests) for the stand-in's rendering at two image sizes, with the
stand-in's own render time measured apart so that the client's share shows,
and the compare table of the small recording (city seed, route and sizes as
the CI test: synthcity's tiny city, 300 poses).

    PYTHONPATH=. python benchmarks/record_speed.py [--poses 300] [--runs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from testdata import TINY_CITY

from cvgraph.cli import main
from cvgraph.config import load_config
from cvgraph.data.synthcity.make import plan
from cvgraph.data.tables import write_table
from cvgraph.record.recorder import record_airsim
from cvgraph.record.settings import airsim_settings
from cvgraph.record.stand_in import StandInAirSim

# The CI test's city: synthcity's tiny one, 300 poses, aerial views at the pose.
CITY = dataclasses.replace(
    TINY_CITY, drive_poses=300, test_poses=100, pairing_sigma=0.0
)
SIZES = {
    "ci (32×16, 24²)": [
        "record.ground_width=32",
        "record.ground_height_px=16",
        "record.aerial_px=24",
    ],
    "default (256×128, 256²)": [],
}
TINY = ["train.preset=tiny", "train.epochs=3", "train.kmeans_init=false"]
TINY += ["train.val_poses=20", "filter.n_particles=100"]


def main_(poses: int, runs: int) -> None:
    city = dataclasses.replace(CITY, drive_poses=poses, test_poses=poses // 3)
    _, drive, _ = plan(city)
    tmp = Path(tempfile.mkdtemp(prefix="record-speed-"))
    route = tmp / "route.csv"
    r = drive.route
    write_table(route, {"t": r.t, "x": r.xy[:, 0], "y": r.xy[:, 1]})
    print("| images | poses | poses/s through the client | server render share |")
    print("|---|---:|---:|---:|")
    small = None
    for label, sets in SIZES.items():
        cfg = load_config(overrides=[*sets, "record.ground_height=2.0"]).record
        server = StandInAirSim.from_synthcity(city, airsim_settings(cfg))
        render = _timed_renders(server)
        out = tmp / label.split()[0]
        with server:
            rec = record_airsim(route, out, dataclasses.replace(cfg, port=server.port))
        share = render["s"] / rec.seconds
        print(f"| {label} | {rec.poses} | {rec.poses_per_s:.0f} | {share:.0%} |")
        small = small or out
    res = tmp / "compare"
    sets = [f"--set={s}" for s in TINY]
    main(
        [
            "compare",
            "--dataset",
            str(small),
            "--factorial",
            "--runs",
            str(runs),
            "--out",
            str(res),
            "-q",
            *sets,
        ]
    )


def _timed_renders(server: StandInAirSim) -> dict:
    """Wrap the stand-in's image call to add up the time it spends rendering."""
    spent = {"s": 0.0}
    image = server._image

    def timed(*a):
        t0 = time.perf_counter()
        out = image(*a)
        spent["s"] += time.perf_counter() - t0
        return out

    server._image = timed
    return spent


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=300)
    ap.add_argument("--runs", type=int, default=2)
    args = ap.parse_args()
    main_(args.poses, args.runs)
