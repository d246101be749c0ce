"""The full node graph walking, for the cross-package tests: model, controller, CAN driver with the
emulated modules in its process (python-can virtual bus), optionally the recorder, in their own
ROS domain, and a probe (the demo's Collector) that also publishes fakes and sets parameters."""
from __future__ import annotations

import contextlib
import os
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from exo_bringup.bringup import BIN, Graph, node_commands, ros_env
from exo_bringup.demo import Collector, stamp_s, start_walking

JOINTS = ["left_hip", "left_knee", "right_hip", "right_knee"]
MOTORS = [j + "_motor" for j in JOINTS]
# The parameter files' 500 Hz where the machine has the cores for it. Four Python processes at
# 500 Hz plus this probe need ~2.3 CPUs (measured: driver with in-process emulator 0.7, controller
# 0.45, model 0.2, probe 0.15, plus python-can's virtual bus copying every frame): on a 2-core
# machine the graph under test runs at 250 Hz (the demo and benchmarks/control_loop.py run 500 Hz).
RATE_HZ = float(os.environ.get("EXO_TEST_RATE_HZ", 500.0 if (os.cpu_count() or 1) >= 4 else 250.0))


class Probe(Collector):
    def __init__(self, name: str = "walk_probe"):
        super().__init__(JOINTS, name)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.fake_ref = self.node.create_publisher(JointTrajectory, "/exo/reference", qos)
        self.fake_cmd = self.node.create_publisher(JointState, "/exo/motor_commands", qos)

    def controller(self):
        return self.value("exo_control: controller", "state")

    def module_torques_since(self, t: float):
        """(stamp s, module torques N m) of /exo/motor_states stamped after ``t`` (time.time()): the
        driver's stamp, so a reaction time measured with it does not include this probe's latency."""
        return [(s, list(m.effort)) for s, m in ((stamp_s(m.header), m) for _, m in self.messages("ms")) if s > t]

    def set_parameter(self, node: str, name: str, value: str):
        cli = self.node.create_client(SetParameters, f"/{node}/set_parameters")
        if not cli.wait_for_service(timeout_sec=5):
            raise AssertionError(f"/{node}/set_parameters not available")
        req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=value))])
        fut = cli.call_async(req)
        end = time.monotonic() + 5
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        if not fut.done() or not fut.result().results[0].successful:
            raise AssertionError(f"setting {name}:={value} on {node} failed: {fut.result() if fut.done() else 'no answer'}")


def wait(pred, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if pred():
                return
        except (KeyError, IndexError, TypeError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def zero_torque_after(p: Probe, t: float, timeout: float = 3.0, tol: float = 2.0, exclude=()) -> float:
    """Seconds from ``t`` (time.time()) to the first of 3 consecutive /exo/motor_states in which
    every module's measured torque is within ``tol`` N m of zero: the modules' own report, not a
    command. The emulated torque sensors have noise of 0.2 % of max torque (0.36 N m RMS for a knee),
    so 2 N m is zero; walking needs 5-40 N m. ``exclude``: modules whose report is known to be frozen
    (a module that stopped its TPDOs)."""
    keep = [i for i, m in enumerate(MOTORS) if m not in exclude]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msgs = p.module_torques_since(t)
        zero = [all(abs(eff[i]) < tol for i in keep) for _, eff in msgs]
        for k in range(len(msgs) - 2):
            if zero[k] and zero[k + 1] and zero[k + 2]:
                return msgs[k][0] - t
        time.sleep(0.05)
    raise AssertionError(f"module torques not at zero within {timeout} s: {p.module_torques_since(t)[-3:]}")


@contextlib.contextmanager
def walking_graph(log_dir, domain: int, extra: dict | None = None, record_to=None):
    """The graph walking at RATE_HZ (after the ramp-in) and its probe; stopped on exit (logs printed)."""
    env = ros_env(domain=domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    cmds = node_commands("virtual", 0.8, extra, rate_hz=RATE_HZ)
    if record_to is not None:
        cmds["recorder"] = [str(BIN / "recorder"), "--ros-args", "-p", f"output:={record_to}",
                            "-p", "flush_period_s:=0.2"]
    graph = Graph(cmds, env, log_dir)
    rclpy.init()
    p = Probe()
    try:
        start_walking(p, graph, record=record_to is not None)
        yield graph, p
    finally:
        p.close()
        rclpy.shutdown()
        graph.stop()
        for f in sorted(log_dir.glob("*.log")):
            print(f"--- {f.name}\n{f.read_text()[-2000:]}")


__all__ = ["JOINTS", "MOTORS", "RATE_HZ", "Probe", "wait", "walking_graph", "zero_torque_after", "stamp_s"]
