"""The ``params.yaml`` sections: the shared ``base`` section, the table of all sections, and
which of their keys can change a result (what ``dvc.yaml`` lists as params)."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from laneintent.config.data import DownloadConfig, PreprocessConfig
from laneintent.config.evaluation import EvaluateConfig, GeneralizeConfig, TransferConfig
from laneintent.config.live import LiveConfig, OperatingConfig
from laneintent.config.models import AETrainConfig, BaselinesConfig, MCBEConfig
from laneintent.config.validation import PERFORMANCE_ONLY, limits
from laneintent.errors import ConfigError

# ---------------------------------------------------------------------------------------------
# base


@dataclass(frozen=True)
class BaseConfig:
    """Shared settings. ``seed`` fans out to every random choice of every stage."""

    seed: int = field(default=0, metadata=limits(min=0))
    sites: tuple[Literal["us101", "i80", "highd"], ...] = ("us101", "i80")

    def __post_init__(self) -> None:
        if not self.sites:
            raise ConfigError("params: base.sites = []: name at least one site "
                              "(us101, i80, highd)")
        repeated = sorted({site for site in self.sites if self.sites.count(site) > 1})
        if repeated:
            raise ConfigError(f"params: base.sites = {list(self.sites)}: "
                              f"{', '.join(repeated)} listed twice")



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
    "live": LiveConfig,
    "operating": OperatingConfig,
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
