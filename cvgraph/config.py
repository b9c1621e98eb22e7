"""Configuration: YAML presets merged strictly into dataclasses.

Unknown keys and wrongly typed values are errors that name the file and key;
``--set a.b=value`` overrides are parsed as YAML scalars. The defaults here are
the paper's (``configs/paper.yaml`` spells them out).
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

import cvgraph_pf as pf

from .errors import CvgraphError
from .io import one_line, read_yaml


@dataclass
class FilterConfig:
    """Particle filter settings shared by PPF and CAPF."""

    n_particles: int = 200
    resampler: str = "sus"
    resample_below_ess: float | None = None  # None: resample every step


@dataclass
class StartConfig:
    """How every method is started."""

    mode: str = "known"  # known | unknown | global
    sigma: float = 4.0  # m, known start
    unknown_k: int = 20
    unknown_sigma: float = 9.0  # m, around the first query's fix (and global)
    # global: start hypotheses from the clusters of the first `window` queries,
    # scored by the evidence until the best leads every hypothesis farther
    # than `separation` m by `margin` nats over ≥ `min_steps` steps.
    window: int = 100
    margin: float = 20.0
    min_steps: int = 10
    separation: float = 50.0


@dataclass
class OdometryConfig:
    """The paper's noisy-velocity odometry."""

    sigma: float = 1.0  # m per step, each axis


@dataclass
class PPFConfig:
    """Prediction-based particle filter."""

    k: int = 20
    sigma_o: list[float] = field(default_factory=lambda: [3.0, 3.0])
    sigma_o_is: str = "variance"  # variance | std: how to read sigma_o
    bandwidth: float = pf.DEFAULT_BANDWIDTH  # m, mean-shift window (not in the paper)
    min_support: int = 1
    gate: float | None = None


@dataclass
class CAPFConfig:
    """Compare-all particle filter."""

    max_reach: float | None = None  # m; None: every particle has a nearest image


@dataclass
class DatasetConfig:
    """Which variant of a dataset to use (the paper's reference by default)."""

    altitude: float = 50.0  # m, aerial camera altitude
    pitch: float = -50.0  # deg, aerial camera pitch: -50 look-ahead, -90 top-down
    fov: int = 120  # deg, ground camera field of view; 360 is a panorama


@dataclass
class SynthCityConfig:
    """The built-in synthetic city (docs/dataset-format.md, cvgraph/data/synthcity)."""

    seed: int = 0
    # varied: districts on a warped street network, continuous materials;
    # grid: a regular grid, twelve materials (the hard, repetitive regime)
    style: str = "varied"
    size_m: float = 1100.0  # the city is size_m × size_m (≈ 1555 m diagonal)
    drive_poses: int = 2546  # the paper's complete trajectory ...
    test_poses: int = 867  # ... of which one continuous stretch is the test drive
    split: str = "paper"  # paper: unseen streets | interleaved: 2 train : 1 test
    interleave_block: int = 50  # poses per block in the interleaved split
    extra_poses: int = 16000  # training-only poses ≥ extra_min_distance from test
    extra_min_distance: float = 50.0  # m
    pairing_sigma: float = pf.PAPER_PAIRING_SIGMA  # m per axis: |noise| 4.58 ± 2.39 m
    roof_matches_facade: float = 0.8  # probability a roof shares its facade's material
    rim_plots: bool = False  # the land beyond the outer streets cut into plots
    # Each capture's own exposure (gain 1 ± this) and white balance (± a third):
    # ground and aerial images come from different cameras at different hours.
    capture_exposure: float = 0.0
    camera_height: float = 2.0  # m, ground camera
    ground_height_px: int = 32
    ground_width_px: int = 64  # pinhole views; panoramas are 4× as wide
    aerial_px: int = 64
    aerial_fov: float = 90.0  # deg, aerial camera (AirSim's default)
    image_rate: float = 5.0  # Hz, ground images
    imu_rate: float = 100.0  # Hz


