"""Helpers of the HIL tests: start the driver and emulator nodes as processes over vcan0, isolated
in their own ROS domain and in the graph's namespace (exo_common.contract), and talk to them from
the test through a ROS node in that namespace."""
from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_bringup.bringup import BIN, ros_args, ros_env
from exo_bringup.bringup import have_vcan as vcan_available  # noqa: F401 - conftest's
from exo_bringup.bringup import Graph as Processes
from exo_can_driver import config as can_config
from exo_can_driver import realtime
from exo_common import contract, profile
from exo_common.polling import poll_until
from exo_common.ros_io import ServiceError, call_service

UML = bool(os.environ.get("UML_GUEST"))
# The pair (driver and emulator, no controller, no model) is not the whole graph, so not the whole
# graph's guest profile: natively and in the guest it keeps the simulation profile's watchdogs
# (a slow guest: the guest's, PAIR below), whose host-heartbeat / RPDO timeout test_faults_hil
# measures the modules' reaction against (HB_TIMEOUT_S); in the guest it takes the guest profile's scheduling (realtime.*: the driver at
# normal priority, the emulated modules share its one CPU).
GUEST_REALTIME = profile.load("guest").parameters("can_driver_node", only=realtime.PARAMETERS) if UML else {}


def syscall_us(n: int = 20000) -> float:
    """What one system call costs here (us, a getppid loop). In the UML guest each is a ptrace round
    trip through the host, whose context switches differ by machine: 6 us where the guest's rates
    below were set, 26 us on a host with 4.7 us context switches (2026-12-20), where the pair
    alone saturated the guest's CPU at 100 Hz and sent 52 % of its SYNCs."""
    t = time.perf_counter()
    for _ in range(n):
        os.getppid()
    return (time.perf_counter() - t) / n * 1e6


GUEST_SYSCALL_US = syscall_us() if UML else 0.0
SLOW_GUEST = GUEST_SYSCALL_US > 12.0   # a guest this slow gets the rates of the slow host
# The pair's own rate: in the guest three Python processes (two and this test) cannot hold 500 Hz
# (measured: ~310 Hz with the CPU saturated), so 250 Hz there (the whole graph's guest profile runs
# 50 Hz); natively the parameter file's. A slow guest (above): 25 Hz (measured there: at 100 Hz the
# pair sent 52 % of its SYNCs, at 50 Hz the cycle stalled past the modules' 0.4 s RPDO watchdog).
GUEST_PAIR_PERIOD_S = 0.04 if SLOW_GUEST else 0.004
# and its watchdogs: a slow guest stalled the pair past the 0.4 s RPDO watchdog at 25 Hz too (right
# after the enable, all four modules): there the pair takes the whole graph's guest watchdogs (2-2.4 s)
PAIR = profile.load("guest" if SLOW_GUEST else "simulation")
HB_TIMEOUT_S = PAIR.parameters("module_emulator")["heartbeat_timeout_s"]
RATE_HZ = 1.0 / float(os.environ.get("EXO_HIL_SYNC_PERIOD") or
                      (GUEST_PAIR_PERIOD_S if UML else can_config.load().sync_period_s))
# Over the profile, for this test rig: the test itself is the driver's commander (a Python loop
# publishing every 10 ms, on the guest's one busy CPU), so a command's age is this process's
# latency, not one bus cycle: 0.5 s; and a CiA 402 state walk in the busy one-CPU guest took over
# the 1 s the driver gives it (CI): 3 s
RIG = {"stale_command_s": 0.5, "state_change_timeout_s": 3.0}
EMULATOR_ARGS = profile.ros_args(PAIR.parameters("module_emulator", RATE_HZ))
DRIVER_ARGS = profile.ros_args({**PAIR.parameters("can_driver_node", RATE_HZ), **RIG, **GUEST_REALTIME})


