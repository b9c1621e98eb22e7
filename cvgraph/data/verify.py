"""``cvgraph dataset verify``: every file against the SHA-256 recorded when the
dataset was written, and every image decoded.

Checksums live beside the files they cover, in the ``sha256sum`` format (so
``sha256sum -c SHA256SUMS`` checks them too): one ``SHA256SUMS`` at the root
for the tables and the map, one in each image folder. ``manifest.json`` is not
covered (it grows as variants are added); the loader checks it. A dataset
made by hand has no checksums: verify then decodes every image only, and says
so.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CvgraphError
from ..io import write_text

SUMS = "SHA256SUMS"
UNCOVERED = {"manifest.json", SUMS}


def sha256(path: Path) -> str:
    """The SHA-256 of a file, hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def record_checksums(folder: Path) -> Path:
    """Write ``folder/SHA256SUMS`` for every plain file in ``folder`` (not its
    subfolders, not hidden temporaries, not the manifest)."""
    folder = Path(folder)
    names = sorted(
        p.name
        for p in folder.iterdir()
        if p.is_file() and p.name not in UNCOVERED and not p.name.startswith(".")
    )
    lines = [f"{sha256(folder / n)}  {n}\n" for n in names]
    return write_text(folder / SUMS, "".join(lines))


def _read_sums(path: Path) -> dict[str, str]:
    out = {}
    for i, line in enumerate(path.read_text().splitlines(), start=1):
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64 or not name:
            raise CvgraphError(f"{path} line {i}: not '<sha256>  <file name>'")
        out[name] = digest
    return out


@dataclass
class Verification:
    """What ``verify`` looked at and what it found."""

    root: Path
    checked: int = 0  # files compared with a recorded SHA-256
    decoded: int = 0  # images decoded
    unrecorded: list[str] = field(default_factory=list)  # folders without sums
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def verify(ds) -> Verification:
    """Check ``ds`` (a loaded ``Dataset``) file by file."""
    report = Verification(ds.root)
    folders = [ds.root]
    images: dict[Path, tuple[int, int]] = {}
    seqs = [s for s in (ds.drive, ds.extra) if s is not None]
    for variant, meta in ds.ground_variants.items():
        folders.append(ds.root / "ground" / variant)
        size = (int(meta["width"]), int(meta["height"]))
        for s in seqs:
            images.update((s.image_path(variant, i), size) for i in range(len(s)))
    for variant, meta in ds.aerial_variants.items():
        folders.append(ds.root / "aerial" / variant)
        a = ds.aerial(variant)
        size = (int(meta["width"]), int(meta["height"]))
        images.update((a.image_path(i), size) for i in range(len(a)))
    recorded: dict[Path, tuple[str, Path]] = {}  # file -> (digest, its sums file)
    for folder in folders:
        sums = folder / SUMS
        if not sums.is_file():
            report.unrecorded.append(str(folder.relative_to(ds.root)) or ".")
            continue
        for name, digest in _read_sums(sums).items():
            recorded[folder / name] = (digest, sums)
    # Each file is read once: hashed if a digest was recorded, decoded if an image.
    for path in [*recorded, *(p for p in images if p not in recorded)]:
        if not path.is_file():
            where = recorded[path][1] if path in recorded else "the dataset's tables"
            report.problems.append(f"{path}: listed in {where} but missing")
            continue
        data = path.read_bytes()
        if path in recorded:
            digest, sums = recorded[path]
            if hashlib.sha256(data).hexdigest() != digest:
                report.problems.append(f"{path}: SHA-256 differs from {sums}")
            else:
                report.checked += 1
        if path in images:
            problem = _decode_problem(path, data, *images[path])
            if problem:
                report.problems.append(problem)
            else:
                report.decoded += 1
    return report


def _decode_problem(path: Path, data: bytes, width: int, height: int) -> str | None:
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        return f"{path}: cannot be decoded"
    if (img.shape[1], img.shape[0]) != (width, height):
        return (
            f"{path}: decodes to {img.shape[1]}×{img.shape[0]}, "
            f"manifest says {width}×{height}"
        )
    return None


def describe(report: Verification) -> str:
    """The lines ``cvgraph dataset verify`` prints for a dataset that passed."""
    lines = [
        f"{report.root}: {report.checked} files match their recorded SHA-256, "
        f"{report.decoded} images decode at their manifest size"
    ]
    if report.unrecorded:
        lines.append(
            "  no checksums recorded for: "
            + ", ".join(report.unrecorded)
            + " (decoded only)"
        )
    return "\n".join(lines)
