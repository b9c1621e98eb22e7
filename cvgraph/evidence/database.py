"""Which aerial images a drive is localised against (``evidence.database``).

``split`` is the paper's protocol: a split's queries against that split's own
paired aerial images (the test drive against the test images, the complete
drive against every drive image). ``drive`` uses every image paired with the
drive for any split; ``drive+extra`` adds the training-only extra poses' images;
``all`` is every aerial image of the variant, paired with a pose or not (a map
of a whole region: aerial.csv may hold tiles no pose is paired with).
"""

from __future__ import annotations

import numpy as np

import cvgraph_pf as pf

from ..errors import CvgraphError

DATABASES = ("split", "drive", "drive+extra", "all")


def database_rows(ds, split: str, aerial_variant: str, database: str) -> np.ndarray:
    """Rows of ``ds.aerial(aerial_variant)`` that make up the database."""
    if database not in DATABASES:
        raise CvgraphError(
            f"evidence.database: '{database}' is not one of {', '.join(DATABASES)}"
        )
    aerial = ds.aerial(aerial_variant)
    if database == "all":
        return np.arange(len(aerial))
    seq = ds.split(split) if database == "split" else ds.drive
    ids = seq.aerial_id
    if database == "drive+extra" and ds.extra is not None:
        ids = np.concatenate([ids, ds.extra.aerial_id])
    return aerial.positions(ids)


def database_scope(split: str, database: str) -> str:
    """What decides a database's rows besides the dataset and variant: the
    split for ``split``; nothing for the others (every split shares them)."""
    return f"{database}:{split}" if database == "split" else database


def rows_of(array: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``array[rows]``, or ``array`` itself when ``rows`` is every row in
    order: the whole set is not copied, and a memory map stays one."""
    if np.array_equal(rows, np.arange(len(array))):
        return array
    return array[rows]


def split_map(ds, split: str, aerial_variant: str, desc, database: str) -> pf.AerialMap:
    """The aerial map (geotags and descriptors) a split is localised against."""
    rows = database_rows(ds, split, aerial_variant, database)
    xy = ds.aerial(aerial_variant).xy
    return pf.AerialMap(rows_of(xy, rows), rows_of(desc.aerial, rows))


def true_pairs(ds, split: str, aerial_variant: str, database: str) -> np.ndarray:
    """For each query of ``split``, the index of its paired image in the database."""
    rows = database_rows(ds, split, aerial_variant, database)
    where = {int(r): i for i, r in enumerate(rows)}
    paired = ds.aerial(aerial_variant).positions(ds.split(split).aerial_id)
    return np.array([where[int(r)] for r in paired], dtype=np.intp)