@dataclass
class TrainConfig:
    """Training CVM-Net-I (``cvgraph train``)."""

    preset: str = "cpu"  # cpu | paper | tiny
    epochs: int = 12
    # Per call: run out before the last epoch, the command fails (and resumes)
    time_budget_s: float | None = 3600.0
    batch_size: int = 32
    lr: float = 1e-3  # peak of the one-cycle schedule
    weight_decay: float = 1e-4
    alpha: float = 10.0  # soft-margin triplet weight
    negative_radius: float = 10.0  # m: closer pairs are the same place, not negatives
    positive_radius: float = 0.0  # m: > 0, positives are aerial images this near
    positive_weight: str = "uniform"  # uniform | linear (∝ 1 - distance / radius)
    hard_fraction: float | None = None  # keep only the hardest share of the terms
    street_negatives: float = 0.0  # share of a batch: pairs 10-60 m past the positives
    mined_negatives: float = 0.0  # share: each epoch's far-off (>100 m) confusions
    kmeans_init: bool = True  # NetVLAD centroids from k-means on backbone features
    augment: bool = True
    photometric_jitter: float = 0.0  # per-image gain/offset change (see train)
    other_cities: int = 0  # more synthcity cities (own seeds), every pose trained on
    other_city_extra_poses: int = 1454  # with its 2546-pose drive: 4000 pairs
    val_poses: int = 300  # training-only poses held out for validation recall
    threads: int = 2
    seed: int = 0
    shipped: bool = True  # a network cvgraph ships for this data and recipe, if any


@dataclass
class EvidenceConfig:
    """Retrieval shared by every estimator."""

    index: str = "flat-l2"  # flat-ip (exact); hnsw | ivf | ivf-sq8 | hnsw-sq8 (approx.)
    # What a split is localised against: split (its own aerial images, the
    # paper's protocol) | drive (all drive images) | drive+extra | all (a map)
    database: str = "split"
    k_max: int = 50  # top-k searched once per query for the whole drive


@dataclass
class GraphConfig:
    """The factor-graph backend (cvgraph.graph)."""

    kernel: str = "gm"  # gm | cauchy | dcs | huber | none
    kernel_width: float | None = None  # whitened units; None: the kernel's default
    min_support: int = 3
    floor_sigma: float = 3.0  # m
    spread_weight: float = 4.0
    correlation_steps: float = 15.0
    pairing_sigma: float = pf.PAPER_PAIRING_SIGMA  # m, the floor of a fix's spread
    clusters: int = 1
    # The multi-hypothesis model (mh): clusters per step, the probability that
    # none is right, spread over null_area m² (None: the aerial map's box).
    hypotheses: int = 3
    null_weight: float = 0.2
    null_area: float | None = None
    choose_by: str = "gaussian"  # by the plain Gaussian, or "kernel" (MixturePrior)
    # mh hypotheses' own inflation and later ones' gate (None: correlation_steps,
    # none), a g² to the prediction by the one-step covariance (MixtureFix; README)
    hypothesis_correlation_steps: float | None = 7.35
    hypothesis_gate: float | None = None
    # capf in a graph: a beside-running filter's per-step site (filter, with
    # capf_particles, None: filter.n_particles) or the grid site (README)
    capf_site: str = "filter"
    capf_particles: int | None = 1000
    lag_s: float = 20.0  # fixed-lag window
    # iSAM2: start afresh from the newest node's marginal every so many steps
    # (GTSAM's update grows with the nodes held, see README); auto: hold the
    # first 5000 steps whole, then every 1000; None: never
    window_steps: int | str | None = "auto"
    gnc: bool = False  # the smoother with GNC (truncated least squares)


