"""cvgraph — cross-view localisation of a ground vehicle: descriptors, evidence,
particle filters (``cvgraph_pf``) and a GTSAM factor-graph backend."""

from cvgraph_pf.errors import CvgraphError

__version__ = "0.1.0"

__all__ = ["CvgraphError", "__version__"]
