"""The parameter file's module names are the graph's (exo_common.contract)."""
import pytest

from exo_can_driver import config
from exo_common import contract


def test_the_parameter_file_lists_the_contracts_modules():
    assert tuple(m.name for m in config.load().modules) == contract.MOTORS
    assert [m.joint for m in config.load().modules] == ["hip", "knee", "hip", "knee"]


@pytest.mark.parametrize("names,why", [
    (["left_hip_motor", "left_knee_motor", "right_hip_motor", "right_ankle_motor"], "unknown"),
    (["left_hip_motor", "left_hip_motor", "right_hip_motor", "right_knee_motor"], "listed twice"),
])
def test_other_module_names_are_refused_in_one_line(names, why):
    p = config.raw()
    p["modules"] = {**p["modules"], "names": names}
    with pytest.raises(ValueError, match=why) as err:
        config.from_dict(p)
    assert "\n" not in str(err.value) and "modules.names" in str(err.value)


def test_a_bench_with_fewer_modules_is_accepted():
    p = config.raw()
    p["modules"] = {k: (v[:2] if isinstance(v, list) else v) for k, v in p["modules"].items()}
    assert [m.name for m in config.from_dict(p).modules] == ["left_hip_motor", "left_knee_motor"]
