"""A training step's batch: which aerial image is each ground image's
positive (neighbour positives), which pairs join it as street negatives or
mined negatives, and which items of the batch are not one another's
negatives."""

from __future__ import annotations

import numpy as np
import torch

from ..data.geo import turn_between
from ..errors import CvgraphError
from .pairs import Pairs

SAME_HEADING_DEG = 30.0  # positives' cameras face within this of the pair's own
POSITIVE_WEIGHTS = ("uniform", "linear")
STREET_NEGATIVE_RING_M = (10.0, 50.0)  # past the positives: starts at, is wide
MINED_NEGATIVE_MIN_M = 100.0  # a mined confusion lies at least this far off
MINED_PER_PAIR = 10  # confusions kept per pair, one drawn at a time


class NearbyAerial:
    """For each pair, the pairs whose aerial geotag lies within ``radius`` of
    its pose and whose camera faces within ``SAME_HEADING_DEG`` of its own
    (its own pair always among them): neighbour-aware positives, so that the
    network is taught places, not images. The heading matters because an
    oblique aerial camera (and the ground one) looks along the drive: a pose
    a metre away facing the other way sees another place."""

    def __init__(
        self, pairs: Pairs, radius: float, weight: str = "uniform", inner: float = 0.0
    ):
        """``inner > 0``: only the pairs from ``inner`` to ``radius`` away (a
        pair with none there gets its own), the street negatives' ring."""
        from scipy.spatial import cKDTree

        if radius < 0:
            raise CvgraphError(f"train.positive_radius: {radius} m is negative")
        if weight not in POSITIVE_WEIGHTS:
            raise CvgraphError(
                f"train.positive_weight: unknown '{weight}' (one of "
                f"{', '.join(POSITIVE_WEIGHTS)})"
            )
        if pairs.yaw is None:
            raise CvgraphError(
                "train.positive_radius: the training pairs carry no aerial headings"
            )
        n = len(pairs.xy)
        near = cKDTree(pairs.xy).query_ball_point(pairs.pose_xy, radius)
        owner = np.repeat(np.arange(n), [len(js) for js in near])
        flat = np.concatenate([np.asarray(js, dtype=np.int64) for js in near])
        d = np.linalg.norm(pairs.xy[flat] - pairs.pose_xy[owner], axis=1)
        turn = turn_between(pairs.yaw[flat], pairs.yaw[owner])
        keep = (turn <= np.deg2rad(SAME_HEADING_DEG)) & (d >= inner)
        owner, flat = owner[keep], flat[keep]
        # The own pair is always a positive; in a ring, only where it is empty.
        own = np.arange(n) if inner == 0 else np.setdiff1d(np.arange(n), owner)
        # Sorted by owner, then by pair, each once.
        key = np.unique(np.r_[owner, own] * n + np.r_[flat, own])
        owner, self.flat = key // n, key % n
        self.count = np.bincount(owner, minlength=n)
        self.start = np.concatenate([[0], np.cumsum(self.count)[:-1]])
        self.edges = None  # uniform: every neighbour alike
        if weight == "linear":
            d = np.linalg.norm(pairs.xy[self.flat] - pairs.pose_xy[owner], axis=1)
            # The own pair keeps a weight even when its geotag is off the pose.
            w = np.where(self.flat == owner, 1.0, np.clip(1 - d / radius, 0, 1))
            cum = np.cumsum(w)
            seg_end = cum[self.start + self.count - 1]
            seg_start = np.concatenate([[0.0], seg_end[:-1]])
            # Each pair's share of [0, 1), shifted by its owner's index, so
            # one sorted array serves every owner's draw.
            self.edges = owner + (cum - seg_start[owner]) / (seg_end - seg_start)[owner]

    def draw(self, idx: np.ndarray, gen: torch.Generator) -> np.ndarray:
        """One pair near each of ``idx``: uniformly among its neighbours, or
        with weight ``1 - d / radius`` for a neighbour ``d`` away (linear)."""
        u = torch.rand(len(idx), generator=gen, dtype=torch.float64).numpy()
        if self.edges is None:
            pick = (u * self.count[idx]).astype(np.int64)
        else:
            pick = np.searchsorted(self.edges, idx + u, side="right") - self.start[idx]
        pick = np.clip(pick, 0, self.count[idx] - 1)
        return self.flat[self.start[idx] + pick]


