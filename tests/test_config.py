from pathlib import Path

import pytest
import yaml

from laneintent.config import BaseConfig, DownloadConfig, SimConfig, parse_section
from laneintent.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_repository_params_parse_and_match_defaults_where_given() -> None:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    download = parse_section(DownloadConfig, params["download"], "download")
    assert download.source == "sim"
    assert download.sim.duration_s == float(params["download"]["sim"]["duration_s"])
    base = parse_section(BaseConfig, params["base"], "base")
    assert base.sites == ("us101", "i80")


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"source": "web"}, "download.source = 'web': expected one of 'sim', 'ngsim', 'local'"),
        ({"sim": {"duration_s": 0}}, "download.sim.duration_s = 0.0: must be > 0"),
        ({"sim": {"us101_ramp_share": 1.5}}, "download.sim.us101_ramp_share = 1.5: must be <= 1"),
        ({"sim": {"tracking_noise": "yes"}}, "download.sim.tracking_noise = 'yes': expected bool"),
        ({"sim": {"demand_veh_per_h": [100, -1]}}, "download.sim.demand_veh_per_h = (100.0, -1.0)"),
        ({"colour": 1}, "download.colour: unknown key (allowed: source, path, sim, portal)"),
        ({"portal": {"page_size": 1.5}}, "download.portal.page_size = 1.5: expected int"),
        ({"sim": 3}, "download.sim = 3: expected a mapping"),
    ],
)
def test_invalid_values_name_the_key_and_what_is_allowed(mapping: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_section(DownloadConfig, mapping, "download")
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_bool_is_not_accepted_as_int_and_int_is_accepted_as_float() -> None:
    with pytest.raises(ConfigError, match=r"base\.seed = True: expected int"):
        parse_section(BaseConfig, {"seed": True}, "base")
    assert parse_section(SimConfig, {"duration_s": 30}, "sim").duration_s == 30.0


def test_unknown_site_is_rejected() -> None:
    with pytest.raises(ConfigError, match=r"base.sites\[1\] = 'peachtree'"):
        parse_section(BaseConfig, {"sites": ["us101", "peachtree"]}, "base")


def test_configs_are_frozen() -> None:
    config = parse_section(BaseConfig, {"seed": 3}, "base")
    with pytest.raises(AttributeError):
        config.seed = 4  # type: ignore[misc]
