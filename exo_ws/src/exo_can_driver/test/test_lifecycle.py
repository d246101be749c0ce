"""The driver node's lifecycle, driven through its lifecycle_msgs services as `ros2 lifecycle set`
and `ros2 lifecycle get` drive them (ChangeState with the transition id, GetState), and through
its Trigger services. The node runs in this process on python-can's virtual bus; the emulated
modules (exo_module_sim.emulator) are powered independently of the driver, as real ones: they
are there, pre-operational, before the driver configures and stay when it releases the bus.
ROS traffic stays in a private domain with localhost discovery."""
import itertools
import os
import threading
import time

import can
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_can_driver import cia402, config
from exo_can_driver.can_driver_node import CanDriverNode
from exo_common import contract, profile
from exo_common.diagnostics import ERROR, OK, WARN
from exo_common.polling import poll_until
from exo_module_sim.emulator import ModuleEmulator
from exo_module_sim.in_process import InProcessModules

# a domain of its own: bringup's graphs pick 1-100 at random, the HIL tests 40 up
DOMAIN = 200 + os.getpid() % 30
_channels = itertools.count()
# this VM stalls processes for up to ~170 ms: the simulation profile's driver timeouts, and a
# CiA 402 walk gets 3 s as in the HIL graph
TOLERANT = dict(profile.load("simulation").overrides["can_driver"], state_change_timeout_s=3.0)
# the pytest process is no real-time process: no SCHED_FIFO, no mlockall, CPython's GIL interval
NOT_REALTIME = {"realtime.priority": 0, "realtime.process_priority": 0, "realtime.mlockall": False}
LIFECYCLE = contract.DRIVER_LIFECYCLE_STATUS
NS = contract.ros_namespace()   # the node and the test client in the graph's namespace


def wait_for(pred, timeout=5.0):
    return poll_until(pred, timeout, step_s=0.01)


