"""What ``cvgraph dataset info`` reports about a dataset."""

from __future__ import annotations

from .registry import resolve


def dataset_info(name: str, cfg) -> dict:
    """Counts per split and variant, area and path of the dataset ``name``."""

    resolved = resolve(name, cfg)
    ds = resolved.load()
    if resolved.source == "kitti_imu":
        return {
            "name": name,
            "path": str(ds.root),
            "splits": {"complete": len(ds.gps_t)},
            "imu_samples": len(ds.imu.t),
            "gps_fixes": len(ds.gps_t),
            "duration_s": float(ds.imu.t[-1] - ds.imu.t[0]),
            "variants": {},
            "n_aerial": {},
        }
    splits = {s: len(ds.split(s)) for s in ("complete", "train", "test")}
    if ds.extra is not None:
        splits["extra"] = len(ds.extra)
    return {
        "name": name,
        "path": str(ds.root),
        "splits": splits,
        "evaluation_splits": list(resolved.splits),
        "variants": {
            "ground": list(ds.ground_variants),
            "aerial": list(ds.aerial_variants),
        },
        "selected": {
            "ground": resolved.ground_variant,
            "aerial": resolved.aerial_variant,
        },
        "n_aerial": {v: len(ds.aerial(v)) for v in ds.aerial_variants},
        "area_m": ds.manifest.get("area_m"),
        "drive": ds.manifest.get("drive", True),
        "source": ds.manifest.get("source", {}).get("layout"),
    }


def format_info(info: dict) -> str:
    """``dataset_info`` as the lines ``cvgraph dataset info`` prints."""
    lines: list[str] = []
    add = lines.append
    add(f"{info['name']}: {info['path']}")
    if "imu_samples" in info:
        add(
            f"  {info['imu_samples']} IMU samples, {info['gps_fixes']} GPS fixes, "
            f"{info['duration_s']:.0f} s"
        )
        return "\n".join(lines)
    add("  poses: " + ", ".join(f"{k} {v}" for k, v in info["splits"].items()))
    if not info["drive"]:
        add(
            f"  no drive: geotagged pairs ({info['source'] or 'imported'}) for "
            "training and recall only; compare needs a drive"
        )
    add(f"  ground variants: {', '.join(info['variants']['ground'])}")
    for v, n in info["n_aerial"].items():
        add(f"  aerial {v}: {n} images")
    if info["area_m"]:
        add(f"  area: {info['area_m'][0]:.0f} m × {info['area_m'][1]:.0f} m")
    return "\n".join(lines)
