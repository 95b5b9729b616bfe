"""The ``operating`` section and ``live.decision``: defaults, and one-line errors naming the key."""

import pytest

from laneintent.config import LiveConfig, OperatingConfig, parse_section
from laneintent.errors import ConfigError


def test_defaults_reach_into_the_top_of_the_balanced_probabilities() -> None:
    config = parse_section(OperatingConfig, {}, "operating")
    assert config.vehicle_share == 0.2
    assert max(config.thresholds) == 0.945 and 0.92 in config.thresholds
    assert config.consecutive_steps == (1, 3, 5, 10, 20)
    assert (config.lead_s, config.max_false_alarms_per_vehicle_hour) == (1.0, 10.0)
    assert parse_section(LiveConfig, {}, "live").decision == "chosen"


@pytest.mark.parametrize(
    ("section", "cls", "mapping", "message"),
    [
        ("operating", OperatingConfig, {"vehicle_share": 0},
         "operating.vehicle_share = 0.0: must be > 0"),
        ("operating", OperatingConfig, {"vehicle_share": 1.5},
         "operating.vehicle_share = 1.5: must be <= 1"),
        ("operating", OperatingConfig, {"thresholds": [0.5, 1.0]}, "operating.thresholds"),
        ("operating", OperatingConfig, {"thresholds": []}, "operating.thresholds = []"),
        ("operating", OperatingConfig, {"thresholds": [0.9, 0.9]},
         "operating.thresholds = [0.9, 0.9]: a value is listed twice"),
        ("operating", OperatingConfig, {"consecutive_steps": [0]}, "operating.consecutive_steps"),
        ("operating", OperatingConfig, {"max_false_alarms_per_vehicle_hour": -1},
         "operating.max_false_alarms_per_vehicle_hour = -1.0: must be >= 0"),
        ("operating", OperatingConfig, {"bootstrap_resamples": 5},
         "operating.bootstrap_resamples = 5"),
        ("live", LiveConfig, {"decision": "best"},
         "live.decision = 'best': expected one of 'chosen', 'fixed'"),
    ],
)
def test_a_bad_value_is_one_line_naming_the_key(section: str, cls: type, mapping: dict,
                                                message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_section(cls, mapping, section)
    assert message in str(info.value)
    assert "\n" not in str(info.value)