@dataclass
class ImuConfig:
    """The IMU graph's sensor noise (``imu:`` methods). The defaults are
    synthcity's IMU (per-sample white noise 0.05 m/s² and 0.004 rad/s at
    100 Hz, constant biases of σ 0.05 m/s² and 0.002 rad/s); set your sensor's."""

    acc_sigma: float = 0.005  # m/s²/√Hz: 0.05 per sample × √(1/100 s)
    gyro_sigma: float = 4e-4  # rad/s/√Hz
    integration_sigma: float = 1e-4
    acc_bias_sigma: float = 1e-5  # random walk per sample (the biases are constant)
    gyro_bias_sigma: float = 1e-6
    gravity: float = 9.81
    acc_bias_prior: float = 0.1  # m/s², twice the generator's σ
    gyro_bias_prior: float = 0.004  # rad/s
    # A ground vehicle's motion (None: not used): the start's roll and pitch
    # level to this σ (rad; synthcity is flat, set your roads' grade), and the
    # non-holonomic constraint, no sideways or vertical slip, to this σ per
    # image step (m; see cvgraph.graph.vehicle.nhc_factor).
    level_sigma: float | None = 0.02
    nhc_sigma: float | None = 0.1
    plane_sigma: float | None = None  # every key's height the start's, to this σ (m)
    # Re-anchor after this many agreeing fixes beyond the gate (None: never).
    reanchor_steps: int | None = 25
    # A chain that agreed with reanchor_steps fixes re-anchors no further than
    # this (m; None: any), lest wrong fixes along another street carry it off:
    # set it below your city's smallest block (synthcity's ≥ 55 m; imu_graph).
    reanchor_max_m: float | None = 50.0
    kernel_by: str = "fix"  # a fix judged by its covariance, or "innovation"
    # Restart iSAM2 every this many keys from the newest key's joint marginal
    # (None: hold the whole drive, its step cost growing; imu.ImuLocalizer).
    window_steps: int | None = 50
    # imu:mh's own inflation and gate (None: graph's; README "raw-IMU graph")
    hypothesis_correlation_steps: float | None = 15.0
    hypothesis_gate: float | None = 6.0
    # imu:mh's hypotheses assigned again over this many keys (None: committed)
    redecide_steps: int | None = None
    optimizer: str = "gauss-newton"  # iSAM2's step, or "dogleg" (imu.ImuLocalizer)


# what `cvgraph compare` runs unless told otherwise
COMPARED = ("dr", "ppf", "capf", "fg-isam2", "fg-fixed-lag", "fg-smoother")


@dataclass
class CompareConfig:
    """``cvgraph compare``."""

    methods: list[str] = field(default_factory=lambda: list(COMPARED))
    # Extra estimators: name -> "module:callable" taking (cfg, aerial_map, rng).
    custom: dict[str, str] = field(default_factory=dict)
    # Step a particle filter's runs together (same numbers, run for run; the
    # ms/step of each run is then its share of the batch's step).
    batch_runs: bool = True


@dataclass
class RecordConfig:
    """``cvgraph record airsim``: where the simulator is, the cameras, and how
    velocity and IMU are made from the route (ComputerVision mode has no IMU)."""

    host: str = "127.0.0.1"
    port: int = 41451
    timeout_s: float = 60.0  # per call
    vehicle: str = "cvgraph"  # the ComputerVision vehicle of settings.json
    ground_camera: str = "ground"
    aerial_camera: str = "aerial"
    ground_height: float = 1.0  # m above PlayerStart, ground camera
    fov: int = 120  # deg, ground camera
    ground_width: int = 256  # px, written to settings.json
    ground_height_px: int = 128
    altitude: float = 50.0  # m above PlayerStart, aerial camera
    pitch: float = -50.0  # deg
    aerial_fov: float = 90.0  # deg
    aerial_px: int = 256
    test_share: float = 1 / 3  # without a split column: the last third is test
    pairing_sigma: float = 0.0  # m per axis, aerial geotag noise (off: AirSim is exact)
    imu_rate: float = 100.0  # Hz, synthesised from the route
    imu_noise: bool = True  # synthcity's consumer-grade noise and bias
    seed: int = 0  # pairing and IMU noise


@dataclass
class ImporterConfig:
    """``cvgraph dataset import``: image sizes (null keeps the source's; a
    null height keeps the aspect) and the choices a layout leaves open."""

    ground_width: int | None = 256
    ground_height_px: int | None = None
    aerial_px: int | None = 128
    drive: str | None = None  # kitti-crossview: which drive (needed if several)
    camera_height: float = 1.65  # m, KITTI's colour cameras
    test_share: float = 1 / 3  # a drive with no test frames: the last third is test
    cities: list[str] = field(default_factory=list)  # vigor: [] = every city


