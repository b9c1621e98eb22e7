"""The GTSAM factor-graph backend."""

from cvgraph_pf import FixModel

from .localizer import MODES, FactorGraphLocalizer
from .nodes import PoseMotion, world_covariance

__all__ = [
    "MODES",
    "FactorGraphLocalizer",
    "FixModel",
    "PoseMotion",
    "world_covariance",
]
