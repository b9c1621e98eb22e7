"""Dataset names: ``<source>_<split>`` (split complete, train or test), or
``<source>`` alone for both evaluation splits; a directory path works too.

Sources: ``synthcity`` (built in, generated on first use and cached under the
data root) and ``airsim`` (recordings in the project's format that a user puts
under ``<data root>/airsim``). The data root is the user cache directory, or
``$CVGRAPH_DATA`` when set.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import CvgraphError
from .dataset import load_dataset

SOURCES = ("synthcity", "airsim")
IMU_ONLY = ("kitti_imu",)  # real IMU + GPS drives without images
SPLIT_NAMES = ("complete", "train", "test")
EVALUATION = ("complete", "test")


def data_root() -> Path:
    """Where datasets live: ``$CVGRAPH_DATA`` or the user cache directory."""
    env = os.environ.get("CVGRAPH_DATA")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("cvgraph")) / "data"


def imports_root() -> Path:
    """Where ``cvgraph dataset import`` puts a dataset named without a path."""
    return data_root() / "imports"


@dataclass(frozen=True)
class Resolved:
    """A dataset name resolved: its source, the splits asked for, and its path."""

    source: str
    splits: tuple[str, ...]
    path: Path
    ground_variant: str
    aerial_variant: str

    def load(self, check_image_files: bool = True):
        """The ``Dataset`` (or, for ``kitti_imu``, the ``KittiImu`` record);
        ``check_image_files`` False skips the check of every image file."""
        if self.source == "kitti_imu":
            from .kitti import load_kitti_imu

            return load_kitti_imu()
        return load_dataset(self.path, check_image_files)


def parse_name(name: str) -> tuple[str, tuple[str, ...]]:
    """``synthcity_test`` → ("synthcity", ("test",)); ``synthcity`` → both splits."""
    if name in SOURCES:
        return name, EVALUATION
    source, _, split = name.rpartition("_")
    if source in SOURCES and split in SPLIT_NAMES:
        return source, (split,)
    known = ", ".join([*(f"{s}[_complete|_train|_test]" for s in SOURCES), *IMU_ONLY])
    raise CvgraphError(
        f"dataset '{name}': unknown name (known: {known}, an imported name, or a path)"
    )


def resolve(name: str, cfg) -> Resolved:
    """Find (generating synthcity if needed) the dataset ``name`` for config ``cfg``."""
    from .synthcity.make import aerial_variant, ensure_synthcity, ground_variant

    ds = cfg.dataset
    g, a = ground_variant(ds.fov), aerial_variant(ds.altitude, ds.pitch)
    if name in IMU_ONLY:
        from .kitti import load_kitti_imu

        return Resolved(name, ("complete",), load_kitti_imu().root, "", "")
    path = Path(name).expanduser()
    if os.sep in name or path.is_dir():
        if not (path / "manifest.json").is_file():
            raise CvgraphError(f"dataset {path}: no manifest.json there")
        return Resolved("path", EVALUATION, path, *_variants(path, g, a))
    imported = _imported(name)
    if imported is not None:
        where, splits = imported
        return Resolved("imported", splits, where, *_variants(where, g, a))
    source, splits = parse_name(name)
    if source == "synthcity":
        where = ensure_synthcity(
            cfg.synthcity, [ds.fov], [(ds.altitude, ds.pitch)], data_root()
        )
        return Resolved(source, splits, where, g, a)
    where = data_root() / "airsim"
    if not (where / "manifest.json").is_file():
        raise CvgraphError(
            f"dataset '{name}': no AirSim recordings at {where} — put a dataset "
            "directory there in the format of docs/dataset-format.md (manifest.json, "
            "poses.csv, aerial.csv, images), or use the built-in 'synthcity'"
        )
    return Resolved(source, splits, where, *_variants(where, g, a))


def _imported(name: str) -> tuple[Path, tuple[str, ...]] | None:
    """``NAME`` or ``NAME_<split>`` of a dataset under ``<data root>/imports``."""
    root = imports_root()
    if (root / name / "manifest.json").is_file():
        return root / name, EVALUATION
    base, _, split = name.rpartition("_")
    if split in SPLIT_NAMES and (root / base / "manifest.json").is_file():
        return root / base, (split,)
    return None


def _variants(root: Path, ground: str, aerial: str) -> tuple[str, str]:
    """The configured variants, or a dataset's only variant of a kind when it
    lacks the configured one (a recording or an import has one of each)."""
    from .manifest import read_manifest

    manifest = read_manifest(root)
    out = []
    for wanted, key in ((ground, "ground_variants"), (aerial, "aerial_variants")):
        have = list(manifest.get(key, {}))
        out.append(have[0] if wanted not in have and len(have) == 1 else wanted)
    return out[0], out[1]


def list_local() -> list[dict]:
    """What is on disk under the data root."""
    out = []
    root = data_root()
    for manifest in sorted(root.glob("synthcity/*/manifest.json")):
        out.append({"source": "synthcity", "path": str(manifest.parent)})
    if (root / "airsim" / "manifest.json").is_file():
        out.append({"source": "airsim", "path": str(root / "airsim")})
    for manifest in sorted(imports_root().glob("*/manifest.json")):
        out.append({"source": "imported", "path": str(manifest.parent)})
    return out