@dataclass
class Config:
    """The whole resolved configuration."""

    seed: int = 0
    runs: int = 5
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    synthcity: SynthCityConfig = field(default_factory=SynthCityConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    evidence: EvidenceConfig = field(default_factory=EvidenceConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    compare: CompareConfig = field(default_factory=CompareConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    start: StartConfig = field(default_factory=StartConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    ppf: PPFConfig = field(default_factory=PPFConfig)
    capf: CAPFConfig = field(default_factory=CAPFConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    importer: ImporterConfig = field(default_factory=ImporterConfig)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (for YAML/JSON)."""
        return dataclasses.asdict(self)


_CHOICES = {
    "filter.resampler": ("sus", "systematic", "stratified", "residual", "multinomial"),
    "start.mode": ("known", "unknown", "global"),
    "ppf.sigma_o_is": ("variance", "std"),
    "synthcity.split": ("paper", "interleaved"),
    "synthcity.style": ("varied", "grid"),
    "train.preset": ("cpu", "paper", "tiny"),
    "evidence.index": ("flat-l2", "flat-ip", "hnsw", "ivf", "ivf-sq8", "hnsw-sq8"),
    "evidence.database": ("split", "drive", "drive+extra", "all"),
    "graph.kernel": ("gm", "cauchy", "dcs", "huber", "none"),
    "graph.choose_by": ("gaussian", "kernel"),
    "graph.capf_site": ("filter", "grid"),
}


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _coerce(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], where)
    if origin is dict:
        if not isinstance(value, dict):
            raise CvgraphError(f"{where}: expected a mapping, got {value!r}")
        return {str(k): _coerce(v, args[1], f"{where}.{k}") for k, v in value.items()}
    if origin is list:
        if not isinstance(value, list):
            raise CvgraphError(f"{where}: expected a list, got {value!r}")
        return [_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value)]
    if hint is bool:
        if not isinstance(value, bool):
            raise CvgraphError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise CvgraphError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
            # YAML 1.1 reads 1e-4 (no dot) as a string; take it as the number.
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CvgraphError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise CvgraphError(f"{where}: expected a string, got {value!r}")
        return value
    raise CvgraphError(f"{where}: unsupported config type {hint}")  # pragma: no cover


def _merge(obj: Any, data: Any, where: str, source: str) -> None:
    if not isinstance(data, dict):
        raise CvgraphError(f"{source}: '{where or 'top level'}' must be a mapping")
    hints = typing.get_type_hints(type(obj))
    names = {f.name for f in dataclasses.fields(obj)}
    for key, value in data.items():
        path = f"{where}.{key}" if where else str(key)
        if key not in names:
            known = ", ".join(sorted(names))
            raise CvgraphError(f"{source}: unknown key '{path}' (known here: {known})")
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            _merge(current, value, path, source)
            continue
        coerced = _coerce(value, hints[key], f"{source}: {path}")
        if path in _CHOICES and coerced not in _CHOICES[path]:
            options = ", ".join(_CHOICES[path])
            msg = f"{source}: {path} must be one of {options}, got {value!r}"
            raise CvgraphError(msg)
        setattr(obj, key, coerced)


def parse_override(text: str) -> dict[str, Any]:
    """``a.b=value`` as the nested dict ``{"a": {"b": value}}``."""
    if "=" not in text:
        raise CvgraphError(f"--set {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    if not key or any(not part for part in key.split(".")):
        raise CvgraphError(f"--set {text!r}: empty key")
    if not all(part.isidentifier() for part in key.split(".")):
        raise CvgraphError(f"--set {text!r}: a key is dotted names, e.g. ppf.k")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise CvgraphError(
            f"--set {text!r}: cannot parse value ({one_line(exc)})"
        ) from None
    for part in reversed(key.split(".")):
        value = {part: value}
    return value


def load_config(path: str | Path | None = None, overrides: list[str] = ()) -> Config:
    """Defaults, then the YAML file ``path``, then each ``key=value`` override."""
    cfg = Config()
    if path is not None:
        p = Path(path)
        data = read_yaml(p, "config")
        _merge(cfg, data or {}, "", f"config {p}")
    for text in overrides:
        shown = text if text.isprintable() else repr(text)
        _merge(cfg, parse_override(text), "", f"--set {shown}")
    return cfg
