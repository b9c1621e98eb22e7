"""Two commands on one empty data root: one builds each cached artefact while
the other waits, and both end with the same result."""

import os
import subprocess
import sys

import numpy as np
from testdata import TINY_CITY, TINY_TRAIN

from cvgraph.data.synthcity.make import ensure_synthcity


def test_two_commands_at_once_build_one_network(tmp_path):
    city = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], tmp_path / "data")
    env = {**os.environ, "CVGRAPH_DATA": str(tmp_path / "root")}
    cmd = [sys.executable, "-m", "cvgraph", "embed", "--dataset", str(city), "-q"]
    procs = [
        subprocess.Popen(
            [*cmd, *TINY_TRAIN], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1].decode() for o in outs]
    assert outs[0][0] == outs[1][0]  # both report the same descriptors
    stderr = b"".join(o[1] for o in outs).decode()
    assert stderr.count("training one now") == 1, stderr
    assert "resuming" not in stderr
    root = tmp_path / "root"
    models = [p for p in (root / "models").iterdir() if p.is_dir()]
    assert len(models) == 1 and (models[0] / "model.json").is_file()
    cached = list((root / "descriptors").rglob("*.npz"))
    assert len(cached) == 1
    ground = np.load(cached[0])["ground"]
    assert ground.shape == (200, 64) and np.isfinite(ground).all()