class Rig:
    """The driver node, a test node (the `ros2 lifecycle` side) and their executor thread."""

    def __init__(self, present=None, bus_source=None, **params):
        self.channel = f"exo-lifecycle-{os.getpid()}-{next(_channels)}"
        cfg_kw = dict(interface="virtual", channels=[self.channel], **TOLERANT)
        self.cfg = config.load(**{k: v for k, v in cfg_kw.items() if k != "state_change_timeout_s"})
        self.emu_bus = self.emu = None
        if bus_source is None:   # modules of their own on the channel, the driver opens its bus itself
            self.emu_bus = can.Bus(interface="virtual", channel=self.channel)
            self.emu = ModuleEmulator(self.emu_bus, self.cfg, module_names=present)
        self.spy = can.Bus(interface="virtual", channel=self.channel)   # sees every frame on the wire
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        overrides = [Parameter(k, value=v) for k, v in {**cfg_kw, **NOT_REALTIME, **params}.items()]
        self.node = CanDriverNode(bus_source=bus_source, context=self.ctx, parameter_overrides=overrides,
                                  namespace=NS)
        self.client = rclpy.create_node("lifecycle_test", context=self.ctx, namespace=NS)
        self.diag, self.diag_time, self.states = {}, {}, []
        self.client.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag, 10)
        self.client.create_subscription(JointState, contract.MOTOR_STATES, self.states.append, 100)
        # the lifecycle clients from the start, as `ros2 lifecycle` has them before its first call
        self._clients = {contract.private(contract.CAN_DRIVER, name): self.client.create_client(srv, contract.private(
            contract.CAN_DRIVER, name)) for name, srv in (("change_state", ChangeState), ("get_state", GetState),
                                                          ("get_available_transitions", GetAvailableTransitions))}
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self._stop = threading.Event()
        self._spin = threading.Thread(target=self._spin_until_closed, daemon=True)
        self._spin.start()

    def _spin_until_closed(self):
        # not executor.spin(): shutdown(timeout) destroys the executor's guard conditions even when
        # a callback (a transition) outlasts the timeout, and the spinning thread then raised on them
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg):
        for st in msg.status:
            self.diag[st.name], self.diag_time[st.name] = st, time.monotonic()

    def call(self, srv_type, name, request, timeout=20.0):
        cli = self._clients.get(name)
        if cli is None:
            cli = self._clients[name] = self.client.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=10.0):
            # what the graph held instead (a CI run once missed get_state right after error processing)
            held = sorted(n for n, _ in self.client.get_service_names_and_types() if contract.CAN_DRIVER in n)
            raise AssertionError(f"{name} not available within 10 s; the graph's {contract.CAN_DRIVER} services: "
                                 f"{held}; nodes {self.client.get_node_names_and_namespaces()}; "
                                 f"spin thread alive {self._spin.is_alive()}")
        fut = cli.call_async(request)
        assert wait_for(fut.done, timeout), f"{name}: no answer in {timeout} s"
        return fut.result()

    def change_state(self, transition_id) -> bool:
        """As `ros2 lifecycle set /exo/can_driver <label>`: ChangeState with the transition's id."""
        req = ChangeState.Request(transition=Transition(id=transition_id))
        return self.call(ChangeState, contract.private(contract.CAN_DRIVER, "change_state"), req).success

    def get_state(self) -> str:
        """As `ros2 lifecycle get /exo/can_driver`."""
        return self.call(GetState, contract.private(contract.CAN_DRIVER, "get_state"), GetState.Request()).current_state.label

    def transitions(self) -> set:
        """As `ros2 lifecycle list /exo/can_driver`: the labels of the transitions available now."""
        r = self.call(GetAvailableTransitions, contract.private(contract.CAN_DRIVER, "get_available_transitions"),
                      GetAvailableTransitions.Request())
        return {t.transition.label for t in r.available_transitions}

    def trigger(self, service) -> Trigger.Response:
        return self.call(Trigger, contract.private(contract.CAN_DRIVER, service), Trigger.Request())

    def lifecycle_status(self, after: float):
        """The first lifecycle status published after ``after`` (monotonic s), None if none came."""
        wait_for(lambda: self.diag_time.get(LIFECYCLE, -1.0) > after, 3.0)
        return self.diag.get(LIFECYCLE)

    def modules(self, key="state"):
        return {n: v[key] for n, v in self.emu.snapshot().items()}

    def syncs_on_wire(self, window=0.2) -> int:
        """SYNC frames (COB-ID 0x080) seen in the next ``window`` s."""
        while self.spy.recv(0) is not None:   # what came before
            pass
        n, end = 0, time.monotonic() + window
        while time.monotonic() < end:
            msg = self.spy.recv(0.01)
            n += msg is not None and msg.arbitration_id == 0x080
        return n

    def close(self):
        self._stop.set()
        self._spin.join(timeout=30.0)   # a transition in progress ends first (its walk is bounded)
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.client.destroy_node()
        rclpy.shutdown(context=self.ctx)
        if self.emu is not None:
            self.emu.close()
            self.emu_bus.shutdown()
        self.spy.shutdown()


