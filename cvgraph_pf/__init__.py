"""cvgraph_pf — the particle filter of Dixit, Verma & Tokekar for cross-view
localisation (PPF and CAPF), standalone: numpy, scipy and scikit-learn (and
numba, where installed, for the nearest-tile walk; the KD-tree otherwise)."""

from ._config import settings_for
from .aerial_map import AerialMap
from .batched import BatchedFilters
from .contract import Estimator
from .errors import CvgraphError
from .evidence import DescriptorEvidence, Evidence
from .filter import ParticleFilter, prior_from_query
from .filter_site import FilterSite
from .fix_models import MixtureFix, RobustFix
from .fixes import (
    DEFAULT_BANDWIDTH,
    PAPER_PAIRING_SIGMA,
    Fix,
    FixModel,
    cluster_fixes,
    mean_shift,
)
from .kernels import KERNEL_WIDTHS, KERNELS, robust_loss
from .likelihoods import CAPF, PPF, Likelihood, MeasurementModel, Update
from .priors import (
    InformationSite,
    MixturePrior,
    PositionPrior,
    Priors,
    site_from_likelihood,
)
from .resampling import RESAMPLERS, ess, get_resampler
from .state import Belief, Gaussian, ImuMotion, ImuSegment, Motion

__version__ = "0.1.0"

__all__ = [
    "CAPF",
    "DEFAULT_BANDWIDTH",
    "KERNELS",
    "KERNEL_WIDTHS",
    "PAPER_PAIRING_SIGMA",
    "PPF",
    "RESAMPLERS",
    "AerialMap",
    "BatchedFilters",
    "Belief",
    "CvgraphError",
    "DescriptorEvidence",
    "Estimator",
    "Evidence",
    "FilterSite",
    "Fix",
    "FixModel",
    "Gaussian",
    "ImuMotion",
    "ImuSegment",
    "InformationSite",
    "Likelihood",
    "MeasurementModel",
    "MixtureFix",
    "MixturePrior",
    "Motion",
    "ParticleFilter",
    "PositionPrior",
    "Priors",
    "RobustFix",
    "Update",
    "cluster_fixes",
    "ess",
    "get_resampler",
    "mean_shift",
    "prior_from_query",
    "robust_loss",
    "settings_for",
    "site_from_likelihood",
]
