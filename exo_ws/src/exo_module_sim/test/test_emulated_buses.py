"""The demo's bus source (exo_module_sim.emulated_buses): a fault injected by module name reaches
that module on whichever bus it is (one emulator per bus with --buses 2)."""
import pytest

from exo_can_driver import cia402, config
from exo_module_sim.emulated_buses import EmulatedModules


def two_buses(tag):
    p = config.raw()
    p.update(channels=[f"{tag}-left", f"{tag}-right"])
    p["modules"] = {**p["modules"], "bus": [0 if n.startswith("left") else 1 for n in p["modules"]["names"]]}
    return config.from_dict(p)


def test_a_fault_is_injected_into_the_module_of_that_name_on_either_bus():
    source = EmulatedModules()
    try:
        source.open(two_buses("inject"))
        left, right = (emu for _, emu in source.emulators)
        assert set(right.snapshot()) == {"right_hip_motor", "right_knee_motor"}
        source.inject("right_hip_motor", "overcurrent")   # on the second bus
        source.inject("left_knee_motor", "overcurrent")   # on the first
        assert right.snapshot()["right_hip_motor"]["state"] == cia402.FAULT
        assert left.snapshot()["left_knee_motor"]["state"] == cia402.FAULT
        assert right.snapshot()["right_knee_motor"]["state"] != cia402.FAULT
        assert left.snapshot()["left_hip_motor"]["state"] != cia402.FAULT
        with pytest.raises(ValueError, match="'right_ankle_motor' is not emulated"):
            source.inject("right_ankle_motor", "overcurrent")
        with pytest.raises(ValueError, match="unknown fault"):
            source.inject("right_hip_motor", "meltdown")
    finally:
        source.close()
