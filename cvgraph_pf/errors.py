"""The one exception type for errors a user can cause."""


class CvgraphError(Exception):
    """Bad input or a request that cannot be met: the message says what and where.

    ``cvgraph`` raises the same type, so one ``except CvgraphError`` covers both
    packages, and the command line prints the message in one line.
    """
