"""The dataset manifest: read and checked before anything else is loaded."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import CvgraphError

FORMAT_VERSION = 1


def read_manifest(root: Path) -> dict:
    """``root/manifest.json``, checked field by field (one-line errors)."""
    path = root / "manifest.json"
    if not root.is_dir():
        raise CvgraphError(f"{root}: not a dataset directory")
    if not path.is_file():
        raise CvgraphError(f"{path}: file not found (not a cvgraph dataset?)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CvgraphError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise CvgraphError(f"{path}: expected a JSON object")
    version = manifest.get("format_version")
    if not isinstance(version, int):
        raise CvgraphError(f"{path}: 'format_version' missing or not an integer")
    if version > FORMAT_VERSION:
        raise CvgraphError(
            f"{path}: format version {version} is newer than this cvgraph reads "
            f"({FORMAT_VERSION}); upgrade cvgraph"
        )
    for key in ("ground_variants", "aerial_variants"):
        variants = manifest.get(key, {})
        if not isinstance(variants, dict):
            raise CvgraphError(f"{path}: '{key}' must be an object")
        for name, spec in variants.items():
            if not isinstance(spec, dict):
                raise CvgraphError(f"{path}: '{key}.{name}' must be an object")
            for dim in ("width", "height"):
                v = spec.get(dim)
                if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                    raise CvgraphError(
                        f"{path}: '{key}.{name}.{dim}' must be a positive integer"
                    )
    frame = manifest.get("frame", {})
    if not isinstance(frame, dict):
        raise CvgraphError(f"{path}: 'frame' must be an object")
    origin = frame.get("origin")
    if origin is not None and not (
        isinstance(origin, dict)
        and all(isinstance(origin.get(k), (int, float)) for k in ("lat", "lon"))
    ):
        raise CvgraphError(f"{path}: 'frame.origin' must be null or {{lat, lon}}")
    if not isinstance(manifest.get("name", ""), str):
        raise CvgraphError(f"{path}: 'name' must be a string")
    return manifest
