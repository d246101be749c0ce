"""The full node graph as separate processes (model, controller, CAN driver with emulated modules on
python-can's virtual bus), in its own ROS domain, checked on the wire: topic types and rates,
tracking after the ramp-in, and the knee motor command = linkage map of the knee reference. The
safety reactions are in tests/test_faults.py.
The probe is the demo's Collector (serialized messages, decoded when a test looks at them)."""
import os
import time

import numpy as np
import pytest

from exo_model.knee_linkage import KneeLinkage
from rig import JOINTS, RATE_HZ, TRACKING_RMS_DEG, stamp_s, walking_graph


@pytest.fixture(scope="module")
def walking(tmp_path_factory):
    with walking_graph(tmp_path_factory.mktemp("graph"), 60 + os.getpid() % 30) as (graph, p):
        yield graph, p


def test_topic_types(walking):
    _, p = walking
    types = dict(p.node.get_topic_names_and_types())
    assert types["/exo/reference"] == ["trajectory_msgs/msg/JointTrajectory"]
    assert types["/exo/motor_commands"] == ["sensor_msgs/msg/JointState"]
    assert types["/exo/motor_states"] == ["sensor_msgs/msg/JointState"]
    assert types["/joint_states"] == ["sensor_msgs/msg/JointState"]
    assert types["/exo/gait_state"] == ["std_msgs/msg/Float64MultiArray"]
    assert types["/diagnostics"] == ["diagnostic_msgs/msg/DiagnosticArray"]


def test_rates_are_at_least_95_percent_of_nominal(walking):
    """Counted by the publishers' header stamps within a 10 s window (this VM stalls whole
    processes for up to ~0.3 s now and then), after the probe has drained
    its queues (reliable, depth 1000): what went over the wire, not how fast this probe reads."""
    _, p = walking
    t0 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(10.0)
    t1 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(1.5)
    for name, key in (("/exo/reference", "ref"), ("/exo/motor_commands", "cmd"), ("/exo/motor_states", "ms")):
        stamps = [stamp_s(m.header) for _, m in p.messages(key)]
        n = sum(1 for s in stamps if t0 <= s < t1)
        bus = {kv.key: kv.value for kv in p.diag["exo_can_driver: bus exo"].values}
        ctl = {kv.key: kv.value for kv in p.diag["exo_control: controller"].values}
        assert n / (t1 - t0) >= 0.95 * RATE_HZ, (f"{name} at {n / (t1 - t0):.0f} Hz", bus, ctl)


def test_tracking_after_the_ramp_in(walking):
    _, p = walking
    time.sleep(3.0)
    now = time.time()
    js = [r for r in p.js if r[0] > now - 2.8]
    ref = p.ref
    ref_t = np.array([r[0] for r in ref])
    ref_q = np.array([r[1] for r in ref])
    t = np.array([r[0] for r in js])
    q = np.array([r[1] for r in js])
    err = np.rad2deg(q - np.stack([np.interp(t, ref_t, ref_q[:, i]) for i in range(4)], axis=1))
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < TRACKING_RMS_DEG), (dict(zip(JOINTS, rms.round(2))), p.diag["exo_control: controller"].message)
    assert p.controller() == "WALKING"


def test_knee_motor_command_is_the_linkage_map_of_the_knee_reference(walking):
    _, p = walking
    lk = KneeLinkage.default()
    cmds = p.messages("cmd")[-400:]   # before the references: each of these has its reference in them
    time.sleep(0.1)
    refs = p.ref[-500:]
    ref_t = np.array([r[0] for r in refs])
    ref_k = np.array([[r[1][1], r[1][3]] for r in refs])
    matched, bad = 0, []
    for received, c in cmds:
        # the reference the controller used was published before the command reached this probe
        # (give or take the two streams' own delivery delays to the probe)
        knees = ref_k[(ref_t <= received + 0.05) & (ref_t > received - 0.5)]
        if knees.size == 0:
            continue
        want = lk.motor_angle(np.clip(knees, np.deg2rad(-68), 0.0))
        got = np.array([c.position[1], c.position[3]])
        if np.min(np.abs(want - got).max(axis=1)) < 1e-5:
            matched += 1
        else:
            bad.append((received, stamp_s(c.header), list(np.round(c.effort, 2)), got, knees[-1]))
    assert not bad and matched > 100, (matched, len(bad), bad[:5])
