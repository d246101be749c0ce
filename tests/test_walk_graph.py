"""The full node graph as processes (model; the control process: CAN driver and controller, with
the emulated modules on python-can's virtual bus), in its own ROS domain, checked on the wire:
topic types and rates, tracking after the ramp-in, and the knee motor command = linkage map of the
knee reference sampled at the command's time. The graph with the parameter files' own real-time
watchdogs is in tests/test_realtime_profile.py, the safety reactions in tests/test_faults.py.
The probe is the graph probe's Collector (exo_bringup.graph_probe: serialized messages, decoded when a
test looks at them)."""
import os
import time

import numpy as np
import pytest

from scipy.interpolate import BPoly

from exo_common import contract
from exo_model import params as model_params
from exo_model.knee_linkage import KneeLinkage
from rig import JOINTS, RATE_HZ, TRACKING_RMS_DEG, stamp_s, tracking_rms_deg, walking_graph

REFERENCE_HZ = float(model_params.load()["model_node"]["publish_rate_hz"])   # chunks, 50 Hz


@pytest.fixture(scope="module")
def walking(tmp_path_factory):
    with walking_graph(tmp_path_factory.mktemp("graph"), 60 + os.getpid() % 30) as (graph, p):
        yield graph, p


def test_topic_types(walking):
    _, p = walking
    types = dict(p.node.get_topic_names_and_types())
    assert types[contract.resolve(contract.REFERENCE)] == ["trajectory_msgs/msg/JointTrajectory"]
    assert types[contract.resolve(contract.MOTOR_COMMANDS)] == ["sensor_msgs/msg/JointState"]
    assert types[contract.resolve(contract.MOTOR_STATES)] == ["sensor_msgs/msg/JointState"]
    assert types[contract.resolve(contract.JOINT_STATES)] == ["sensor_msgs/msg/JointState"]
    assert types[contract.resolve(contract.GAIT_STATE)] == ["std_msgs/msg/Float64MultiArray"]
    assert types[contract.DIAGNOSTICS] == ["diagnostic_msgs/msg/DiagnosticArray"]


def test_rates_are_at_least_95_percent_of_nominal(walking):
    """Counted by the publishers' header stamps within a 10 s window (this VM stalls whole
    processes for up to ~0.3 s now and then), after the probe has drained
    its queues (reliable, depth 1000): what went over the wire, not how fast this probe reads."""
    _, p = walking
    t0 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(10.0)
    t1 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(1.5)
    for name, key, nominal in ((contract.REFERENCE, "ref", REFERENCE_HZ), (contract.MOTOR_COMMANDS, "cmd", RATE_HZ),
                               (contract.MOTOR_STATES, "ms", RATE_HZ), (contract.JOINT_STATES, "js", RATE_HZ)):
        stamps = [stamp_s(m.header) for _, m in p.messages(key)]
        n = sum(1 for s in stamps if t0 <= s < t1)
        bus = {kv.key: kv.value for kv in p.diag[contract.driver_bus_status("exo")].values}
        ctl = {kv.key: kv.value for kv in p.diag[contract.CONTROLLER_STATUS].values}
        assert n / (t1 - t0) >= 0.95 * nominal, (f"{contract.resolve(name)} at {n / (t1 - t0):.0f} Hz", bus, ctl)


def test_tracking_after_the_ramp_in(walking):
    _, p = walking
    time.sleep(3.0)
    rms = tracking_rms_deg(p, time.time() - 2.8)
    assert np.all(rms < TRACKING_RMS_DEG), (dict(zip(JOINTS, rms.round(2))), p.diag[contract.CONTROLLER_STATUS].message)
    assert p.controller() == "WALKING"


def chunk_knees(m):
    """(stamp s, first and last point s from it, piecewise quintic of the two knee angles over the
    time from the stamp) of one /exo/reference chunk, built
    with scipy's BPoly from the points' positions, velocities and accelerations -- independently of
    the controller's sampler (exo_control.trajectory)."""
    t0 = stamp_s(m.header)
    t = np.array([pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9 for pt in m.points])
    k = [JOINTS.index("left_knee"), JOINTS.index("right_knee")]
    # per point: (value, first, second derivative) x the two knees
    y = [np.array([[pt.positions[i] for i in k], [pt.velocities[i] for i in k], [pt.accelerations[i] for i in k]])
         for pt in m.points]
    return t0, t[0], t[-1], BPoly.from_derivatives(t, y, orders=5)   # in s from t0: no epoch-sized knots


def test_knee_motor_command_is_the_linkage_map_of_the_knee_reference(walking):
    """Each knee position command is the linkage map of the knee reference at the command's stamp (the
    SYNC time of the motor states it was computed from), clipped to the assist range."""
    _, p = walking
    lk = KneeLinkage.default()
    cmds = p.messages("cmd")[-400:]
    refs = [m for _, m in p.messages("ref")[-60:] if len(m.points) > 1]
    chunks = [chunk_knees(m) for m in refs]
    matched, bad = 0, []
    for received, c in cmds:
        t = stamp_s(c.header)
        covering = [(t0, f) for t0, a, b, f in chunks if a <= t - t0 <= b]
        if not covering:
            continue
        t0, f = covering[-1]
        want = lk.motor_angle(np.clip(f(t - t0), np.deg2rad(-68), 0.0))
        got = np.array([c.position[1], c.position[3]])
        if np.abs(want - got).max() < 1e-5:
            matched += 1
        else:
            bad.append((t, list(np.round(c.effort, 2)), got, want))
    assert not bad and matched > 100, (matched, len(bad), bad[:5])
