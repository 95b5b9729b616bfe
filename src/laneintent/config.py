"""Frozen, validated configuration dataclasses, one per ``params.yaml`` section.

Library code receives these objects; only ``stages/`` reads ``params.yaml``. Validation happens
when a section is parsed (:func:`parse_section`): an unknown key, a wrong type or an
out-of-range value is a :class:`~laneintent.errors.ConfigError` naming the dotted key and what
is allowed. Ranges live in field metadata: ``min``/``max`` (inclusive), ``gt``/``lt``
(exclusive).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

from laneintent.errors import ConfigError

T = TypeVar("T")


def _range(**bounds: float) -> dict[str, float]:
    return dict(bounds)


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


# ---------------------------------------------------------------------------------------------
# download


@dataclass(frozen=True)
class SimConfig:
    """SUMO simulation of both sites (``download.source = sim``).

    Three recordings per site with rising demand (mild, moderate, heavy congestion), as NGSIM's
    three 15-minute periods. ``demand_veh_per_h`` gives the mainline inflow of the three
    recordings; ramp flows are ``ramp_share`` of it.
    """

    duration_s: float = field(default=120.0, metadata=_range(gt=0, max=3600))
    warmup_s: float = field(default=60.0, metadata=_range(min=0, max=3600))
    demand_veh_per_h: tuple[float, ...] = field(
        default=(5000.0, 6500.0, 8000.0), metadata=_range(gt=0)
    )
    ramp_share: float = field(default=0.08, metadata=_range(min=0, max=1))
    truck_share: float = field(default=0.03, metadata=_range(min=0, max=1))
    motorcycle_share: float = field(default=0.01, metadata=_range(min=0, max=1))
    lateral_resolution_m: float = field(default=0.4, metadata=_range(gt=0, max=3.7))
    lc_sigma: float = field(default=0.25, metadata=_range(min=0, max=1))
    lc_speed_gain: float = field(default=0.15, metadata=_range(min=0))
    lc_keep_right: float = field(default=0.1, metadata=_range(min=0))
    max_speed_lat_m_s: float = field(default=1.0, metadata=_range(gt=0, max=5))
    tracking_noise: bool = True
    noise_lateral_m: float = field(default=0.15, metadata=_range(min=0, max=2))
    noise_longitudinal_m: float = field(default=0.3, metadata=_range(min=0, max=5))


@dataclass(frozen=True)
class PortalConfig:
    """The US DOT data portal (``download.source = ngsim``), SODA API of dataset 8ect-6jqj."""

    base_url: str = "https://data.transportation.gov"
    dataset: str = "8ect-6jqj"
    page_size: int = field(default=50000, metadata=_range(min=1, max=1000000))
    max_retries: int = field(default=6, metadata=_range(min=0, max=50))
    backoff_s: float = field(default=2.0, metadata=_range(min=0, max=600))
    timeout_s: float = field(default=120.0, metadata=_range(gt=0, max=3600))
    cache_dir: str = "data/portal_cache"


@dataclass(frozen=True)
class DownloadConfig:
    """``download`` stage: where trajectories come from and how they are made."""

    source: Literal["sim", "ngsim", "local"] = "sim"
    path: str = ""
    """``local`` source: a directory or file with the original NGSIM files or portal CSV."""
    sim: SimConfig = field(default_factory=SimConfig)
    portal: PortalConfig = field(default_factory=PortalConfig)
