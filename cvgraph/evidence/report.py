"""What a split's evidence is worth, on the database that localises it:
retrieval recall (the paper's measure) and fix accuracy (what PPF and the graph
actually receive), for ``cvgraph recall``, ``cvgraph compare`` and the sweeps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .accuracy import FixAccuracy, FixErrors, fix_errors, summarise
from .database import split_map
from .recall import split_recall
from .steps import DriveEvidence


@dataclass(frozen=True, eq=False)
class SplitInputs:
    """A split's poses, the aerial map it is localised against, its evidence."""

    seq: object
    aerial_map: object
    evidence: DriveEvidence


def split_inputs(
    ds, split: str, aerial_variant: str, desc, evidence_cfg
) -> SplitInputs:
    """The split's queries searched once against its database
    (``evidence_cfg.database``: split, drive or drive+extra)."""
    seq = ds.split(split)
    amap = split_map(ds, split, aerial_variant, desc, evidence_cfg.database)
    queries = desc.ground[np.isin(ds.drive.ids, seq.ids)]
    ev = DriveEvidence(amap, queries, evidence_cfg.k_max, evidence_cfg.index)
    return SplitInputs(seq, amap, ev)


@dataclass(frozen=True, eq=False)
class EvidenceReport:
    """Recall (with its curve) and fix accuracy of one split."""

    split: str
    database: str
    recall: dict
    accuracy: FixAccuracy
    errors: FixErrors

    def summary(self) -> dict:
        """Plain numbers: database, n_aerial, recall@1 %/10 %, fix accuracy."""
        return {
            "database": self.database,
            "n_aerial": self.recall["n_aerial"],
            "recall_top1pct": self.recall["recall_top1pct"],
            "recall_top10pct": self.recall["recall_top10pct"],
            **self.accuracy.as_dict(),
        }


def evidence_report(
    ds, split: str, aerial_variant: str, desc, inputs: SplitInputs, cfg, far_from=None
) -> EvidenceReport:
    """Recall and fix accuracy of ``split`` (fixes as PPF makes them: top
    ``cfg.ppf.k``, mean-shift bandwidth ``cfg.ppf.bandwidth``)."""
    database = cfg.evidence.database
    rec = split_recall(ds, split, aerial_variant, desc, database, far_from=far_from)
    errors = fix_errors(inputs.evidence, inputs.seq.xy, cfg.ppf.k, cfg.ppf.bandwidth)
    return EvidenceReport(split, database, rec, summarise(errors), errors)
