import re
from pathlib import Path

import pytest
import yaml

from laneintent.config import (
    AETrainConfig,
    BaseConfig,
    DownloadConfig,
    SimConfig,
    parse_section,
)
from laneintent.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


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
        ({"colour": 1},
         "download.colour: unknown key (allowed: source, path, sumo_mismatch, recording, sim, "
         "portal, highd)"),
        ({"portal": {"page_size": 1.5}}, "download.portal.page_size = 1.5: expected int"),
        ({"sim": 3}, "download.sim = 3: expected a mapping"),
        ({"recording": "0750-0805"}, "download.recording = '0750-0805': expected an NGSIM period: "
         "one of 0750am-0805am, 0805am-0820am, 0820am-0835am, 0400-0415"),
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


def test_every_params_section_parses_and_the_simulation_defaults_equal_params() -> None:
    from laneintent.config import SECTIONS, check_sections

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    check_sections(params)
    assert set(params) == set(SECTIONS)
    for name, cls in SECTIONS.items():
        parse_section(cls, params[name], name)
    # The library's defaults are the calibrated values of params.yaml (no hidden second set).
    sim = parse_section(DownloadConfig, params["download"], "download").sim
    assert sim == SimConfig()


@pytest.mark.parametrize(("sites", "message"), [
    ([], "base.sites = []: name at least one site"),
    (["us101", "us101"], "base.sites = ['us101', 'us101']: us101 listed twice"),
])
def test_empty_or_repeated_sites_are_errors(sites: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_section(BaseConfig, {"sites": sites}, "base")


def test_a_misspelt_section_is_an_error_naming_the_known_ones(tmp_path: Path) -> None:
    from stages._common import load_params

    path = tmp_path / "params.yaml"
    path.write_text("base:\n  seed: 1\nmcbee:\n  n_estimators: 3\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    message = str(info.value)
    assert "unknown section 'mcbee'" in message and "mcbe" in message.split("known:")[1]
    assert str(path) in message and "\n" not in message


@pytest.mark.parametrize("text", ["1e-3", "1E-3", "5e+0"])
def test_a_float_in_exponent_notation_is_accepted(text: str) -> None:
    from laneintent.config import TrainingConfig

    value = yaml.safe_load(f"learning_rate: {text}")["learning_rate"]
    assert isinstance(value, str)  # what YAML 1.1 makes of it
    parsed = parse_section(TrainingConfig, {"learning_rate": value}, "train_ae.training")
    assert parsed.learning_rate == float(text)
    with pytest.raises(ConfigError, match="expected float"):
        parse_section(TrainingConfig, {"learning_rate": "fast"}, "train_ae.training")


@pytest.mark.parametrize(("section", "cls_name", "mapping", "message"), [
    ("preprocess", "PreprocessConfig", {"smoothing": {"method": "savgol", "window": 10}},
     "params: preprocess.smoothing.window = 10: must be odd"),
    ("transfer", "TransferConfig", {"input_smoothing": {"method": "savgol", "window": 10}},
     "params: transfer.input_smoothing.window = 10: must be odd"),
    ("transfer", "TransferConfig", {"input_smoothing": {"window": 5, "order": 5}},
     "params: transfer.input_smoothing.order = 5: must be < window (5)"),
])
def test_a_nested_configs_own_check_names_the_key_where_it_sits(
    section: str, cls_name: str, mapping: dict, message: str,
) -> None:
    import laneintent.config as config

    with pytest.raises(ConfigError) as caught:
        parse_section(getattr(config, cls_name), mapping, section)
    assert str(caught.value) == message


@pytest.mark.parametrize(("section", "cls", "mapping", "message"), [
    ("download", DownloadConfig, {"sim": {"duration_s": float("nan")}},
     "download.sim.duration_s = nan"),
    ("download", DownloadConfig, {"sim": {"demand_veh_per_h": [6000, float("inf")]}},
     "download.sim.demand_veh_per_h[1] = inf"),
    ("download", DownloadConfig, {"portal": {"backoff_s": float("-inf")}},
     "download.portal.backoff_s = -inf"),
    # YAML 1.1 reads 1e999 as a string, which the exponent rule turns into inf.
    ("download", DownloadConfig, {"sim": {"warmup_s": "1e999"}},
     "download.sim.warmup_s = '1e999'"),
    ("train_ae", AETrainConfig, {"training": {"learning_rate": float("nan")}},
     "train_ae.training.learning_rate = nan"),
])
def test_nan_and_infinity_are_refused_naming_the_key(section: str, cls: type, mapping: dict,
                                                     message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_section(cls, mapping, section)
    assert str(caught.value) == (f"params: {message}: expected a finite number, not NaN or "
                                 "infinity")


def test_nan_from_yaml_is_refused_in_every_float_key() -> None:
    """Every float key of every section (nested ones too) refuses ``.nan`` from YAML."""
    import dataclasses
    import typing

    from laneintent.config import SECTIONS

    def float_keys(cls: type, prefix: str) -> list[str]:
        keys = []
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            if dataclasses.is_dataclass(f.default_factory):
                keys += float_keys(f.default_factory, f"{prefix}.{f.name}")
            elif typing.get_origin(hint) is tuple and float in typing.get_args(hint):
                keys.append((f"{prefix}.{f.name}", True))
            elif float in (hint, *typing.get_args(hint)):
                keys.append((f"{prefix}.{f.name}", False))
        return keys

    checked = 0
    for section, cls in SECTIONS.items():
        for key, is_list in float_keys(cls, section):
            mapping: dict = {}
            inner = mapping
            *parents, name = key.split(".")[1:]
            for parent in parents:
                inner = inner.setdefault(parent, {})
            nan = yaml.safe_load(".nan")
            inner[name] = [nan] if is_list else nan
            named = re.escape(f"{key}[0]" if is_list else key)
            with pytest.raises(ConfigError, match=rf"^params: {named} = nan: expected a finite"):
                parse_section(cls, mapping, section)
            checked += 1
    assert checked >= 72  # the float keys of the sections (the simulation has dozens)


@pytest.mark.parametrize("section", ["mcbe", "baselines"])
def test_n_jobs_zero_is_refused_at_parse_time(section: str) -> None:
    from laneintent.config import SECTIONS

    mapping = {"n_jobs": 0} if section == "mcbe" else {"imbalance": {"n_jobs": 0}}
    key = "mcbe.n_jobs" if section == "mcbe" else "baselines.imbalance.n_jobs"
    with pytest.raises(ConfigError) as caught:
        parse_section(SECTIONS[section], mapping, section)
    assert str(caught.value) == (f"params: {key} = 0: must not be 0 (joblib: -1 = every "
                                 "core, or a positive count)")
    assert parse_section(SECTIONS[section], {**mapping, **({"n_jobs": -1} if section == "mcbe"
                                             else {"imbalance": {"n_jobs": -1}})}, section)


@pytest.mark.parametrize(("mapping", "message"), [
    ({"heavy_noise": {"jitter_m": -0.1}},
     "params: transfer.heavy_noise.jitter_m = -0.1: must be >= 0"),
    ({"heavy_noise": {"correlation_s": 0}},
     "params: transfer.heavy_noise.correlation_s = 0.0: must be > 0"),
    ({"added_noise": {"lateral_m": 3}},
     "params: transfer.added_noise.lateral_m = 3.0: must be <= 2"),
    ({"heavy_noise": {"jitter": 0.1}}, "params: transfer.heavy_noise.jitter: unknown key "
     "(allowed: lateral_m, longitudinal_m, correlation_s, jitter_m)"),
])
def test_a_bad_noise_of_transfer_is_one_line_naming_its_key(mapping: dict, message: str) -> None:
    from laneintent.config import TransferConfig

    with pytest.raises(ConfigError) as caught:
        parse_section(TransferConfig, mapping, "transfer")
    assert str(caught.value) == message


def test_the_transfer_noises_default_to_the_fit_and_the_old_stress_test() -> None:
    from laneintent.config import TransferConfig

    config = parse_section(TransferConfig, {}, "transfer")
    assert (config.added_noise.lateral_m, config.added_noise.jitter_m) == (0.01, 0.0)
    assert (config.heavy_noise.lateral_m, config.heavy_noise.longitudinal_m,
            config.heavy_noise.correlation_s, config.heavy_noise.jitter_m) == (0.15, 0.3, 1.0,
                                                                              0.05)
