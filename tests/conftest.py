import numpy as np
import pytest
from testdata import write_tiny

import cvgraph_pf as pf


@pytest.fixture
def tiny(tmp_path):
    """A hand-made three-pose dataset directory."""
    return write_tiny(tmp_path / "tiny")


@pytest.fixture
def small_map():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    return pf.AerialMap(xy, np.eye(4, dtype=np.float32))
