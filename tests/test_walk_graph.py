"""The full node graph as separate processes (model, controller, CAN driver with emulated modules on
python-can's virtual bus), in its own ROS domain, checked on the wire: topic types and rates,
tracking after the ramp-in, the knee motor command = linkage map of the knee reference, and the
safety reactions (estop, NaN reference, limit violation, driver fault, reference stream lost).
The probe is the demo's Collector (serialized messages, decoded when a test looks at them)."""
import math
import os
import time

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_bringup.bringup import Graph, node_commands, ros_env
from exo_bringup.demo import Collector, stamp_s
from exo_model.knee_linkage import KneeLinkage

JOINTS = ["left_hip", "left_knee", "right_hip", "right_knee"]
MOTORS = [j + "_motor" for j in JOINTS]
TRACKING_RMS_DEG = 8.0   # documented bound after the ramp-in (README): host stalls of this VM included
# The parameter files' 500 Hz where the machine has the cores for it. Four Python processes at
# 500 Hz plus this probe need ~2.3 CPUs (measured: driver with in-process emulator 0.7, controller
# 0.45, model 0.2, probe 0.15, plus python-can's virtual bus copying every frame): on a 2-core
# machine the graph under test runs at 250 Hz (the demo and benchmarks/control_loop.py run 500 Hz).
RATE_HZ = float(os.environ.get("EXO_TEST_RATE_HZ", 500.0 if (os.cpu_count() or 1) >= 4 else 250.0))


class Probe(Collector):
    def __init__(self):
        super().__init__(JOINTS, "walk_probe")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.fake_ref = self.node.create_publisher(JointTrajectory, "/exo/reference", qos)
        self.fake_state = self.node.create_publisher(JointState, "/exo/motor_states", qos)

    def controller(self):
        return self.value("exo_control: controller", "state")

    def last_command(self):
        return self.messages("cmd")[-1][1]


def wait(pred, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if pred():
                return
        except (KeyError, IndexError, TypeError):
            pass
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def walking(tmp_path_factory):
    env = ros_env(domain=60 + os.getpid() % 30)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    log = tmp_path_factory.mktemp("graph")
    graph = Graph(node_commands("virtual", 0.8, rate_hz=RATE_HZ), env, log)
    rclpy.init()
    p = Probe()
    try:
        wait(lambda: all(p.diag[f"exo_can_driver: {m}"].message == "OPERATION ENABLED" for m in MOTORS), 60,
             "the modules to be enabled")
        wait(lambda: p.received("ref") > 20 and p.received("js") > 20, 20, "references and joint states")
        assert p.call(SetBool, "/exo/enable", SetBool.Request(data=True)).success
        p.call(Trigger, "/model_node/start", Trigger.Request())
        wait(lambda: p.gait[-1][1][4] >= 1.0, 20, "the ramp-in")
        yield graph, p
    finally:
        p.close()
        rclpy.shutdown()
        graph.stop()
        for f in sorted(log.glob("*.log")):
            print(f"--- {f.name}\n{f.read_text()[-2000:]}")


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


def _ref_msg(positions):
    pt = JointTrajectoryPoint(positions=positions, velocities=[0.0] * 4, effort=[0.0] * 4)
    return JointTrajectory(joint_names=JOINTS, points=[pt])


def _zero_torque_soon(p):
    wait(lambda: all(abs(e) < 1e-9 for e in p.last_command().effort), 2.0, "zero-torque commands")


def _reenable(p):
    wait(lambda: p.call(Trigger, "/exo/reset", Trigger.Request()).success, 5, "reset")
    assert p.call(SetBool, "/exo/enable", SetBool.Request(data=True)).success
    wait(lambda: p.controller() in ("WALKING", "STANDING"), 3, "re-enabled")


def test_safety_reactions(walking):
    graph, p = walking
    # estop: ESTOP, zero torque, latched until reset
    assert p.call(Trigger, "/exo/estop", Trigger.Request()).success
    wait(lambda: p.controller() == "ESTOP", 3, "ESTOP")
    _zero_torque_soon(p)
    assert not p.call(SetBool, "/exo/enable", SetBool.Request(data=True)).success
    _reenable(p)
    # a NaN reference
    for _ in range(5):
        p.fake_ref.publish(_ref_msg([math.nan, 0.0, 0.0, 0.0]))
        time.sleep(0.01)
    wait(lambda: p.controller() == "FAULT", 3, "FAULT on NaN")
    assert "NaN" in p.diag["exo_control: controller"].message
    _zero_torque_soon(p)
    _reenable(p)
    # a limit violation (a motor state reporting the knee beyond its hard stop)
    lk = KneeLinkage.default()
    beyond = JointState(name=MOTORS, position=[0.0, float(lk.motor_angle(np.deg2rad(-100))), 0.0, 0.0],
                        velocity=[0.0] * 4, effort=[0.0] * 4)
    end = time.monotonic() + 3
    while p.controller() != "FAULT" and time.monotonic() < end:   # a knee that stays beyond its stop
        p.fake_state.publish(beyond)
        time.sleep(0.002)
    wait(lambda: p.controller() == "FAULT", 1, "FAULT on a limit violation")
    assert "motion range" in p.diag["exo_control: controller"].message
    _reenable(p)
    # a driver fault (EMCY from an emulated module)
    cli = p.node.create_client(SetParameters, "/can_driver/set_parameters")
    assert cli.wait_for_service(timeout_sec=5)
    req = SetParameters.Request(parameters=[Parameter(name="inject", value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value="left_knee_motor:overcurrent"))])
    cli.call_async(req)
    wait(lambda: p.controller() == "FAULT", 5, "FAULT on a driver fault")
    assert "driver fault" in p.diag["exo_control: controller"].message
    _zero_torque_soon(p)
    assert p.call(Trigger, "/can_driver/recover", Trigger.Request()).success
    _reenable(p)
    # the reference stream stops (model node killed)
    graph.procs["model_node"][0].kill()
    wait(lambda: p.controller() == "FAULT", 3, "FAULT on a lost reference")
    assert "reference stream stale" in p.diag["exo_control: controller"].message
    _zero_torque_soon(p)
