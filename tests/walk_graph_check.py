"""NOT YET PART OF THE SUITE (issue 4 in progress): on this 2-core VM the rate and tracking checks
pass only intermittently (rates measured 90-100 % of nominal, occasional overspeed faults after
host stalls), so the file is not collected by default. Run it explicitly:
    .venv/bin/python -m pytest tests/walk_graph_check.py

The full node graph as separate processes (model, controller, CAN driver with emulated modules on
python-can's virtual bus), in its own ROS domain, checked on the wire: topic types and rates,
tracking after the ramp-in, the knee motor command = linkage map of the knee reference, and the
safety reactions (estop, NaN reference, limit violation, driver fault, reference stream lost)."""
import math
import os
import threading
import time

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_bringup.bringup import Graph, node_commands, ros_env
from exo_model.knee_linkage import KneeLinkage

JOINTS = ["left_hip", "left_knee", "right_hip", "right_knee"]
MOTORS = [j + "_motor" for j in JOINTS]
TRACKING_RMS_DEG = 8.0   # documented bound after the ramp-in on this machine (README)
# This 2-core VM cannot carry the four Python processes at 500 Hz with this probe attached (it
# saturates; measured 457-474 Hz): the graph under test runs at a nominal 250 Hz. The demo and the
# benchmark run the parameter files' 500 Hz.
RATE_HZ = 250.0


def stamp(h):
    return h.stamp.sec + h.stamp.nanosec * 1e-9


class Probe:
    def __init__(self):
        self.node = rclpy.create_node("walk_probe")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.ref, self.cmd, self.ms, self.js, self.gait, self.diag = [], [], [], [], [], {}
        n = self.node
        n.create_subscription(JointTrajectory, "/exo/reference", lambda m: self.ref.append(
            (time.monotonic(), stamp(m.header), list(m.points[0].positions))), qos)
        n.create_subscription(JointState, "/exo/motor_commands", lambda m: self.cmd.append(
            (time.monotonic(), stamp(m.header), list(m.position), list(m.effort))), qos)
        n.create_subscription(JointState, "/exo/motor_states", lambda m: self.ms.append(stamp(m.header)), qos)
        n.create_subscription(JointState, "/joint_states", lambda m: self.js.append(
            (time.monotonic(), stamp(m.header), list(m.position))), qos)
        n.create_subscription(Float64MultiArray, "/exo/gait_state", lambda m: self.gait.append(list(m.data)), qos)
        from diagnostic_msgs.msg import DiagnosticArray
        n.create_subscription(DiagnosticArray, "/diagnostics",
                              lambda m: self.diag.update({s.name: s for s in m.status}), 100)
        self.fake_ref = n.create_publisher(JointTrajectory, "/exo/reference", qos)
        self.fake_state = n.create_publisher(JointState, "/exo/motor_states", qos)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(n)
        self._stop = threading.Event()
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _spin(self):
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def call(self, srv, name, req, timeout=20):
        cli = self.node.create_client(srv, name)
        assert cli.wait_for_service(timeout_sec=timeout), f"{name} missing"
        for _ in range(3):
            fut = cli.call_async(req)
            end = time.monotonic() + 5
            while not fut.done() and time.monotonic() < end:
                time.sleep(0.01)
            if fut.done():
                return fut.result()
        raise AssertionError(f"{name}: no answer")

    def controller(self):
        st = self.diag.get("exo_control: controller")
        return None if st is None else {kv.key: kv.value for kv in st.values}.get("state")

    def close(self):
        self._stop.set()
        self.th.join(2)
        self.node.destroy_node()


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
        wait(lambda: len(p.ref) > 20 and len(p.js) > 20, 20, "references and joint states")
        assert p.call(SetBool, "/exo/enable", SetBool.Request(data=True)).success
        p.call(Trigger, "/model_node/start", Trigger.Request())
        wait(lambda: p.gait[-1][4] >= 1.0, 20, "the ramp-in")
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
    """Counted by the publishers' header stamps within a 4 s window, after the probe has drained
    its queues (reliable, depth 1000): what went over the wire, not how fast this probe reads."""
    _, p = walking
    t0 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(4.0)
    t1 = p.node.get_clock().now().nanoseconds * 1e-9
    time.sleep(1.5)
    for name, stamps in (("/exo/reference", [r[1] for r in p.ref]), ("/exo/motor_commands", [r[1] for r in p.cmd]),
                         ("/exo/motor_states", list(p.ms))):
        n = sum(1 for s in stamps if t0 <= s < t1)
        bus = {kv.key: kv.value for kv in p.diag["exo_can_driver: bus exo"].values}
        ctl = {kv.key: kv.value for kv in p.diag["exo_control: controller"].values}
        assert n / (t1 - t0) >= 0.95 * RATE_HZ, (f"{name} at {n / (t1 - t0):.0f} Hz", bus, ctl)


def test_tracking_after_the_ramp_in(walking):
    _, p = walking
    time.sleep(3.0)
    now = time.monotonic()
    js = [r for r in p.js if r[0] > now - 2.8]
    ref_t = np.array([r[1] for r in p.ref])
    ref_q = np.array([r[2] for r in p.ref])
    t = np.array([r[1] for r in js])
    q = np.array([r[2] for r in js])
    err = np.rad2deg(q - np.stack([np.interp(t, ref_t, ref_q[:, i]) for i in range(4)], axis=1))
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < TRACKING_RMS_DEG), (dict(zip(JOINTS, rms.round(2))), p.diag["exo_control: controller"].message)
    assert p.controller() == "WALKING"


def test_knee_motor_command_is_the_linkage_map_of_the_knee_reference(walking):
    _, p = walking
    lk = KneeLinkage.default()
    refs = p.ref[-500:]
    ref_t = np.array([r[1] for r in refs])
    ref_k = np.array([[r[2][1], r[2][3]] for r in refs])
    matched = 0
    for c in p.cmd[-400:]:
        # the reference the controller used is one published shortly before its tick
        knees = ref_k[(ref_t <= c[1] + 1e-3) & (ref_t > c[1] - 0.2)]
        if knees.size == 0:
            continue
        want = lk.motor_angle(np.clip(knees, np.deg2rad(-68), 0.0))
        got = np.array([c[2][1], c[2][3]])
        assert np.min(np.abs(want - got).max(axis=1)) < 1e-5
        matched += 1
    assert matched > 100


def _ref_msg(positions):
    pt = JointTrajectoryPoint(positions=positions, velocities=[0.0] * 4, effort=[0.0] * 4)
    return JointTrajectory(joint_names=JOINTS, points=[pt])


def _zero_torque_soon(p):
    wait(lambda: all(abs(e) < 1e-9 for e in p.cmd[-1][3]), 2.0, "zero-torque commands")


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
    for _ in range(5):
        p.fake_state.publish(JointState(name=MOTORS, position=[0.0, float(lk.motor_angle(np.deg2rad(-100))), 0.0, 0.0],
                                        velocity=[0.0] * 4, effort=[0.0] * 4))
        time.sleep(0.005)
    wait(lambda: p.controller() == "FAULT", 3, "FAULT on a limit violation")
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
