"""Datasets: the on-disk format, its loader, the registry of names, synthcity."""

from .dataset import (
    AerialImages,
    Dataset,
    Drive,
    Imu,
    load_dataset,
    read_image,
)
from .manifest import FORMAT_VERSION
from .registry import data_root, parse_name, resolve

__all__ = [
    "FORMAT_VERSION",
    "AerialImages",
    "Dataset",
    "Drive",
    "Imu",
    "data_root",
    "load_dataset",
    "parse_name",
    "read_image",
    "resolve",
]
