"""What a node of the localiser's graph is: a position (``point2``, the
odometry a displacement) or a pose (``pose2``, the odometry a displacement
with the heading known at both ends). The localiser asks its node type for
every factor and value that depends on the choice, so it holds no branches on
it."""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from cvgraph_pf import InformationSite, MixturePrior, Motion

from ..errors import CvgraphError
from .mixture import max_mixture_factor
from .noise import gaussian


@dataclass(frozen=True, eq=False)
class PoseMotion(Motion):
    """An odometry increment with the heading known at both ends (rad): what
    the ``pose2`` odometry mode needs for its ``BetweenFactorPose2``."""

    yaw_from: float = 0.0
    yaw_to: float = 0.0
    yaw_sigma: float = 0.02

    def __post_init__(self) -> None:
        super().__post_init__()
        if not np.isfinite([self.yaw_from, self.yaw_to, self.yaw_sigma]).all():
            raise CvgraphError("PoseMotion: non-finite heading")
        if self.yaw_sigma <= 0:
            raise CvgraphError("PoseMotion: yaw_sigma must be > 0")

    def relative(self) -> tuple[gtsam.Pose2, np.ndarray]:
        """The increment in the body frame at ``yaw_from`` and its 3×3 covariance."""
        c, s = np.cos(self.yaw_from), np.sin(self.yaw_from)
        rot = np.array([[c, s], [-s, c]])  # world → body
        d = rot @ self.delta
        dyaw = (self.yaw_to - self.yaw_from + np.pi) % (2 * np.pi) - np.pi
        cov = np.zeros((3, 3))
        cov[:2, :2] = rot @ self.cov @ rot.T
        cov[2, 2] = 2 * self.yaw_sigma**2
        return gtsam.Pose2(d[0], d[1], dyaw), cov


def world_covariance(theta: float, marginal: np.ndarray) -> np.ndarray:
    """The x-y covariance of a Pose2 marginal in the world frame: GTSAM gives
    it in the body frame of the pose, so rotate by the heading ``theta``."""
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.asarray(marginal)[:2, :2] @ rot.T


def _point2_position(values: gtsam.Values, key: int):
    return values.atPoint2(key), np.eye(2)


def _pose2_position(values: gtsam.Values, key: int):
    # Pose2's tangent moves the translation in the body frame: d t = R d(v).
    pose = values.atPose2(key)
    c, s = np.cos(pose.theta()), np.sin(pose.theta())
    return np.array([pose.x(), pose.y()]), np.array([[c, -s, 0.0], [s, c, 0.0]])


class Point2Nodes:
    """Nodes are positions; odometry is ``BetweenFactorPoint2``."""

    name = "point2"
    takes_information = True  # a node is its position: an exact linear site

    def start(self, key, mean: np.ndarray, cov: np.ndarray):
        """The start prior and the first node's value."""
        return gtsam.PriorFactorPoint2(key, mean, gaussian(cov)), mean

    def odometry(self, prev, key, motion: Motion, guess: np.ndarray, t: int, start):
        """The factors of one increment, the new node's value and heading."""
        factor = gtsam.BetweenFactorPoint2(
            prev, key, motion.delta, gaussian(motion.cov)
        )
        return [factor], guess, 0.0

    def position_prior(self, key, xy: np.ndarray, noise):
        return gtsam.PriorFactorPoint2(key, xy, noise)

    def anchor(self, key, value, marginal: np.ndarray):
        """A prior holding a node at its estimate with its marginal covariance."""
        return gtsam.PriorFactorPoint2(key, value, gaussian(marginal))

    def information_prior(self, key, site: InformationSite, at: np.ndarray):
        """``site`` as a linear factor (its information may be indefinite, which
        no noise model holds), linearised at ``at``."""
        # Its cost at at + δ as GTSAM's ½ f − gᵀδ + ½ δᵀ G δ.
        at = np.asarray(at, float)
        g = site.vector - site.info @ at
        f = at @ site.info @ at - 2.0 * site.vector @ at + site.constant
        factor = gtsam.HessianFactor(key, site.info, g, f)
        point = gtsam.Values()
        point.insert(key, at)
        return gtsam.LinearContainerFactor(factor, point)

    def mixture_prior(self, key, mix: MixturePrior):
        return max_mixture_factor(key, mix, _point2_position, 2)

    def value(self, xy: np.ndarray, yaw: float):
        return xy

    def reader(self, source):
        """How to read a node's estimate from a solver or a Values."""
        if isinstance(source, gtsam.Values):
            return source.atPoint2
        return source.calculateEstimatePoint2

    def mean_cov(self, value, marginal) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(value), np.asarray(marginal)


class Pose2Nodes:
    """Nodes are poses; odometry is ``BetweenFactorPose2`` from a
    ``PoseMotion``; the fixes constrain the translation only."""

    name = "pose2"
    takes_information = False

    def start(self, key, mean: np.ndarray, cov: np.ndarray):
        # The heading is unknown until the first PoseMotion gives it.
        cov3 = np.zeros((3, 3))
        cov3[:2, :2], cov3[2, 2] = cov, np.pi**2
        pose = gtsam.Pose2(mean[0], mean[1], 0.0)
        return gtsam.PriorFactorPose2(key, pose, gaussian(cov3)), pose

    def odometry(self, prev, key, motion: Motion, guess: np.ndarray, t: int, start):
        if not isinstance(motion, PoseMotion):
            raise CvgraphError("step: the pose2 odometry needs a PoseMotion")
        rel, cov3 = motion.relative()
        factors = [gtsam.BetweenFactorPose2(prev, key, rel, gaussian(cov3))]
        if t == 1:  # the heading at the start becomes known
            sig = np.array([1e3, 1e3, motion.yaw_sigma])
            start_pose = gtsam.Pose2(*start, motion.yaw_from)
            factors.append(
                gtsam.PriorFactorPose2(
                    prev, start_pose, gtsam.noiseModel.Diagonal.Sigmas(sig)
                )
            )
        return factors, gtsam.Pose2(*guess, motion.yaw_to), motion.yaw_to

    def position_prior(self, key, xy: np.ndarray, noise):
        return gtsam.PoseTranslationPrior2D(key, xy, noise)

    def anchor(self, key, value, marginal: np.ndarray):
        return gtsam.PriorFactorPose2(key, value, gaussian(marginal))

    def mixture_prior(self, key, mix: MixturePrior):
        return max_mixture_factor(key, mix, _pose2_position, 3)

    def value(self, xy: np.ndarray, yaw: float):
        return gtsam.Pose2(xy[0], xy[1], yaw)

    def reader(self, source):
        if isinstance(source, gtsam.Values):
            return source.atPose2
        return source.calculateEstimatePose2

    def mean_cov(self, value, marginal) -> tuple[np.ndarray, np.ndarray]:
        return np.array([value.x(), value.y()]), world_covariance(
            value.theta(), marginal
        )


NODE_TYPES = {n.name: n for n in (Point2Nodes, Pose2Nodes)}


def node_type(name: str):
    """The node type called ``name`` (``point2`` or ``pose2``)."""
    if name not in NODE_TYPES:
        raise CvgraphError(f"graph.odometry: '{name}' is not point2 or pose2")
    return NODE_TYPES[name]()
