"""The demo's exit status: whether the walk met its bounds, the reason on the last line."""
from exo_bringup import demo

JOINTS = ("left_hip", "left_knee", "right_hip", "right_knee")


def summary(rms=(1.0, 2.0, 1.0, 2.0), faults=(), errors=()):
    return {"tracking_rms_deg": dict(zip(JOINTS, rms)), "faults": list(faults),
            "recording": {"errors": list(errors)}}


def test_a_walk_within_its_bounds_passes():
    assert demo.verdict(summary()) == []


def test_a_fault_a_bound_missed_and_a_gap_each_fail_with_the_reason():
    why = demo.verdict(summary(rms=(1.0, 9.5, 1.0, demo.TRACKING_BOUND_DEG),
                               faults=["exo_control: controller: left_hip beyond its range -> FAULT"],
                               errors=["/exo/joint_states: received 100, written 90"]))
    assert why[0] == "1 fault, the first exo_control: controller: left_hip beyond its range -> FAULT"
    assert why[1] == "tracking RMS beyond 8 deg: left_knee 9.5 deg, right_knee 8.0 deg"
    assert why[2] == "recording: /exo/joint_states: received 100, written 90"
    assert demo.verdict(summary(rms=(1.0, float("nan"), 1.0, 1.0))) == ["tracking RMS beyond 8 deg: left_knee nan deg"]
