"""The project's exception type, shared with ``cvgraph_pf``."""

from cvgraph_pf.errors import CvgraphError

__all__ = ["CvgraphError"]
