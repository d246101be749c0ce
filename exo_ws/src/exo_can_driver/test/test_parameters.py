"""The CAN driver's parameter specs: every key of can_driver.yaml, described by its comments, its
default allowed, and the bounds the library's own checks use (realtime.py, config.py)."""
import pytest

from exo_can_driver import config, realtime
from exo_common import param_file
from exo_common.param_spec import specs_from_file


@pytest.fixture(scope="module")
def specs():
    return {s.name: s for s in specs_from_file(config.config_path(), config.RULES)}


def test_every_key_described_read_only_default_allowed(specs):
    assert set(specs) == set(param_file.flatten(config.raw()))
    for s in specs.values():
        assert s.description and s.read_only and s.refusal(s.default) is None, s.name


@pytest.mark.parametrize("key,values", [("priority", [-1, 0, 50, 99, 100]), ("gc", ["default", "freeze", "never"]),
                                        ("switch_interval_s", [-0.001, 0.0, 0.0005]),
                                        ("gil_hold", [-0.1, 0.0, 0.15, 0.5, 0.6]),
                                        ("cpu_latency_us", [-2, -1, 0, 100])])
def test_realtime_spec_refuses_what_settings_refuse(specs, key, values):
    for v in values:
        try:
            realtime.Settings.from_parameters({key: v})
            lib_ok = True
        except ValueError:
            lib_ok = False
        assert (specs[f"realtime.{key}"].refusal(v) is None) == lib_ok, (key, v)


def test_mode_choices_are_the_drivers(specs):
    from exo_can_driver.driver import MODES
    assert set(specs["mode"].rule.choices) == set(MODES)


def test_bus_index_beyond_channels_refused():
    p = config.raw()
    p["modules"] = {**p["modules"], "bus": [0, 0, 1, 1]}
    with pytest.raises(ValueError, match="modules.bus entries must index channels"):
        config.from_dict(p)