class Graph:
    """Emulator + driver processes (exo_bringup's Graph) and a test node in ROS domain ``domain``."""

    def __init__(self, domain: int, emulator_args=(), driver_args=(), log_dir: Path | None = None):
        self.env = {**ros_env(), "ROS_DOMAIN_ID": str(domain)}
        self.log_dir = log_dir or Path("/tmp")
        self.processes = Processes({   # in this order: the modules are up before the driver resets them
            "module_emulator": [str(BIN / "module_emulator"), *ros_args(), *EMULATOR_ARGS, *emulator_args],
            "can_driver_node": [str(BIN / "can_driver_node"), *ros_args(), *DRIVER_ARGS, *driver_args]},
            self.env, self.log_dir)
        self.procs = self.processes.procs
        os.environ.update({k: self.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        rclpy.init()
        self.node = rclpy.create_node("hil_test", namespace=contract.ros_namespace())
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.states: list[JointState] = []
        self.diag: dict[str, object] = {}
        self.node.create_subscription(JointState, contract.MOTOR_STATES, self.states.append, qos)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag, 10)
        self.cmd_pub = self.node.create_publisher(JointState, contract.MOTOR_COMMANDS, qos)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._spin = threading.Thread(target=self._run, daemon=True)
        self._spin.start()

    def _run(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg):
        for st in msg.status:
            self.diag[st.name] = st

    def diag_value(self, name: str, key: str):
        st = self.diag.get(name)
        if st is None:
            return None
        return {kv.key: kv.value for kv in st.values}.get(key)

    def call(self, service: str, timeout: float = 20.0) -> Trigger.Response:
        name = contract.private(contract.CAN_DRIVER, service)
        try:   # each try long enough for an init (NMT reset, SDO configuration) in the busy one-CPU
            # guest: a retry re-initialises the modules (found: a fault injected before it never came back)
            return call_service(self.node, Trigger, name, Trigger.Request(), timeout_s=timeout, attempt_s=15.0)
        except ServiceError as exc:
            raise AssertionError(f"{exc}; see {self.log_dir}/can_driver_node.log") from None

    def inject(self, module: str, kind: str, timeout: float = 10.0):
        """Make the emulator inject a fault into ``module`` now (its ``inject`` parameter)."""
        client = AsyncParameterClient(self.node, contract.MODULE_EMULATOR)   # in this node's namespace
        if not client.wait_for_services(timeout_sec=timeout):
            raise AssertionError(f"{contract.resolve(contract.MODULE_EMULATOR)} parameters not available; "
                                 f"see {self.log_dir}/module_emulator.log")
        fut = client.set_parameters([Parameter("inject", value=f"{module}:{kind}")])
        if not self.wait(fut.done, timeout) or not fut.result().results[0].successful:
            raise AssertionError(f"injecting {kind} into {module} failed: {fut.result() if fut.done() else 'no answer'}")

    def command(self, torques: dict, stamp_age: float = 0.0):
        """Publish a motor command: names and efforts (N m) from ``torques``, stamped now - stamp_age."""
        msg = JointState()
        t = self.node.get_clock().now().nanoseconds * 1e-9 - stamp_age
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
        msg.name = list(torques)
        msg.position = [0.0] * len(msg.name)
        msg.effort = [float(v) for v in torques.values()]
        self.cmd_pub.publish(msg)

    def latest(self, name: str, field: str = "position"):
        if not self.states:
            return None
        m = self.states[-1]
        return getattr(m, field)[list(m.name).index(name)]

    def wait(self, pred, timeout: float = 5.0, step: float = 0.02):
        """Poll ``pred`` until true or ``timeout`` s; a value not there yet (a diagnostic or state
        message that has not arrived) counts as false."""
        return poll_until(pred, timeout, step, not_yet=(KeyError, TypeError, ValueError, IndexError))

    def close(self):
        self._stop.set()
        self._spin.join(timeout=2)
        self.node.destroy_node()
        rclpy.shutdown()
        self.processes.stop()


STATES_TIMEOUT_S = 20.0
ALL = contract.MOTORS
ZERO = {n: 0.0 for n in ALL}


def boot(g):
    # as the driver's autostart does: not while its monitoring relay still starts (in the one-CPU
    # guest a relay starting starved the driver past its feedback timeout right after the enable)
    assert g.wait(lambda: g.diag_value(contract.DRIVER_LIFECYCLE_STATUS, "monitor_up") == "True", 120.0), \
        "the driver's monitoring relay is not up"
    r = g.call("init")
    assert r.success, r.message
    r = g.call("enable")
    assert r.success, r.message
    # the motor states come from the driver's monitoring relay, a participant of its own: its
    # discovery in the one-CPU guest can take seconds
    assert g.wait(lambda: len(g.states) > 10, timeout=STATES_TIMEOUT_S), "no motor states after enable"
    # both processes' diagnostics have arrived (the checks below read them directly)
    assert g.wait(lambda: all(g.diag.get(emu(n)) is not None and g.diag.get(drv(n)) is not None for n in ALL)
                  and g.diag.get(BUS) is not None)


drv = contract.driver_status   # the driver's status of a module
BUS = contract.driver_bus_status("vcan0")   # the driver's status of the bus
emu = contract.emulator_status  # the emulator's own status of a module


def message(g, status_name):
    """Message of the latest diagnostic status of that name, None before the first one arrived."""
    st = g.diag.get(status_name)
    return None if st is None else st.message


def drv_state(g, module):
    """The driver's CiA 402 state of ``module`` (its status message adds warnings to it)."""
    return g.diag_value(drv(module), "cia402")


@contextlib.contextmanager
def holding(g, torques: dict):
    """Keep commanding ``torques`` every 10 ms while inside (the host side stays alive)."""
    stop = threading.Event()

    def hold():
        while not stop.is_set():
            g.command({**ZERO, **torques})
            time.sleep(0.01)
    holder = threading.Thread(target=hold, daemon=True)
    holder.start()
    try:
        yield
    finally:
        stop.set()
        holder.join(timeout=2)
