"""The graph profiles' PD gains against the rates they run at, on the deterministic closed loop of
tests/closed_loop.py (the model's reference, the controller's update, the emulator's plant and
its one period of command delay): a gain change that makes a knee oscillate at the guest's rate,
or a rate the gains cannot hold, shows here in seconds instead of in a 10-min guest soak."""
import pytest

import closed_loop


@pytest.mark.parametrize("graph_profile,rate_hz,hip_deg,knee_deg", [
    ("simulation", 250.0, 1.5, 2.5),   # the demo on this VM (its CAN log: hips 0.74, knees 1.72-1.83)
    ("guest", 50.0, 2.5, 5.0),         # the UML guest's profile
    ("guest", 25.0, 3.0, 8.0),         # a slow guest: half the profile's rate
])
def test_the_profile_gains_track_the_walk_at_their_rate(graph_profile, rate_hz, hip_deg, knee_deg):
    cp = closed_loop.control_parameters(graph_profile)
    f = closed_loop.walk(rate_hz, cp, strides=2, graph_profile=graph_profile, stalls=0.01, seed=3)
    assert not f["fault"], f
    rms = f["rms_deg"]
    assert max(rms["left_hip"], rms["right_hip"]) < hip_deg, rms
    assert max(rms["left_knee"], rms["right_knee"]) < knee_deg, rms
    # well under the controller's overspeed limit (motor side 10 rad/s; the knee's joint speed here)
    assert f["knee_speed_max"] < 9.0, f


def test_the_loop_tells_gains_that_oscillate():
    """The same loop with the guest's earlier knee gains (25 N m/rad, 1.5 N m s/rad) at 25 Hz: the
    16-20 deg the guest soaks showed (15-18 deg) -- the check above can fail."""
    cp = closed_loop.control_parameters("guest", kp=[40.0, 25.0, 40.0, 25.0], kd=[4.0, 1.5, 4.0, 1.5])
    f = closed_loop.walk(25.0, cp, strides=2, graph_profile="guest", stalls=0.01, seed=3)
    assert min(f["rms_deg"]["left_knee"], f["rms_deg"]["right_knee"]) > 10.0, f
