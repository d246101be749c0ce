"""What the panel shows (exo_panel.view): statuses by name, gone when not repeated, the reference
sampled at the measurement's time."""
import math

import numpy as np
import pytest

from exo_common import contract
from exo_control.trajectory import Chunk
from exo_panel.view import PanelView

JOINTS = contract.JOINTS


def module_values(fault=""):
    return {"cia402": "FAULT" if fault else "OPERATION ENABLED", "temperature_c": "31.5", "torque_Nm": "-2.250",
            "fault": fault}


def test_state_modules_faults_and_recording():
    v = PanelView(stale_after_s=3.0)
    v.on_status(contract.CONTROLLER_STATUS, 2, "fault", {"state": "FAULT", "reason": "driver fault: left_knee_motor: EMCY"},
                received=100.0)
    for m in contract.MOTORS:
        v.on_status(contract.driver_status(m), 2 if m == "left_knee_motor" else 0, "",
                    module_values("EMCY 0x2310 over-current" if m == "left_knee_motor" else ""), received=100.0)
    v.on_status(contract.driver_bus_status("vcan0"), 0, "load 31 %", {"load": "0.3100"}, received=100.0)
    v.on_status(contract.RECORDER_STATUS, 0, "recording to out/bag", {
        "recording": "true", "bag": "out/bag", "duration_s": "12.5", "/exo/reference written": "40",
        "/exo/reference received": "40", "/diagnostics written": "7"}, received=100.0)
    s = v.status(now=101.0)
    assert s["controller_state"] == "FAULT"
    assert s["faults"][0].startswith("driver fault") and "EMCY 0x2310 over-current" in s["faults"]
    knee = next(m for m in s["modules"] if m["name"] == "left_knee_motor")
    assert knee == {"name": "left_knee_motor", "cia402": "FAULT", "temperature_C": 31.5, "torque_Nm": -2.25,
                    "fault": "EMCY 0x2310 over-current", "level": "ERROR"}
    assert s["buses"] == [{"channel": "vcan0", "load": 0.31, "level": "OK"}]
    assert s["recording"]["on"] and s["recording"]["messages"] == 47 and s["recording"]["duration_s"] == 12.5


def test_a_status_not_repeated_is_gone_not_the_last_state_seen():
    v = PanelView(stale_after_s=3.0)
    assert v.status(now=5.0)["controller_state"] == "UNKNOWN"
    v.on_status(contract.CONTROLLER_STATUS, 0, "", {"state": "WALKING", "reason": ""}, received=100.0)
    assert v.status(now=102.0)["controller_state"] == "WALKING"
    s = v.status(now=104.0)
    assert s["controller_state"] == "UNKNOWN" and "for 4.0 s" in s["controller_reason"]
    assert all(m["cia402"] == "UNKNOWN" for m in s["modules"])


def test_live_frame_samples_the_chunk_that_covers_the_measurement():
    v = PanelView()
    t = np.linspace(0.0, 0.4, 41)
    ramp = np.outer(t, np.ones(4))   # position = s since the chunk's start (rad), effort 10 N m
    older = Chunk(tuple(JOINTS), 100.0, t, ramp, effort=np.full_like(ramp, 10.0))
    newer = Chunk(tuple(JOINTS), 100.3, t, ramp + 5.0, effort=np.full_like(ramp, 20.0))  # begins after the sample
    v.on_reference(older)
    v.on_reference(newer)
    v.on_joint_states(100.2, [0.1, 0.2, 0.3, 0.4], [1.0, 2.0, 3.0, 4.0])
    f = v.live()
    assert f["q_ref_deg"] == pytest.approx([math.degrees(0.2)] * 4)
    assert f["tau_ff_Nm"] == pytest.approx([10.0] * 4)
    assert f["q_deg"] == pytest.approx([math.degrees(x) for x in (0.1, 0.2, 0.3, 0.4)])
    v.on_joint_states(100.35, [0.0] * 4, [0.0] * 4)
    assert v.live()["q_ref_deg"] == pytest.approx([math.degrees(5.05)] * 4)
    v.on_joint_states(101.0, [0.0] * 4, [0.0] * 4)   # past every chunk: no reference to show
    assert v.live()["q_ref_deg"] is None
