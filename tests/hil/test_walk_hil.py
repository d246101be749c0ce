"""The main job on a real SocketCAN vcan0: the simulated walk (exo_bringup.demo) with the module
emulator as its own process, so every command and state crosses the kernel's CAN stack.

In the UML guest all five processes (model, controller, driver, emulator, this probe) share one
CPU, so the walk runs at 100 Hz there (EXO_HIL_WALK_HZ; at 200 Hz the CPU saturated, the loop's
delay reached 50 ms and the knees ran away); natively at the parameter files' 500 Hz.
"""
import os

import can
import yaml

from exo_bringup import demo

UML = bool(os.environ.get("UML_GUEST"))
RATE_HZ = float(os.environ.get("EXO_HIL_WALK_HZ", "100" if UML else "500"))
# One shared CPU makes the loop's delay 15-30 ms (measured: measurement -> command p50 14.5 ms),
# about the delay margin of the parameter files' gains: in the guest the PD gains are lowered (the
# feed-forward of the suspended-leg model carries the walk) and the stale-command limit follows.
# Six processes starting and running on the guest's one CPU stall each other for up to ~0.5 s
# (measured: all modules' RPDO watchdogs (0.4 s) tripped before the walk started, the driver's 0.5 s
# feedback timeout during it): in the guest the watchdogs get 1-1.2 s. Natively: the YAML's / SIM_TIMEOUTS.
GUEST_TIMEOUTS = ["-p", "feedback_timeout_s:=1.0", "-p", "module_timeout_s:=1.2", "-p", "heartbeat_timeout_s:=1.0",
                  "-p", "command_timeout_s:=1.0"]
GUEST_ARGS = {"controller_node": ["-p", "kp_Nm_per_rad:=[40.0, 25.0, 40.0, 25.0]",
                                  "-p", "kd_Nms_per_rad:=[4.0, 1.5, 4.0, 1.5]",
                                  "-p", "reference_timeout_s:=1.0", "-p", "state_timeout_s:=1.0"],
              "can_driver_node": ["-p", "stale_command_s:=0.05", *GUEST_TIMEOUTS],
              "module_emulator": ["-p", "heartbeat_timeout_s:=1.0", "-p", "command_timeout_s:=1.0"]}
# natively the bound of the walk on the virtual bus (README); in the guest, at 100 Hz with control
# periods up to ~350 ms (measured), tracking is 5-27 deg RMS: printed there, not bounded
TRACKING_RMS_DEG = None if UML else 8.0


def test_walk_on_vcan(tmp_path):
    try:
        s = demo.run(strides=3, speed=0.8, out=tmp_path, bus="vcan", rate_hz=RATE_HZ,
                     extra=GUEST_ARGS if UML else None)
    finally:
        for f in sorted((tmp_path / "logs").glob("*.log")):
            print(f"---- {f.name} (last 3000 chars)\n{f.read_text()[-3000:]}")
    print(demo.format_table(s))
    assert s["bus"] == "vcan"
    assert s["faults"] == [], s["faults"]
    if TRACKING_RMS_DEG is not None:
        assert all(v < TRACKING_RMS_DEG for v in s["tracking_rms_deg"].values()), s["tracking_rms_deg"]
    # the modules really were driven: the knee modules carried the swing
    assert all(s["peak_motor_torque_Nm"][j] > 5.0 for j in ("left_knee", "right_knee")), s["peak_motor_torque_Nm"]
    assert (tmp_path / "summary.json").exists() and (tmp_path / "walk_angles.png").exists()
    # recorded on the real CAN stack: the bag and the driver's candump log (kernel receive times)
    rec = s["recording"]
    assert rec["errors"] == [], rec["errors"]
    frames = list(can.LogReader(tmp_path / "can.log"))
    assert {f.channel for f in frames} == {"vcan0"} and len(frames) == rec["can_frames"]
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    t0 = meta["starting_time"]["nanoseconds_since_epoch"] * 1e-9
    t1 = t0 + meta["duration"]["nanoseconds"] * 1e-9
    # one clock (s since the epoch): over the bag's span the CAN log holds the walk's SYNCs at about
    # the cycle rate, and the two end together when the graph stops (the recorder, niced, may start
    # seconds after the driver in the busy guest)
    syncs = [f for f in frames if f.arbitration_id == 0x080 and t0 <= f.timestamp <= t1]
    assert len(syncs) > 0.5 * (t1 - t0) * RATE_HZ, (len(syncs), t1 - t0)
    assert abs(frames[-1].timestamp - t1) < 5.0, (frames[-1].timestamp, t1)
