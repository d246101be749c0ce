"""The emulator's own parameters (module emulator node, in-process modules): described, defaults
allowed, fault texts checked as the emulator parses them."""
import pytest

from exo_module_sim.node_parameters import EMULATOR, IN_PROCESS, parse_fault, parse_inject


@pytest.mark.parametrize("spec", EMULATOR + IN_PROCESS, ids=lambda s: s.name)
def test_described_default_allowed(spec):
    assert spec.description and spec.refusal(spec.default) is None
    assert spec.read_only == (spec.name != "inject")


def test_fault_texts():
    inject = next(s for s in IN_PROCESS if s.name == "inject")
    assert inject.refusal("right_knee_motor:overcurrent") is None and parse_inject("a:reboot") == ("a", "reboot")
    assert "expected 'module:kind'" in inject.refusal("right_knee_motor")
    assert "unknown fault 'boom'" in inject.refusal("right_knee_motor:boom")
    faults = next(s for s in EMULATOR if s.name == "faults")
    assert faults.refusal(["", "left_hip_motor:overcurrent:1.5"]) is None
    assert "expected 'module:kind:at_s'" in faults.refusal(["left_hip_motor:overcurrent"])
    assert parse_fault("m:reboot:2").at_s == 2.0
