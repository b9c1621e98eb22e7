"""``cvgraph dataset import LAYOUT ROOT --out NAME``: public cross-view layouts
read into the project's dataset format.

- ``kitti-crossview``: a KITTI raw drive with the cross-view benchmark's
  satellite tiles — a time-ordered drive with GPS, velocity and IMU.
- ``vigor`` and ``cvusa``: geotagged (VIGOR) or merely paired (CVUSA) images
  for training and recall; they have no drive, and say so in the manifest.

Each importer parses the whole layout first (so a malformed one fails with one
line before anything is written) and hands an ``Imported`` to the writer.
"""

from __future__ import annotations

from .writer import Imported, write_imported

LAYOUTS = ("kitti-crossview", "vigor", "cvusa")


def read_layout(layout: str, root, cfg) -> Imported:
    """Parse ``root`` in ``layout`` with the ``importer`` section ``cfg``."""
    from ...errors import CvgraphError

    if layout == "kitti-crossview":
        from .kitti_crossview import read_kitti_crossview

        return read_kitti_crossview(root, cfg)
    if layout == "vigor":
        from .vigor import read_vigor

        return read_vigor(root, cfg)
    if layout == "cvusa":
        from .cvusa import read_cvusa

        return read_cvusa(root, cfg)
    raise CvgraphError(
        f"dataset import: unknown layout '{layout}' (known: {', '.join(LAYOUTS)})"
    )


__all__ = ["LAYOUTS", "Imported", "read_layout", "write_imported"]