class BatchDraw:
    """A step's ground and aerial indices and its same-place mask: the
    neighbour positives (``positive_radius``, ``positive_weight``), the
    street negatives (``street_negatives``) and the mined negatives
    (``mined_negatives``, once ``mine`` has been given descriptors) of a
    ``TrainConfig``."""

    def __init__(self, pairs: Pairs, cfg):
        if cfg.positive_weight != "uniform" and not cfg.positive_radius:
            raise CvgraphError(
                f"train.positive_weight: '{cfg.positive_weight}' weighs neighbour "
                "positives, which train.positive_radius = 0 turns off"
            )
        if not 0 <= cfg.street_negatives <= 0.5:
            raise CvgraphError(
                f"train.street_negatives: {cfg.street_negatives} is not in [0, 0.5]"
            )
        mined = cfg.mined_negatives
        if not 0 <= mined <= 0.5 or cfg.street_negatives + mined > 0.5:
            raise CvgraphError(
                f"train.mined_negatives: {mined} is not in [0, 0.5] or, with "
                f"train.street_negatives ({cfg.street_negatives}), sums past 0.5"
            )
        self.negative_radius = cfg.negative_radius
        self.xy = torch.from_numpy(pairs.xy).float()
        self.pose_xy = torch.from_numpy(pairs.pose_xy).float()
        self.near = self.street = None
        if cfg.positive_radius:
            self.near = NearbyAerial(pairs, cfg.positive_radius, cfg.positive_weight)
        self.reach = max(cfg.positive_radius, cfg.negative_radius)
        self.n_street = round(cfg.street_negatives * cfg.batch_size)
        if self.n_street:
            # Past the positives along the same street (a ring around the
            # pose): the network is taught where one place ends.
            lo = self.reach + STREET_NEGATIVE_RING_M[0]
            self.street = NearbyAerial(pairs, lo + STREET_NEGATIVE_RING_M[1], inner=lo)
        self.n_mined = round(mined * cfg.batch_size)
        self.confusers = None  # (n, MINED_PER_PAIR) pair indices, from mine()

    def mine(self, ground: np.ndarray, aerial: np.ndarray, chunk: int = 1024) -> None:
        """For each pair, the ``MINED_PER_PAIR`` aerial images nearest its
        ground descriptor among those geotagged at least
        ``MINED_NEGATIVE_MIN_M`` from its pose: the network's far-off
        confusions as it is now (descriptors L2-normalised, row = pair)."""
        n = len(ground)
        m = min(MINED_PER_PAIR, n)
        out = np.empty((n, m), np.int64)
        pose, geotag = self.pose_xy.numpy(), self.xy.numpy()
        for s in range(0, n, chunk):
            rows = slice(s, min(n, s + chunk))
            sim = ground[rows] @ aerial.T
            d = np.linalg.norm(pose[rows, None] - geotag[None], axis=2)
            sim[d < MINED_NEGATIVE_MIN_M] = -np.inf
            top = np.argpartition(-sim, m - 1, axis=1)[:, :m]
            # A pose with fewer than m far images: its own pair (masked).
            far = np.take_along_axis(sim, top, 1) > -np.inf
            out[rows] = np.where(far, top, np.arange(rows.start, rows.stop)[:, None])
        self.confusers = out

    def __call__(self, idx: np.ndarray, gen: torch.Generator):
        aidx = idx if self.near is None else self.near.draw(idx, gen)
        if self.street is None and not self.n_mined:
            same = torch.cdist(self.xy[aidx], self.xy[aidx]) < self.negative_radius
            return idx, aidx, same
        # The last n_street items: street negatives of the first ones, and
        # the n_mined before them their mined confusions, each with its own
        # aerial image; whatever lies within a positive's reach of a pose is
        # not its negative.
        idx, aidx, n = idx.copy(), aidx.copy(), self.n_street
        if n:
            idx[-n:] = aidx[-n:] = self.street.draw(idx[:n], gen)
        if self.confusers is not None:  # mined since the second epoch
            k = self.n_mined
            u = torch.rand(k, generator=gen, dtype=torch.float64).numpy()
            col = (u * self.confusers.shape[1]).astype(np.int64)
            tail = slice(len(idx) - n - k, len(idx) - n)
            idx[tail] = aidx[tail] = self.confusers[idx[:k], col]
        same = torch.cdist(self.pose_xy[idx], self.xy[aidx]) < self.reach
        return idx, aidx, same