@pytest.fixture
def rig_factory(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    made = []

    def make(**kw):
        made.append(Rig(**kw))
        return made[-1]
    yield make
    for r in made:
        r.close()


ALL = ("left_hip_motor", "left_knee_motor", "right_hip_motor", "right_knee_motor")


def test_the_transitions_boot_enable_disable_and_release_the_modules(rig_factory):
    g = rig_factory()
    # unconfigured: the buses closed, nothing sent; the modules wait pre-operational
    assert g.get_state() == "unconfigured"
    assert {"configure", "shutdown"} <= g.transitions() and "activate" not in g.transitions()
    assert g.node.driver is None and g.syncs_on_wire() == 0
    assert set(g.modules("nmt").values()) == {"PRE-OPERATIONAL"}
    st = g.lifecycle_status(0.0)
    assert st.level == bytes([WARN]) and st.message.startswith("unconfigured")
    # a transition this state does not have (a mistyped `ros2 lifecycle set`): refused, the node goes on
    assert not g.change_state(Transition.TRANSITION_ACTIVATE)
    assert g.get_state() == "unconfigured"

    # configure = boot: NMT reset, boot-up, SDO configuration, NMT start, the SYNC cycle; torque off
    t = time.monotonic()
    assert g.change_state(Transition.TRANSITION_CONFIGURE)
    assert g.get_state() == "inactive"
    assert all(s.cia402 == cia402.SWITCH_ON_DISABLED for s in g.node.driver.state.values())
    # the driver's NMT state of a module is its heartbeat's (every module_heartbeat_s)
    assert wait_for(lambda: all(s.nmt == "OPERATIONAL" for s in g.node.driver.state.values()), 1.0)
    assert set(g.modules("nmt").values()) == {"OPERATIONAL"}
    assert wait_for(lambda: g.syncs_on_wire() > 10, 2.0), g.syncs_on_wire()   # the cycle runs from the configure
    assert wait_for(lambda: len(g.states) > 10), "motor states are published while inactive"
    assert g.lifecycle_status(t).message.startswith("inactive")

    # activate = enable: every module OPERATION ENABLED; a torque command reaches the motors
    t = time.monotonic()
    assert g.change_state(Transition.TRANSITION_ACTIVATE)
    assert g.get_state() == "active"
    assert set(g.modules().values()) == {cia402.ENABLED}
    assert all(s.cia402 == cia402.ENABLED for s in g.node.driver.state.values())
    assert g.lifecycle_status(t).level == bytes([OK])
    g.node.driver.set_command("left_hip_motor", torque=20.0)   # valid until replaced
    assert wait_for(lambda: g.emu.snapshot()["left_hip_motor"]["torque_Nm"] > 15.0, 2.0)

    # deactivate = disable operation + shutdown: torque off, the modules stay configured (READY TO
    # SWITCH ON, operational: their states still read)
    assert g.change_state(Transition.TRANSITION_DEACTIVATE)
    assert g.get_state() == "inactive"
    assert set(g.modules().values()) == {cia402.READY}
    assert set(g.modules("nmt").values()) == {"OPERATIONAL"}
    assert wait_for(lambda: g.emu.snapshot()["left_hip_motor"]["torque_Nm"] == pytest.approx(0.0, abs=0.05), 1.0)

    # cleanup = release: cycle stopped, buses closed; configure can run again
    assert g.change_state(Transition.TRANSITION_CLEANUP)
    assert g.get_state() == "unconfigured"
    assert g.node.driver is None and g.syncs_on_wire() == 0
    assert g.change_state(Transition.TRANSITION_CONFIGURE)
    assert g.get_state() == "inactive"
    assert wait_for(lambda: all(s.nmt == "OPERATIONAL" for s in g.node.driver.state.values()), 1.0)
    assert g.change_state(Transition.TRANSITION_ACTIVATE)
    assert set(g.modules().values()) == {cia402.ENABLED}

    # shutdown from active: disabled first, then released -- so the modules' watchdogs find no
    # enabled drive to fault when the host heartbeat stops (a bare release leaves that to them)
    assert g.change_state(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert g.get_state() == "finalized"
    assert g.node.driver is None and g.syncs_on_wire() == 0
    time.sleep(2 * TOLERANT["heartbeat_timeout_s"])
    # the orderly stop: disable operation, shutdown, NMT pre-operational (no PDO, no fault)
    assert set(g.modules().values()) == {cia402.READY}
    assert {v["nmt"] for v in g.emu.snapshot().values()} == {"PRE-OPERATIONAL"}
    assert set(g.modules("error_code").values()) == {0}
    r = g.trigger("init")
    assert not r.success and "finalized" in r.message


def test_a_configure_that_fails_ends_unconfigured_with_the_reason(rig_factory):
    g = rig_factory(present=[n for n in ALL if n != "right_knee_motor"], boot_timeout_s=1.0)   # one not answering
    t = time.monotonic()
    assert not g.change_state(Transition.TRANSITION_CONFIGURE)
    assert g.get_state() == "unconfigured"
    assert g.node.driver is None and g.syncs_on_wire() == 0   # released again
    st = g.lifecycle_status(t)
    assert st.level == bytes([ERROR])
    assert "configure failed" in st.message and "right_knee_motor" in st.message and "no boot-up" in st.message
    values = {kv.key: kv.value for kv in st.values}
    assert values["state"] == "unconfigured" and "right_knee_motor" in values["last_failure"]
    # the module that failed: ERROR with why, though the driver released the buses
    knee = contract.driver_status("right_knee_motor")
    assert wait_for(lambda: knee in g.diag and g.diag[knee].level == bytes([ERROR]))
    assert g.diag[knee].message.startswith("no boot-up within 1.0 s after NMT reset"), g.diag[knee].message
    # the Trigger services say the same: ~/init fails with the reason, ~/enable is refused
    r = g.trigger("init")
    assert not r.success and "right_knee_motor" in r.message
    r = g.trigger("enable")
    assert not r.success and "configure first" in r.message
    assert g.get_state() == "unconfigured"


def test_the_trigger_services_drive_the_transitions_or_say_why_not(rig_factory):
    # the simulated walk's bus source: the emulated modules are made at each configure, removed at release
    source = InProcessModules()
    g = rig_factory(bus_source=source, emulate_modules=True)
    assert not source.modules.emulators
    r = g.trigger("recover")
    assert not r.success and "unconfigured" in r.message
    r = g.trigger("init")   # = configure
    assert r.success, r.message
    assert g.get_state() == "inactive" and len(source.modules.emulators) == 1
    r = g.trigger("recover")
    assert not r.success and "inactive" in r.message
    r = g.trigger("enable")   # = activate
    assert r.success, r.message
    assert g.get_state() == "active"
    assert set(v["state"] for v in source.modules.emulators[0][1].snapshot().values()) == {cia402.ENABLED}
    r = g.trigger("init")
    assert not r.success and "~/disable first" in r.message and g.get_state() == "active"
    r = g.trigger("recover")
    assert r.success, r.message
    r = g.trigger("halt")
    assert r.success, r.message
    assert wait_for(lambda: set(s.cia402 for s in g.node.driver.state.values()) == {cia402.QUICK_STOP}, 2.0)
    r = g.trigger("enable")   # active: the walk again, out of the quick stop
    assert r.success, r.message
    assert set(s.cia402 for s in g.node.driver.state.values()) == {cia402.ENABLED}
    r = g.trigger("disable")   # = deactivate
    assert r.success, r.message
    assert g.get_state() == "inactive"
    first = source.modules.emulators[0][1]
    r = g.trigger("init")   # inactive: cleanup + configure, the modules booted anew
    assert r.success, r.message
    assert g.get_state() == "inactive"
    assert len(source.modules.emulators) == 1 and source.modules.emulators[0][1] is not first
    assert g.change_state(Transition.TRANSITION_CLEANUP)
    assert not source.modules.emulators and g.node.driver is None


def test_an_error_in_a_transition_halts_and_releases(rig_factory, monkeypatch):
    g = rig_factory()
    assert g.change_state(Transition.TRANSITION_CONFIGURE)
    enable = g.node.driver.enable

    def enable_then_bug(timeout):
        enable(timeout)
        raise KeyError("a bug after the walk")
    monkeypatch.setattr(g.node.driver, "enable", enable_then_bug)
    t = time.monotonic()
    assert not g.change_state(Transition.TRANSITION_ACTIVATE)
    # error processing: the enabled modules quick-stopped (zero torque), then the release's orderly
    # stop: disable voltage (quick stop active may hold power) and NMT pre-operational, buses released
    assert g.get_state() == "unconfigured"
    assert g.node.driver is None and g.syncs_on_wire() == 0
    assert set(g.modules().values()) == {cia402.SWITCH_ON_DISABLED}
    assert set(g.modules("nmt").values()) == {"PRE-OPERATIONAL"}
    assert all(v["torque_Nm"] == pytest.approx(0.0, abs=0.05) for v in g.emu.snapshot().values())
    st = g.lifecycle_status(t)
    assert st.level == bytes([ERROR]) and "KeyError" in st.message
