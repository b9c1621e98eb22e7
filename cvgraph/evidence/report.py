"""What a split's evidence is worth, on the database that localises it:
retrieval recall (the paper's measure) and fix accuracy (what PPF and the graph
actually receive), for ``cvgraph recall``, ``cvgraph compare`` and the sweeps."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

from ..data.registry import data_root
from .accuracy import FixAccuracy, FixErrors, fix_errors, summarise
from .database import database_scope, split_map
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
    cache = index_cache(ds, split, aerial_variant, desc, evidence_cfg)
    ev = DriveEvidence(
        amap, queries, evidence_cfg.k_max, evidence_cfg.index, index_cache=cache
    )
    return SplitInputs(seq, amap, ev)


def index_cache(ds, split: str, aerial_variant: str, desc, evidence_cfg):
    """Where an approximate index of this database is kept under the data
    root, keyed by the dataset, the descriptors' model, the database and the
    kind; None for the exact indexes (built in no time)."""
    if evidence_cfg.index in ("flat-l2", "flat-ip"):
        return None
    scope = database_scope(split, evidence_cfg.database)
    blob = [str(ds.root), aerial_variant, scope, desc.model, evidence_cfg.index]
    key = hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]
    return data_root() / "indexes" / f"{evidence_cfg.index}-{key}.faiss"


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


def recall_reports(ds, resolved, desc, cfg) -> dict[str, EvidenceReport]:
    """``cvgraph recall``: every evaluation split's report; the test split's
    recall also for its queries more than 50 m from any training pose."""
    train_xy = ds.split("train").xy
    if ds.extra is not None:
        train_xy = np.vstack([train_xy, ds.extra.xy])
    reports = {}
    for s in resolved.splits:
        inputs = split_inputs(ds, s, resolved.aerial_variant, desc, cfg.evidence)
        far = train_xy if s == "test" else None
        reports[s] = evidence_report(
            ds, s, resolved.aerial_variant, desc, inputs, cfg, far_from=far
        )
    return reports


def recall_json(reports: dict[str, EvidenceReport], ds, desc) -> dict:
    """The ``--json`` answer: the test split's figures at the top level (the
    first split's without one), every split's under ``splits``."""
    splits = {s: {**r.recall, **r.accuracy.as_dict()} for s, r in reports.items()}
    head = splits.get("test") or next(iter(splits.values()))
    return {
        **head,
        "dataset": str(ds.root),
        "descriptors": desc.model,
        "splits": splits,
    }


def format_recall(splits: dict[str, dict]) -> str:
    """The lines ``cvgraph recall`` prints for each split."""
    lines = []
    for s, r in splits.items():
        line = (
            f"{s:9s} recall@top-1% {r['recall_top1pct']:.3f}  "
            f"@top-10% {r['recall_top10pct']:.3f}  ({r['n_queries']} queries, "
            f"{r['n_aerial']} aerial images: database {r['database']})"
        )
        far = r.get("beyond_50m")
        if far and far["n_queries"]:
            line += (
                f"\n          >50 m from training: {far['recall_top1pct']:.3f} / "
                f"{far['recall_top10pct']:.3f} ({far['n_queries']} queries)"
            )
        lines.append(line)
        lines.append(
            f"          fix within 10 / 25 / 50 m: {r['fix_within_10m']:.3f} / "
            f"{r['fix_within_25m']:.3f} / {r['fix_within_50m']:.3f}  "
            f"top-1 within 25 m: {r['top1_within_25m']:.3f}  median fix error "
            f"{r['median_fix_error']:.1f} m  runs > 25 m off: mean "
            f"{r['mean_bad_run']:.1f}, longest {r['longest_bad_run']} steps"
        )
    return "\n".join(lines)
