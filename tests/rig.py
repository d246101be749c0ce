"""The full node graph walking, for the cross-package tests: model, controller, CAN driver with the
emulated modules in its process (python-can virtual bus), optionally the recorder, in their own
ROS domain, with the simulation graph profile (exo_common.profile), and a probe (the graph probe,
exo_bringup.graph_probe) that also publishes fakes and sets parameters."""
from __future__ import annotations

import contextlib
import os

import numpy as np
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from exo_bringup.bringup import BIN, Graph, effective_rate_hz, node_commands, ros_args, ros_env
from exo_bringup.demo import TRACKING_BOUND_DEG
from exo_bringup.graph_probe import Collector, reference_points, start_walking
from exo_common import contract, profile
from exo_common.polling import poll_until
from exo_common.profile import load as load_profile
from exo_common.ros_io import ServiceError, call_service
from exo_common.stamps import stamp_s

JOINTS = list(contract.JOINTS)
MOTORS = list(contract.MOTORS)
PROFILE = profile.load("simulation")   # the graph's timeouts and rate on this VM, as the demo's
# The parameter files' 500 Hz where the machine has the cores for it, else 250 Hz (the profile's)
RATE_HZ = float(os.environ.get("EXO_TEST_RATE_HZ", effective_rate_hz(profile=PROFILE.name)))
TRACKING_RMS_DEG = TRACKING_BOUND_DEG   # the demo's bound of the walk after the ramp-in (docs/testing.md)


class Probe(Collector):
    def __init__(self, name: str = "walk_probe"):
        super().__init__(JOINTS, name)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.fake_ref = self.node.create_publisher(JointTrajectory, contract.REFERENCE, qos)
        self.fake_cmd = self.node.create_publisher(JointState, contract.MOTOR_COMMANDS, qos)

    def controller(self):
        return self.value(contract.CONTROLLER_STATUS, "state")

    def module_torques_since(self, t: float):
        """(stamp s, module torques N m) of /exo/motor_states stamped after ``t`` (time.time()): the
        driver's stamp, so a reaction time measured with it does not include this probe's latency."""
        return self.since("ms", t, lambda m: list(m.effort))

    def since(self, key: str, t: float, value):
        """(stamp s, value(message)) of the ``key`` messages stamped after ``t``, oldest first;
        unstamped ones (the tests' fakes) left out. Read from the newest back (receive order is
        stamp order within ~1 ms): tests poll this, and a scan of the whole walk (~30,000 messages
        each 50 ms) took a share of the CPU under test."""
        out = []
        for _, m in reversed(self.messages(key)):
            s = stamp_s(m.header)
            if s <= 0:
                continue
            if s <= t - 1.0:
                break
            if s > t:
                out.append((s, value(m)))
        return out[::-1]

    def reference_since(self, t: float):
        """(s since the epoch, joint positions) of the points of the /exo/reference chunks stamped
        after ``t``, in time order (where chunks overlap, the newer one's point)."""
        return reference_points((m for _, m in self.since("ref", t, lambda m: m)), len(JOINTS))

    def largest_state_gap(self, t0: float, t1: float) -> float:
        """Longest time (s) between two consecutive /exo/motor_states stamps within [t0, t1]: ~1/RATE_HZ
        normally; much more means the driver's process (bus cycle and in-process modules) was stalled."""
        s = [t for t, _ in self.module_torques_since(t0) if t <= t1]
        return float(max(np.diff([t0, *s, t1]))) if s else t1 - t0

    def set_parameter(self, node: str, name: str, value: str):
        req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=value))])
        try:   # one call (an injection must not be repeated)
            r = call_service(self.node, SetParameters, contract.private(node, "set_parameters"), req,
                             timeout_s=5, attempt_s=5)   # the node's, in the graph's namespace
        except ServiceError as exc:
            raise AssertionError(f"setting {name}:={value} on {node} failed: {exc}") from None
        if not r.results[0].successful:
            raise AssertionError(f"setting {name}:={value} on {node} failed: {r}")


