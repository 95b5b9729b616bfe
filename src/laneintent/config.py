"""Frozen, validated configuration dataclasses, one per ``params.yaml`` section.

Library code receives these objects; only ``stages/`` reads ``params.yaml``. Validation happens
when a section is parsed (:func:`parse_section`): an unknown key, a wrong type or an
out-of-range value is a :class:`~laneintent.errors.ConfigError` naming the dotted key and what
is allowed. Ranges live in field metadata: ``min``/``max`` (inclusive), ``gt``/``lt``
(exclusive).
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

from laneintent.errors import ConfigError

T = TypeVar("T")

_EXPONENT_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _range(**bounds: float) -> dict[str, float]:
    return dict(bounds)


PERFORMANCE_ONLY = "performance_only"
"""Field metadata flag: the key changes how fast a stage runs (processes, threads, paging,
file layout), never a result; DVC stages do not list it, so changing it reruns nothing."""


def _performance(**bounds: float) -> dict[str, object]:
    return {**bounds, PERFORMANCE_ONLY: True}


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (tuple, list):
        return f"a list of {_describe(get_args(tp)[0])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp))
    if tp is type(None):
        return "null"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, key: str) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for option in get_args(tp):
            try:
                return _convert(value, option, key)
            except ConfigError:
                continue
        raise ConfigError(f"params: {key} = {value!r}: expected {_describe(tp)}")
    if tp is type(None):
        if value is None:
            return None
        raise ConfigError(f"params: {key} = {value!r}: expected null")
    if origin is Literal:
        if value in get_args(tp) and type(value) is type(
            next(a for a in get_args(tp) if a == value)
        ):
            return value
        raise ConfigError(f"params: {key} = {value!r}: expected {_describe(tp)}")
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"params: {key} = {value!r}: expected {_describe(tp)}")
        item_type = get_args(tp)[0]
        return tuple(_convert(v, item_type, f"{key}[{i}]") for i, v in enumerate(value))
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"params: {key} = {value!r}: expected a mapping")
        return parse_section(tp, value, key)
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        # YAML 1.1 reads an exponent without a dot ("1e-3") as a string: accept it as a number.
        if isinstance(value, str) and _EXPONENT_FLOAT.fullmatch(value.strip()):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    else:  # pragma: no cover - a config class uses a type this parser does not know
        raise TypeError(f"unsupported config type {tp!r} for {key}")
    raise ConfigError(f"params: {key} = {value!r}: expected {_describe(tp)}")


def _check_range(value: Any, meta: typing.Mapping[str, Any], key: str) -> None:
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            continue
        if "min" in meta and v < meta["min"]:
            raise ConfigError(f"params: {key} = {value!r}: must be >= {meta['min']}")
        if "max" in meta and v > meta["max"]:
            raise ConfigError(f"params: {key} = {value!r}: must be <= {meta['max']}")
        if "gt" in meta and v <= meta["gt"]:
            raise ConfigError(f"params: {key} = {value!r}: must be > {meta['gt']}")
        if "lt" in meta and v >= meta["lt"]:
            raise ConfigError(f"params: {key} = {value!r}: must be < {meta['lt']}")


def parse_section(cls: type[T], mapping: typing.Mapping[str, Any] | None, section: str) -> T:
    """Build the frozen dataclass ``cls`` from ``mapping`` (a ``params.yaml`` section).

    Missing keys take the dataclass default; a key without default is required.
    """
    mapping = dict(mapping or {})
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ConfigError(
            f"params: {section}.{unknown[0]}: unknown key (allowed: {', '.join(fields)})"
        )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        key = f"{section}.{name}"
        if name not in mapping:
            no_default = f.default is dataclasses.MISSING
            no_factory = f.default_factory is dataclasses.MISSING
            if no_default and no_factory:
                raise ConfigError(f"params: {key}: required key is missing")
            continue
        value = _convert(mapping[name], hints[name], key)
        _check_range(value, f.metadata, key)
        values[name] = value
    return cls(**values)


# ---------------------------------------------------------------------------------------------
# base


@dataclass(frozen=True)
class BaseConfig:
    """Shared settings. ``seed`` fans out to every random choice of every stage."""

    seed: int = field(default=0, metadata=_range(min=0))
    sites: tuple[Literal["us101", "i80"], ...] = ("us101", "i80")

    def __post_init__(self) -> None:
        if not self.sites:
            raise ConfigError("params: base.sites = []: name at least one site (us101, i80)")
        repeated = sorted({site for site in self.sites if self.sites.count(site) > 1})
        if repeated:
            raise ConfigError(f"params: base.sites = {list(self.sites)}: "
                              f"{', '.join(repeated)} listed twice")


# ---------------------------------------------------------------------------------------------
# download


@dataclass(frozen=True)
class SimConfig:
    """SUMO simulation of both sites (``download.source = sim``;
    :mod:`laneintent.data.sources.sim`).

    Three recordings per site with rising demand (mild, moderate, heavy), as NGSIM's three
    15-minute periods: ``demand_veh_per_h`` is the mainline inflow of each, and
    ``bottleneck_speed_m_s`` the speed held on the road just downstream of the section (a
    variable speed sign 50 m after it; a value at or above the 29 m/s limit means none), so that
    queues spill back into the section as in NGSIM's congested periods. The defaults equal
    ``params.yaml``, whose comments name the real targets each value was fitted to: congestion,
    lateral dynamics of lane changes and tracking noise to the real US-101 sample
    (``metrics/fidelity.json``), lane-change rates to NGSIM (REFERENCE.md: about 0.15-0.2 per
    vehicle, left changes dominating on I-80, relatively more right changes on US-101).

    Traffic: ``us101_ramp_share`` / ``i80_ramp_share`` = on-ramp inflow as a share of the
    mainline inflow; ``us101_exit_share`` = share of the traffic that leaves by the US-101
    off-ramp; ``ramp_spread_share`` / ``main_spread_share`` = share of the ramp / through
    traffic bound for a random lane at the road's end (destinations further on), the rest has
    no lane goal. ``truck_share``, ``motorcycle_share``: NGSIM classes 3 and 1; the rest are
    automobiles.

    Lane changing (SUMO's SL2015 sublane model, vType attributes): ``lateral_resolution_m``
    (``--lateral-resolution``), ``lc_sigma`` (``lcSigma``: lateral wander of lane keepers),
    ``lc_speed_gain``, ``lc_keep_right``, ``lc_strategic``, ``lc_cooperative``,
    ``lc_sublane``, ``lc_assertive``, ``lc_impatience``, ``lc_lane_discipline``,
    ``lc_accel_lat_m_s2`` (``lcAccelLat``) and ``max_speed_lat_m_s`` (``maxSpeedLat``; with
    the lateral acceleration bound it makes a change an S-shaped move, nearly straight until
    2-3 s before the crossing as on real roads).
    ``action_step_s``: drivers' decision interval (``--default.action-step-length``).

    Road and runs: ``upstream_m`` / ``downstream_m`` of road before / after the recorded
    section; ``parallel_runs``: SUMO processes at once (at most the CPU count).

    Tracking noise (``tracking_noise``), added to the positions before lane ids are read off
    (:func:`laneintent.data.sources.sim.tracking_noise`): ``noise_lateral_m`` /
    ``noise_longitudinal_m`` = standard deviation of a smooth Gaussian process with correlation
    time ``noise_correlation_s``; ``noise_jitter_m`` = standard deviation of white frame-to-frame
    jitter on top (both axes); ``noise_amplitude_spread`` = log-normal spread of each track's
    noise amplitude (some vehicles are tracked worse than others); ``noise_moves_lanes``: read
    lane ids off the noisy position (tracker drift near a border becomes a lane change) instead
    of the true one.
    """

    duration_s: float = field(default=200.0, metadata=_range(gt=0, max=3600))
    warmup_s: float = field(default=60.0, metadata=_range(min=0, max=3600))
    demand_veh_per_h: tuple[float, ...] = field(
        default=(6000.0, 7000.0, 8000.0), metadata=_range(gt=0, max=20000)
    )
    bottleneck_speed_m_s: tuple[float, ...] = field(
        default=(8.0, 6.0, 4.5), metadata=_range(gt=0, max=50)
    )
    us101_ramp_share: float = field(default=0.04, metadata=_range(min=0, max=1))
    us101_exit_share: float = field(default=0.04, metadata=_range(min=0, max=1))
    i80_ramp_share: float = field(default=0.08, metadata=_range(min=0, max=1))
    ramp_spread_share: float = field(default=0.3, metadata=_range(min=0, max=1))
    main_spread_share: float = field(default=0.04, metadata=_range(min=0, max=1))
    truck_share: float = field(default=0.03, metadata=_range(min=0, max=1))
    motorcycle_share: float = field(default=0.01, metadata=_range(min=0, max=1))
    lateral_resolution_m: float = field(default=0.4, metadata=_range(gt=0, max=3.7))
    lc_sigma: float = field(default=0.65, metadata=_range(min=0, max=1))
    lc_speed_gain: float = field(default=0.01, metadata=_range(min=0))
    lc_keep_right: float = field(default=0.5, metadata=_range(min=0))
    lc_strategic: float = field(default=4.0, metadata=_range(min=0))
    lc_cooperative: float = field(default=1.0, metadata=_range(min=0, max=1))
    lc_sublane: float = field(default=1.0, metadata=_range(min=0))
    lc_assertive: float = field(default=2.0, metadata=_range(gt=0))
    lc_impatience: float = field(default=0.5, metadata=_range(min=-1, max=1))
    lc_lane_discipline: float = field(default=0.0, metadata=_range(min=0))
    lc_accel_lat_m_s2: float = field(default=0.35, metadata=_range(gt=0, max=10))
    max_speed_lat_m_s: float = field(default=0.9, metadata=_range(gt=0, max=5))
    action_step_s: float = field(default=0.1, metadata=_range(gt=0, max=2))
    upstream_m: float = field(default=300.0, metadata=_range(min=100, max=5000))
    downstream_m: float = field(default=120.0, metadata=_range(min=60, max=5000))
    parallel_runs: int = field(default=3, metadata=_performance(min=1, max=16))
    tracking_noise: bool = True
    noise_lateral_m: float = field(default=0.22, metadata=_range(min=0, max=2))
    noise_longitudinal_m: float = field(default=0.3, metadata=_range(min=0, max=5))
    noise_correlation_s: float = field(default=1.5, metadata=_range(gt=0, max=30))
    noise_jitter_m: float = field(default=0.0, metadata=_range(min=0, max=2))
    noise_amplitude_spread: float = field(default=0.8, metadata=_range(min=0, max=2))
    noise_moves_lanes: bool = False

    def __post_init__(self) -> None:
        for key in ("demand_veh_per_h", "bottleneck_speed_m_s"):
            values = getattr(self, key)
            if len(values) != 3:
                raise ConfigError(
                    f"params: download.sim.{key} = {list(values)}: "
                    "expected 3 values (mild, moderate, heavy recording)"
                )
        if self.truck_share + self.motorcycle_share > 1.0:
            raise ConfigError(
                "params: download.sim.truck_share + motorcycle_share = "
                f"{self.truck_share + self.motorcycle_share}: must be <= 1"
            )
        steps = self.action_step_s / 0.1
        if abs(steps - round(steps)) > 1e-9:
            raise ConfigError(
                f"params: download.sim.action_step_s = {self.action_step_s}: must be a "
                "multiple of the 0.1 s step"
            )


@dataclass(frozen=True)
class PortalConfig:
    """The US DOT data portal (``download.source = ngsim``), SODA API of dataset 8ect-6jqj."""

    base_url: str = "https://data.transportation.gov"
    dataset: str = "8ect-6jqj"
    page_size: int = field(default=50000, metadata=_performance(min=1, max=1000000))
    max_retries: int = field(default=6, metadata=_performance(min=0, max=50))
    backoff_s: float = field(default=2.0, metadata=_performance(min=0, max=600))
    timeout_s: float = field(default=120.0, metadata=_performance(gt=0, max=3600))
    cache_dir: str = field(default="data/portal_cache", metadata=_performance())


@dataclass(frozen=True)
class DownloadConfig:
    """``download`` stage: where trajectories come from and how they are made."""

    source: Literal["sim", "ngsim", "local"] = "sim"
    path: str = ""
    """``local`` source: a directory or file with the original NGSIM files or portal CSV."""
    sim: SimConfig = field(default_factory=SimConfig)
    portal: PortalConfig = field(default_factory=PortalConfig)


# ---------------------------------------------------------------------------------------------
# models: LSTM autoencoder (train_ae) and Multiclass Balancing Ensemble (train_mcbe)


@dataclass(frozen=True)
class AutoencoderConfig:
    """Architecture of the LSTM autoencoder (paper §III-C, Fig. 3).

    Encoder: an LSTM over the ``n_features`` per time step whose final hidden state (top
    layer) is the encoding of size ``embedding``, followed by a linear ``embedding → embedding``
    layer when ``linear_bottleneck`` (as in the authors' code). Decoder: the encoding repeated
    ``seq_len`` times → an LSTM of hidden size ``decoder_width x embedding`` (authors: 2) → a
    linear layer back to ``n_features``. ``dropout`` acts between stacked LSTM layers only.
    The paper tried ``embedding`` in {64, 128, 256, 512}; 512 was best.
    """

    n_features: int = field(default=36, metadata=_range(min=1))
    seq_len: int = field(default=20, metadata=_range(min=1))
    embedding: int = field(default=64, metadata=_range(min=1, max=4096))
    layers: int = field(default=1, metadata=_range(min=1, max=8))
    linear_bottleneck: bool = True
    decoder_width: int = field(default=2, metadata=_range(min=1, max=8))
    dropout: float = field(default=0.0, metadata=_range(min=0, lt=1))


@dataclass(frozen=True)
class TrainingConfig:
    """The one torch training loop (:func:`laneintent.models.training.train_model`), paper §IV-A.

    AdamW with ``learning_rate`` (paper 1e-4; the authors' AE notebook 1e-2) and
    ``weight_decay``; gradients clipped to norm ``grad_clip_norm`` (paper 0.25) before every
    update; mini-batches of ``batch_size`` (paper 256). ``validation_fraction`` of the training
    windows (of the vehicles, when vehicle ids are given) is held out for early stopping: after
    ``patience`` epochs without a better validation loss (authors: 25 of at most 100 epochs) the
    loop stops and the best weights are restored. ``device``: ``auto`` = CUDA when available.
    """

    epochs: int = field(default=100, metadata=_range(min=1, max=100000))
    batch_size: int = field(default=256, metadata=_range(min=1))
    learning_rate: float = field(default=1e-4, metadata=_range(gt=0, max=10))
    weight_decay: float = field(default=0.01, metadata=_range(min=0))
    grad_clip_norm: float = field(default=0.25, metadata=_range(gt=0))
    patience: int = field(default=25, metadata=_range(min=1))
    validation_fraction: float = field(default=0.1, metadata=_range(min=0, lt=1))
    device: Literal["auto", "cpu", "cuda"] = "auto"


@dataclass(frozen=True)
class AETrainConfig:
    """``train_ae`` stage: the autoencoder's architecture and how it is trained.

    ``max_windows`` caps the training windows of the ``shared`` autoencoder with a seeded
    random subset (0 = all; the paper uses all): reconstruction is unsupervised and the LK
    windows are many, so a subset keeps the default pipeline within its CPU budget.
    """

    model: AutoencoderConfig = field(default_factory=AutoencoderConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    max_windows: int = field(default=0, metadata=_range(min=0))


@dataclass(frozen=True)
class SVMConfig:
    """The MCBE base classifier (:func:`laneintent.models.svm.make_svm`), paper §III-C.

    ``kind``: ``svc_linear`` = the authors' linear-kernel libsvm ``SVC`` (cost grows about with
    n², hours per member at paper scale); ``linear_primal`` = the same one-vs-one linear SVM
    solved in the primal with a squared hinge (a minute or two per member at paper scale).
    Both get Platt-sigmoid probabilities from ``calibration_cv``-fold cross-validation
    (libsvm uses 5).
    """

    kind: Literal["svc_linear", "linear_primal"] = "linear_primal"
    C: float = field(default=1.0, metadata=_range(gt=0))
    calibration_cv: int = field(default=5, metadata=_range(min=2, max=20))


@dataclass(frozen=True)
class PerLearnerConfig:
    """How each member's autoencoder is trained with ``encoder_placement: per_learner``.

    ``warm_start``: start from the shared ``train_ae`` autoencoder (weights and z-score
    statistics) and fine-tune it on the member's bag for ``epochs`` epochs; ``false`` trains
    each from random weights with the ``train_ae`` settings (the authors). ``max_windows``:
    random subset of the bag each autoencoder trains on (0 = the whole bag).
    """

    warm_start: bool = True
    epochs: int = field(default=1, metadata=_range(min=1, max=10000))
    max_windows: int = field(default=3000, metadata=_range(min=0))


@dataclass(frozen=True)
class MCBEConfig:
    """``train_mcbe`` stage: the Multiclass Balancing Ensemble (paper §III-D, Algorithm 1).

    ``n_estimators`` base learners (β; paper up to 20), each trained on all minority windows
    and a fresh random LK subset. ``encoder_placement``: ``shared`` = one autoencoder trained on
    all training windows (``train_ae``), ``per_learner`` = each base learner trains its own
    autoencoder on its own bag (Algorithm 1 and the authors' code). ``static_features``: append
    the 7 one-hot static features to the encoding (AE-SVM★) or not (AE-SVM). Members train in
    parallel on ``n_jobs`` processes (-1 = all cores). ``per_learner``: how the members'
    autoencoders are trained (:class:`PerLearnerConfig`).
    """

    n_estimators: int = field(default=5, metadata=_range(min=1, max=1000))
    encoder_placement: Literal["shared", "per_learner"] = "shared"
    static_features: bool = True
    n_jobs: int = field(default=1, metadata=_performance(min=-1))
    svm: SVMConfig = field(default_factory=SVMConfig)
    per_learner: PerLearnerConfig = field(default_factory=PerLearnerConfig)


# ---------------------------------------------------------------------------------------------
# preprocess


@dataclass(frozen=True)
class SmoothingConfig:
    """Optional smoothing of the lateral trajectory before features are taken.

    ``none`` (the paper: noise is left to the model): ``v_y`` is the backward difference of
    ``local_x``. ``savgol``: a causal Savitzky-Golay fit (a polynomial of ``order`` over the last
    ``window`` frames, evaluated at the newest) gives the lateral position and, as its first
    derivative, ``v_y`` (Altché & de La Fortelle use the centred filter, which would let a
    window see frames after its prediction instant).
    """

    method: Literal["none", "savgol"] = "none"
    window: int = field(default=11, metadata=_range(min=3, max=201))
    order: int = field(default=2, metadata=_range(min=1, max=6))

    def __post_init__(self) -> None:
        if self.window % 2 == 0:
            raise ConfigError(
                f"params: preprocess.smoothing.window = {self.window}: must be odd"
            )
        if self.order >= self.window:
            raise ConfigError(
                f"params: preprocess.smoothing.order = {self.order}: must be < window "
                f"({self.window})"
            )


@dataclass(frozen=True)
class PreprocessConfig:
    """``preprocess`` stage: labelled observation windows (paper §III-A/§III-B).

    Times are in seconds and must be whole frames (0.1 s). ``history_frames`` of history are
    downsampled by ``downsample`` keeping the last frame, giving
    ``(history_frames - 1) // downsample + 1`` time steps (20 by default). A window is a lane
    change when the lane ``horizon_s`` after its last frame differs from the lane at it; LC
    windows are taken every ``lc_stride_frames`` frames before each lane change
    (TTLC 0.1, 0.2, ... s), LK windows every ``lk_stride_frames`` frames of lane keeping, of which
    a random ``lk_keep`` fraction is kept (the paper halves its LKs). LK windows carry
    ``ttlc = lk_ttlc_s``. Lane-id runs shorter than ``min_dwell_s`` are tracking flicker.
    Surrounding vehicles further than ``sv_range_m`` along the road, or absent, are replaced by
    synthetic vehicles moving with the target: ``synthetic_ahead_m`` ahead in the preceding
    slots, ``synthetic_behind_m`` (negative: behind) in the following slots,
    ``synthetic_beside_m`` in the immediate-neighbour slots, and ``synthetic_lateral_lanes``
    lane widths to the side in the neighbouring-lane slots (authors: +100 m, -35 m, 0 m, 1 lane).
    ``test_fraction`` of each recording's vehicles form the test split. ``workers`` threads
    build windows in parallel; ``row_group_windows`` windows form one Parquet row group (and the
    unit of work); ``compression`` is the Parquet codec of the window files and
    ``feature_layout`` how they store the 20 x 36 features (one binary column of row-major
    float32, or 720 float columns; :func:`laneintent.data.schema.window_schema`).
    """

    history_frames: int = field(default=40, metadata=_range(min=2, max=600))
    downsample: int = field(default=2, metadata=_range(min=1, max=100))
    horizon_s: float = field(default=4.0, metadata=_range(gt=0, max=60))
    lk_ttlc_s: float = field(default=6.0, metadata=_range(gt=0, max=600))
    lc_stride_frames: int = field(default=1, metadata=_range(min=1, max=600))
    lk_stride_frames: int = field(default=2, metadata=_range(min=1, max=6000))
    lk_keep: float = field(default=0.5, metadata=_range(gt=0, max=1))
    min_dwell_s: float = field(default=0.5, metadata=_range(min=0, max=60))
    sv_range_m: float = field(default=100.0, metadata=_range(gt=0, max=1000))
    synthetic_ahead_m: float = field(default=100.0, metadata=_range(min=0, max=1000))
    synthetic_behind_m: float = field(default=-35.0, metadata=_range(min=-1000, max=0))
    synthetic_beside_m: float = field(default=0.0, metadata=_range(min=-1000, max=1000))
    synthetic_lateral_lanes: float = field(default=1.0, metadata=_range(min=0, max=10))
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    test_fraction: float = field(default=0.25, metadata=_range(gt=0, lt=1))
    workers: int = field(default=2, metadata=_performance(min=1, max=64))
    row_group_windows: int = field(default=32768, metadata=_performance(min=1, max=10_000_000))
    compression: Literal["none", "snappy", "lz4", "zstd"] = field(default="zstd",
                                                               metadata=_performance())
    feature_layout: Literal["binary", "columns"] = field(default="binary",
                                                         metadata=_performance())

    def __post_init__(self) -> None:
        for name in ("horizon_s", "lk_ttlc_s", "min_dwell_s"):
            value = getattr(self, name)
            if abs(value * 10 - round(value * 10)) > 1e-6:
                raise ConfigError(
                    f"params: preprocess.{name} = {value!r}: must be a whole number of "
                    "frames (a multiple of 0.1 s)"
                )
        if self.lk_ttlc_s <= self.horizon_s:
            raise ConfigError(
                f"params: preprocess.lk_ttlc_s = {self.lk_ttlc_s!r}: must be > horizon_s "
                f"({self.horizon_s!r}), so LK windows cannot be mistaken for lane changes"
            )

    @property
    def steps(self) -> int:
        """Time steps per window after downsampling (last history frame kept)."""
        return (self.history_frames - 1) // self.downsample + 1

    @property
    def horizon_frames(self) -> int:
        return round(self.horizon_s * 10)

    @property
    def min_dwell_frames(self) -> int:
        return round(self.min_dwell_s * 10)


# ---------------------------------------------------------------------------------------------
# baselines: the paper's comparison models and the imbalance comparators


@dataclass(frozen=True)
class MLPHeadConfig:
    """The MLP classification head of the baseline networks (paper §IV-A, authors' notebooks).

    Hidden layers of ``hidden`` widths, each ``Linear`` → optional ``BatchNorm1d``
    (``batch_norm[i]``) → ``activation`` → ``Dropout(dropout[i])``, then a linear layer to the 3
    class logits. The authors' V-CNN head: 128-64-32 with batch norm on the first two layers,
    RReLU(1/10, 3/10) and dropout 0.5, 0.15, 0. Their AE-MLP head: 1024-256-64, batch norm,
    PReLU, dropout 0.5/0.5/0.15.
    """

    hidden: tuple[int, ...] = field(default=(128, 64, 32), metadata=_range(min=1))
    batch_norm: tuple[bool, ...] = (True, True, False)
    dropout: tuple[float, ...] = field(default=(0.5, 0.15, 0.0), metadata=_range(min=0, lt=1))
    activation: Literal["rrelu", "prelu", "relu"] = "rrelu"

    def __post_init__(self) -> None:
        if not (len(self.hidden) == len(self.batch_norm) == len(self.dropout)):
            raise ConfigError(
                f"params: baselines.<model>.head: hidden ({len(self.hidden)}), batch_norm "
                f"({len(self.batch_norm)}) and dropout ({len(self.dropout)}) must have one "
                "entry per hidden layer"
            )


@dataclass(frozen=True)
class VanillaCNNConfig:
    """V-CNN (paper §IV-A): not interaction-aware; one ``Conv1d`` over the TV's 4 features.

    ``Conv1d(4 → channels, kernel_size, 'same' padding)`` over the ``seq_len`` time steps →
    ReLU → flattened → :class:`MLPHeadConfig` head. The authors: 4 channels, kernel 5.
    """

    seq_len: int = field(default=20, metadata=_range(min=1))
    channels: int = field(default=4, metadata=_range(min=1))
    kernel_size: int = field(default=5, metadata=_range(min=1))
    head: MLPHeadConfig = field(default_factory=MLPHeadConfig)

    def __post_init__(self) -> None:
        if self.kernel_size % 2 == 0:
            raise ConfigError(f"params: baselines.vcnn.kernel_size = {self.kernel_size}: "
                              "must be odd (same-length padding)")


@dataclass(frozen=True)
class SocialPoolingLSTMConfig:
    """SP-LSTM (paper §IV-A): LSTM encoders of the TV and of each SV, social pooling, MLP head.

    The TV's 4 features go through an LSTM of ``tv_hidden`` units; every surrounding vehicle's
    4 relative features through one shared LSTM of ``sv_hidden`` units. The 8 final SV states,
    in their fixed grid cells, are embedded by ``Linear(8 x sv_hidden → social)`` + ReLU (the
    pooling of Alahi et al.'s Social LSTM); ``[TV state ‖ social embedding]`` feeds the head.
    """

    seq_len: int = field(default=20, metadata=_range(min=1))
    tv_hidden: int = field(default=32, metadata=_range(min=1))
    sv_hidden: int = field(default=8, metadata=_range(min=1))
    social: int = field(default=32, metadata=_range(min=1))
    head: MLPHeadConfig = field(default_factory=MLPHeadConfig)


@dataclass(frozen=True)
class SocialPoolingCNNConfig:
    """SP-CNN (paper §IV-A): the SP-LSTM with 1-D CNN encoders instead of LSTMs.

    Each encoder is ``Conv1d(4 → channels, kernel_size, 'same' padding)`` → ReLU → flattened →
    ``Linear`` to ``tv_hidden`` (TV) or ``sv_hidden`` (shared over the SVs) → ReLU; pooling and
    head as :class:`SocialPoolingLSTMConfig`.
    """

    seq_len: int = field(default=20, metadata=_range(min=1))
    channels: int = field(default=16, metadata=_range(min=1))
    kernel_size: int = field(default=5, metadata=_range(min=1))
    tv_hidden: int = field(default=32, metadata=_range(min=1))
    sv_hidden: int = field(default=16, metadata=_range(min=1))
    social: int = field(default=32, metadata=_range(min=1))
    head: MLPHeadConfig = field(default_factory=MLPHeadConfig)

    def __post_init__(self) -> None:
        if self.kernel_size % 2 == 0:
            raise ConfigError(f"params: baselines.sp_cnn.kernel_size = {self.kernel_size}: "
                              "must be odd (same-length padding)")


@dataclass(frozen=True)
class ImbalanceConfig:
    """The imbalance comparators of the ``baselines`` stage (beyond the paper).

    One autoencoder, fitted on ``encoder_windows`` training windows drawn at random from all
    of them (0 = all), encodes every window; with ``static_features`` the 7 static one-hot
    features are appended (AE-SVM★). The ensembles (EasyEnsemble, BalancedBagging, MCBE) are
    scored with each count of ``members`` (paper: up to 20); their members train on ``n_jobs``
    processes (-1 = all cores). ``smote_neighbours``: SMOTE's k.
    """

    encoder_windows: int = field(default=4000, metadata=_range(min=0))
    static_features: bool = True
    members: tuple[int, ...] = field(default=(5, 20), metadata=_range(min=1, max=1000))
    smote_neighbours: int = field(default=5, metadata=_range(min=1, max=100))
    n_jobs: int = field(default=1, metadata=_performance(min=-1))

    def __post_init__(self) -> None:
        if not self.members:
            raise ConfigError("params: baselines.imbalance.members: give at least one count")


@dataclass(frozen=True)
class BaselinesConfig:
    """``baselines`` stage: the paper's undersampling protocol and the imbalance comparators.

    Protocol (paper §IV-A, Table "Baseline performance"): both sites combined; lane-change
    windows kept "sparsely", only those whose TTLC in frames is ``1 + k x lc_stride_frames``
    (0.1 s, 0.6 s, ... with 5); training and test sets balanced by discarding LK windows at
    random down to the mean LC class count, the discarded LK windows kept aside for "LK Rec.".
    V-CNN, SP-LSTM and SP-CNN (``vcnn``, ``sp_lstm``, ``sp_cnn``) are trained with cross-entropy
    by the shared loop (``training``: AdamW, paper lr 1e-4, clip 0.25, early stopping);
    AE-SVM and AE-SVM★ are one autoencoder (``encoder``, trained by ``encoder_training``) and
    one ``svm`` each. The measures' settings (critical TTLC, bootstrap) are the ``evaluate``
    section's. ``threads``: CPU threads of torch and of BLAS (0 = the libraries' defaults);
    the networks and SVM problems here are small, and on a busy 2-core machine one thread
    trained the SP-LSTM 7x and a small autoencoder 100x faster than two, whose threads spin
    waiting for each other.

    Defaults are small so the stage takes about 2 minutes on 2 CPU cores with the default
    simulated data. Paper sizes: ``encoder.embedding`` 512, ``training.epochs`` and
    ``encoder_training.epochs`` 100 with ``patience`` 25, ``batch_size`` 256,
    ``encoder_training.learning_rate`` 1e-4 (authors' AE notebook 1e-2), ``svm.kind``
    ``svc_linear``, ``imbalance.encoder_windows`` 0.
    """

    lc_stride_frames: int = field(default=5, metadata=_range(min=1, max=600))
    vcnn: VanillaCNNConfig = field(default_factory=VanillaCNNConfig)
    sp_lstm: SocialPoolingLSTMConfig = field(default_factory=SocialPoolingLSTMConfig)
    sp_cnn: SocialPoolingCNNConfig = field(default_factory=SocialPoolingCNNConfig)
    training: TrainingConfig = field(
        default_factory=lambda: TrainingConfig(epochs=40, patience=10)
    )
    encoder: AutoencoderConfig = field(default_factory=lambda: AutoencoderConfig(embedding=32))
    encoder_training: TrainingConfig = field(
        default_factory=lambda: TrainingConfig(epochs=12, learning_rate=3e-3, patience=4)
    )
    svm: SVMConfig = field(default_factory=SVMConfig)
    imbalance: ImbalanceConfig = field(default_factory=ImbalanceConfig)
    threads: int = field(default=1, metadata=_range(min=0, max=1024))


# ---------------------------------------------------------------------------------------------
# evaluate / generalize


@dataclass(frozen=True)
class EvaluateConfig:
    """``evaluate`` stage: how the paper's measures are computed (§III-E).

    A lane change predicted as LK counts as a (critical) FN only when its TTLC ≤
    ``critical_ttlc_s``; detection curves use TTLC bins of ``ttlc_bin_s`` up to ``horizon_s``
    (keep equal to ``preprocess.horizon_s``); calibration uses ``calibration_bins``
    equal-width confidence bins; intervals are percentile bootstraps over test vehicles.
    ``event_thresholds_s``: TTLCs at which the lane-change event measures report the share of
    events flagged with the correct side (:mod:`laneintent.evaluation.events`; also used by
    ``transfer``).
    """

    critical_ttlc_s: float = field(default=1.5, metadata=_range(gt=0))
    ttlc_bin_s: float = field(default=0.1, metadata=_range(gt=0))
    horizon_s: float = field(default=4.0, metadata=_range(gt=0))
    calibration_bins: int = field(default=10, metadata=_range(min=2, max=1000))
    bootstrap_resamples: int = field(default=1000, metadata=_range(min=10, max=100000))
    bootstrap_level: float = field(default=0.95, metadata=_range(gt=0, lt=1))
    event_thresholds_s: tuple[float, ...] = field(default=(1.0, 2.0, 3.0),
                                                  metadata=_range(gt=0, max=10))


@dataclass(frozen=True)
class GeneralizeConfig:
    """``generalize`` stage: train on one site, test on the other (paper §IV-B).

    Per direction one autoencoder (``train_ae`` settings) is trained on the source site's
    training windows; on it an ensemble of ``n_estimators`` members (paper: 5) is fitted with
    and without the static features (AE-SVM5★ / AE-SVM5); its first member alone is the
    single-learner AE-SVM★ / AE-SVM. The target site's windows (``target_split``: all its
    windows, or only its test vehicles) are balanced like the evaluate stage's test set.
    """

    n_estimators: int = field(default=5, metadata=_range(min=1, max=1000))
    target_split: Literal["all", "test"] = "all"


# ---------------------------------------------------------------------------------------------
# transfer


@dataclass(frozen=True)
class AddedNoiseConfig:
    """Tracking noise added to the real sample's positions for the robustness check
    (:func:`laneintent.data.noise.tracking_noise`): ``lateral_m`` / ``longitudinal_m`` = std of the
    smooth part with correlation time ``correlation_s``, ``jitter_m`` = std of white
    frame-to-frame jitter. The defaults are raw-NGSIM-like: the CommonRoad excerpt is smoother
    than the raw files (shared/real/README.md)."""

    lateral_m: float = field(default=0.15, metadata=_range(min=0, max=2))
    longitudinal_m: float = field(default=0.3, metadata=_range(min=0, max=5))
    correlation_s: float = field(default=1.0, metadata=_range(gt=0, max=30))
    jitter_m: float = field(default=0.05, metadata=_range(min=0, max=2))


@dataclass(frozen=True)
class TransferConfig:
    """``transfer`` stage: the trained ensemble on the real reference sample.

    ``sample``: an NGSIM text file (plain or ``.gz``) of US-101 rows to score instead of the
    shipped sample (empty = :func:`laneintent.data.reference.reference_sample_path`).
    ``added_noise``: the noise of the robustness check (scored beside the clean sample).
    """

    sample: str = ""
    added_noise: AddedNoiseConfig = field(default_factory=AddedNoiseConfig)


SECTIONS: dict[str, type] = {
    "base": BaseConfig,
    "download": DownloadConfig,
    "preprocess": PreprocessConfig,
    "train_ae": AETrainConfig,
    "mcbe": MCBEConfig,
    "evaluate": EvaluateConfig,
    "generalize": GeneralizeConfig,
    "baselines": BaselinesConfig,
    "transfer": TransferConfig,
}
"""Every ``params.yaml`` section and its config class."""


def _keys(cls: type, prefix: str) -> tuple[list[str], list[str]]:
    """(result keys, performance-only keys) under ``prefix`` for the dataclass ``cls``: a
    sub-dataclass without performance-only keys stays one key (``download.sim``)."""
    result, performance = [], []
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}"
        if f.metadata.get(PERFORMANCE_ONLY):
            performance.append(key)
        elif dataclasses.is_dataclass(f.default_factory):
            inner_result, inner_performance = _keys(f.default_factory, key)
            if inner_performance:
                result += inner_result
                performance += inner_performance
            else:
                result.append(key)
        else:
            result.append(key)
    return result, performance


def result_keys(section: str) -> list[str]:
    """The ``params.yaml`` keys of ``section`` that can change a result, as few as possible:
    the section itself when none of its keys is performance-only (what ``dvc.yaml`` lists)."""
    result, performance = _keys(SECTIONS[section], section)
    return result if performance else [section]


def performance_only_keys() -> list[str]:
    """Every key flagged :data:`PERFORMANCE_ONLY`, dotted."""
    return [key for name, cls in SECTIONS.items() for key in _keys(cls, name)[1]]


def check_sections(params: typing.Mapping[str, Any], source: str = "params") -> None:
    """A misspelt section would be ignored by every stage (defaults run unnoticed): refuse
    unknown top-level keys, naming the known ones."""
    unknown = sorted(set(params) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{source}: unknown section '{unknown[0]}' (known: "
                          f"{', '.join(SECTIONS)})")
