"""The GTSAM factor-graph backend."""

from .localizer import MODES, FactorGraphLocalizer, FixModel
from .nodes import PoseMotion, world_covariance

__all__ = [
    "MODES",
    "FactorGraphLocalizer",
    "FixModel",
    "PoseMotion",
    "world_covariance",
]