def wait(pred, timeout, what):
    """Until ``pred()``; a value not there yet (KeyError, IndexError, TypeError) counts as false."""
    if not poll_until(pred, timeout, step_s=0.02, not_yet=(KeyError, IndexError, TypeError)):
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def zero_torque_after(p: Probe, t: float, timeout: float = 3.0, tol: float = 2.0, exclude=()) -> float:
    """Seconds from ``t`` (time.time()) to the first of 3 consecutive /exo/motor_states in which
    every module's measured torque is within ``tol`` N m of zero: the modules' own report, not a
    command. The emulated torque sensors have noise of 0.2 % of max torque (0.36 N m RMS for a knee),
    so 2 N m is zero; walking needs 5-40 N m. ``exclude``: modules whose report is known to be frozen
    (a module that stopped its TPDOs)."""
    keep = [i for i, m in enumerate(MOTORS) if m not in exclude]
    found = []   # the seconds, once seen

    def at_zero() -> bool:
        msgs = p.module_torques_since(t)
        zero = [all(abs(eff[i]) < tol for i in keep) for _, eff in msgs]
        found[:] = [msgs[k][0] - t for k in range(len(msgs) - 2) if zero[k] and zero[k + 1] and zero[k + 2]][:1]
        return bool(found)
    if poll_until(at_zero, timeout, step_s=0.05):
        return found[0]
    raise AssertionError(f"module torques not at zero within {timeout} s: {p.module_torques_since(t)[-3:]}")


@contextlib.contextmanager
def walking_graph(log_dir, domain: int, extra: dict | None = None, record_to=None, can_log=None,
                  panel: dict | None = None, profile: str | None = None):
    """The graph walking at RATE_HZ (after the ramp-in) and its probe; stopped on exit (logs printed).
    ``record_to``: a recorder's bag directory; ``can_log``: the driver's candump log file;
    ``panel``: the operator panel's parameters (exo_panel: port, token_file ...); ``profile``:
    another graph profile, at its own rate (default: PROFILE at RATE_HZ)."""
    env = ros_env(domain=domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    cmds = node_commands("virtual", 0.8, extra, profile=profile or PROFILE.name,
                         rate_hz=None if profile else RATE_HZ)
    if can_log is not None:
        cmds["control_process"] += ["-p", f"can_log:={can_log}"]
    if record_to is not None:
        cmds["recorder"] = [str(BIN / "recorder"), *ros_args(), "-p", f"output:={record_to}",
                            "-p", "flush_period_s:=0.2"]
    if panel is not None:
        cmds["exo_panel"] = [str(BIN / "exo_panel"), *ros_args(), *(a for k, v in panel.items() for a in ("-p", f"{k}:={v}"))]
    graph = Graph(cmds, env, log_dir)
    rclpy.init()
    p = Probe()
    try:
        start_walking(p, graph, record=record_to is not None,
                      start_timeout_s=load_profile(profile or PROFILE.name).start_timeout_s)
        yield graph, p
    finally:
        p.close()
        rclpy.shutdown()
        graph.stop()
        for f in sorted(log_dir.glob("*.log")):
            print(f"--- {f.name}\n{f.read_text()[-2000:]}")


def tracking_rms_deg(p: Probe, since: float) -> np.ndarray:
    """RMS (deg, JOINTS order) of the joint states received after ``since`` (s since the epoch)
    against the reference points, interpolated at the joint states' stamps."""
    js = [r for r in p.js if r[0] > since]
    ref = p.ref   # decoded at each look: once, after the joint states (so it covers them all)
    ref_t = np.array([r[0] for r in ref])
    ref_q = np.array([r[1] for r in ref])
    t = np.array([r[0] for r in js])
    q = np.array([r[1] for r in js])
    err = np.rad2deg(q - np.stack([np.interp(t, ref_t, ref_q[:, i]) for i in range(len(JOINTS))], axis=1))
    return np.sqrt(np.mean(err**2, axis=0))


__all__ = ["JOINTS", "MOTORS", "PROFILE", "RATE_HZ", "Probe", "wait", "walking_graph", "zero_torque_after", "stamp_s", "tracking_rms_deg"]
