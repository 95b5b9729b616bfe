"""Frozen, validated configuration dataclasses, one per ``params.yaml`` section.

Library code receives these objects; only ``stages/`` reads ``params.yaml``. Validation happens
when a section is parsed (:func:`parse_section`): an unknown key, a wrong type or an
out-of-range value is a :class:`~laneintent.errors.ConfigError` naming the dotted key and what
is allowed. Ranges live in field metadata: ``min``/``max`` (inclusive), ``gt``/``lt``
(exclusive).

Everything is imported from here; the submodules are :mod:`~laneintent.config.validation` (the
parser), :mod:`~laneintent.config.data` (``download``, ``preprocess``),
:mod:`~laneintent.config.models` (``train_ae``, ``mcbe``, ``baselines``),
:mod:`~laneintent.config.evaluation` (``evaluate``, ``generalize``, ``transfer``),
:mod:`~laneintent.config.live` (``operating``, ``live``) and
:mod:`~laneintent.config.sections` (``base`` and the table of sections).
"""

from laneintent.config.data import (
    DownloadConfig,
    PortalConfig,
    PreprocessConfig,
    SimConfig,
    SmoothingConfig,
)
from laneintent.config.evaluation import (
    AddedNoiseConfig,
    EvaluateConfig,
    GeneralizeConfig,
    TransferConfig,
)
from laneintent.config.live import LiveConfig, OperatingConfig
from laneintent.config.models import (
    AETrainConfig,
    AutoencoderConfig,
    BaselinesConfig,
    ImbalanceConfig,
    MCBEConfig,
    MLPHeadConfig,
    PerLearnerConfig,
    SocialPoolingCNNConfig,
    SocialPoolingLSTMConfig,
    SVMConfig,
    TrainingConfig,
    VanillaCNNConfig,
)
from laneintent.config.sections import (
    SECTIONS,
    BaseConfig,
    check_sections,
    performance_only_keys,
    result_keys,
)
from laneintent.config.validation import PERFORMANCE_ONLY, parse_section

__all__ = [
    "PERFORMANCE_ONLY",
    "SECTIONS",
    "AETrainConfig",
    "AddedNoiseConfig",
    "AutoencoderConfig",
    "BaseConfig",
    "BaselinesConfig",
    "DownloadConfig",
    "EvaluateConfig",
    "GeneralizeConfig",
    "ImbalanceConfig",
    "LiveConfig",
    "MCBEConfig",
    "MLPHeadConfig",
    "OperatingConfig",
    "PerLearnerConfig",
    "PortalConfig",
    "PreprocessConfig",
    "SVMConfig",
    "SimConfig",
    "SmoothingConfig",
    "SocialPoolingCNNConfig",
    "SocialPoolingLSTMConfig",
    "TrainingConfig",
    "TransferConfig",
    "VanillaCNNConfig",
    "check_sections",
    "parse_section",
    "performance_only_keys",
    "result_keys",
]

# A worker process of a stage whose params reads are recorded records its reads too; without
# laneintent.config.access.RECORD_ENV set this does nothing.
from laneintent.config.access import install_from_environment as _install

_install()
