"""The GTSAM factor-graph backend."""

from .localizer import MODES, FactorGraphLocalizer, FixModel

__all__ = ["MODES", "FactorGraphLocalizer", "FixModel"]
