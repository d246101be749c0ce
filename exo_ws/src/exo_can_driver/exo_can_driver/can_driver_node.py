"""ROS 2 shell of the CAN driver: a managed (lifecycle) node; parameters, topics, services and
timers wired to driver.CanDriver.

Lifecycle (rclpy.lifecycle; ``ros2 lifecycle set/get /exo/can_driver ...``; lifecycle.py has what
each state means on the bus): configure = boot (open the buses, NMT reset, boot-up, SDO
configuration, NMT start, the SYNC cycle), activate = enable (CiA 402 walk to OPERATION
ENABLED), deactivate = disable (torque off, modules stay configured), cleanup = release (cycle
stopped, buses closed), shutdown = disable if active, release; error processing = halt (quick
stop, zero torque), release. A transition that fails logs its reason and shows it on
/diagnostics (status "exo_can_driver: lifecycle", ERROR) and leaves the state where it was
(a failed configure: unconfigured, buses closed). ``autostart:=true`` configures and activates
at start (retried, as before). Destroying the node (Ctrl-C) releases without the disable walk:
the modules' own watchdogs stop the motors, as when the driver dies.

Topics and services are the graph's contract (exo_common.contract), relative names that resolve in
the node's namespace (the graph's: /exo). Topics: publishes /exo/motor_states (sensor_msgs/JointState, motor side: names
<leg>_<joint>_motor, position rad, velocity rad/s, effort N m; one message per SYNC cycle, stamped
with the SYNC's time, the instant the modules sampled) and /diagnostics
(diagnostic_msgs/DiagnosticArray, 2 Hz). The cycle thread never publishes: it fills each cycle's
record for the monitoring relay, a process of its own (node can_driver_monitor, exo_common.
monitor_relay: no lock shared with rclpy or DDS, not even the GIL; records the relay lost are counted).

Composed with the controller in one control process (exo_bringup.control_process, ``attach``),
the controller's update runs in the cycle thread and /exo/motor_commands is published for
monitoring; the cycle (cycle.Cycle: the driver, its buses, the log, the relay, the controller's
core) then lives in the control process's cycle process, which imports no rclpy, and this node
reaches it through proxies (exo_common.object_host): the cycle shares not even the GIL with ROS.
Alone (the HIL driver tests, a host-side controller of one's own), it subscribes /exo/motor_commands
(same names and units).
Services (std_srvs/Trigger): ~/init, ~/enable, ~/disable, ~/halt, ~/recover; ~/init, ~/enable and
~/disable drive the lifecycle transitions, each service is refused with a reason in a state where
it does not apply (lifecycle.ACTIONS).
The motor states are published while the SYNC cycle runs (inactive and active: a disabled exo's
joint positions are still worth seeing); /diagnostics in every state (the module and bus statuses
while configured).
A command's header stamp is the stamp of the /exo/motor_states it was computed from, so its age
is the whole loop's delay (measurement -> controller -> here). A command with NaN/inf, an unknown
name or an age beyond ``stale_command_s`` is rejected with a log line and counted in /diagnostics;
nothing of it is sent. A valid one is applied only until it is ``stale_command_s`` old: from the
next SYNC on the modules get zero torque (the motors never keep the last torque, and a PD loop
closed over a delay beyond its margin -- ~40 ms for the walk, measured in a closed-loop simulation
of the leg -- never drives them).
"""
from __future__ import annotations

import collections
import math
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from rclpy._rclpy_pybind11 import RCLError
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_common import contract, diagnostics
from exo_common.object_host import HostGone
from exo_common.periodic import spread_ms
from exo_common.ros_io import FastSubscriptions, diagnostic_status, run
from exo_common.stamps import stamp_s

from . import cia402, commands, lifecycle, realtime
from .cycle import Cycle
from .driver import CanDriver, DriverError, cycle_timing_of
from .ros_shell import bus_config, declare_bus_parameters
from .sync_cycle import SKIP_CAUSES

AUTOSTART_TRIES = 3


# check_command_stream's period (s). Alone, a controller in another process learns of module faults
# from /diagnostics, published at once on a new fault: every 50 ms. Composed, the controller sees
# them in the cycle itself, and each executor wake-up holds the GIL for a while (~24 wake-ups/s
# were ~9 % of the control process's time at 500 Hz, measured with py-spy --gil): 0.2 s.
ALONE_CHECK_S, COMPOSED_CHECK_S = 0.05, 0.2
MONITOR_DEPTH_S = 2.0   # the monitoring ring holds this much of the cycle (a stalled DDS write, a frozen reader)
# composed, the per-cycle topics are for monitoring and recording (the loop closes in the cycle):
# the relay takes them every 10 ms (at 500 Hz 100 wake-ups/s instead of 500; the one-CPU UML
# guest spent ~15 % of its CPU in a relay woken per record at 50 Hz). Alone, an outside controller
# closes its loop over /exo/motor_states: each record at once.
MONITOR_BATCH_S = 0.01


SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
# error processing waits this many cycles after the quick stop before the release: its RPDO1 goes
# out in the first whole cycle after it, and the modules apply an RPDO1 at the next SYNC
HALT_FLUSH_SYNCS = 3


class CanDriverNode(LifecycleNode):
    def __init__(self, composed: bool = False, bus_source=None, **node_kw):
        """``composed``: a controller in this process will ``attach`` (no /exo/motor_commands input)
        and the cycle runs in the cycle process it gives. ``bus_source``: test equipment that
        provides the buses: ``declare(node, cfg)`` here (its parameters), ``source(host)`` -> the
        Cycle's bus source (cycle.py) or None for the driver's own interface; e.g.
        exo_module_sim.in_process.InProcessModules. The node starts unconfigured: the module names
        (``names``) come from the parameters, the buses are opened at configure."""
        super().__init__(contract.CAN_DRIVER, **node_kw)
        self._guard_change_state()
        declare_bus_parameters(self)
        try:
            self.cfg = bus_config(self)
        except ValueError as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        self.stale_s = self.get_parameter("stale_command_s").value
        try:   # parameter mistakes end the process here, not at each configure (the rate: bus_config)
            self.realtime = realtime.Settings.from_parameters(
                {k.split(".", 1)[1]: self.get_parameter(k).value for k in realtime.PARAMETERS})
        except ValueError as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        # composed, this process's ROS side at ``process_priority`` too: the controller's reference
        # chunks must reach the cycle process through a loaded machine (the model node and the
        # recorder at normal priority). Alone, the Cycle sets up the process (cycle.py)
        self.ros_realtime = realtime.apply_to_process(self.realtime) if composed else {}
        self.bus_source = bus_source
        if bus_source is not None:
            bus_source.declare(self, self.cfg)
        # the cycle's side (cycle.Cycle: real-time set-up, CAN log, monitoring relay, bus source):
        # made here (alone) or by attach() in the cycle process (composed)
        self.cycle: Cycle | None = None
        self.monitor = None   # the cycle's MonitorRelay
        self.host = None
        self.driver: CanDriver | None = None   # configured: the modules' driver; unconfigured: None
        self._failure = ""          # the last failed transition's reason, "" after a successful one
        self._boot: dict = {}            # per module: the last init's outcome (driver.ModuleState.boot)
        self._boot_errors: dict = {}     # per module that failed the last init: why (ERROR on /diagnostics)
        self._still_booting: set = set()   # NMT reset sent, no boot-up yet: the next init does not reset them
        self._diagnostics_due = False
        self.names = [m.name for m in self.cfg.modules]
        self.rejected = 0
        self._since = diagnostics.Delta()   # counters since the last diagnostics report
        self._tpdo1_lost = diagnostics.Lost()   # per module: TPDO1 frames lost since the last report
        self._last_reject_log = 0.0
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        # commands: only the newest matters; a deeper queue would hand a loaded driver old ones
        self.io = FastSubscriptions("can_driver_io", context=self.context,  # the commands, on their own thread
                                    namespace=self.get_namespace())
        if not composed:
            self.io.subscribe(JointState, contract.MOTOR_COMMANDS, self.on_command,
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.composed = composed
        self.walk_s = walk_s = self.get_parameter("state_change_timeout_s").value   # CiA 402 state walks
        services = {"init": None, "enable": lambda: self.driver.enable(walk_s),
                    "disable": lambda: self.driver.disable(walk_s), "halt": lambda: self.driver.halt(),
                    "recover": lambda: self.driver.recover(walk_s)}
        for name in contract.DRIVER_SERVICES:
            self.create_service(Trigger, contract.node_private(name), self._service(name, services[name]))
        self.create_timer(self.get_parameter("diagnostics_period_s").value, self.publish_diagnostics)
        self.command_ages = collections.deque(maxlen=5000)  # s, measurement -> command at this node
        self._silent_logged = False
        self._faults_published = ()
        self.create_timer(COMPOSED_CHECK_S if composed else ALONE_CHECK_S, self.check_command_stream)
        if not composed:
            self._make_cycle([], None, None)
        self.io.start()  # last: its callbacks use everything above
        self._autostart_tries = AUTOSTART_TRIES if self.get_parameter("autostart").value else 0
        if self._autostart_tries:
            self._autostart_timer = self.create_timer(0.05, self._autostart)
        self.get_logger().info(f"CAN driver on {self.cfg.interface}:{','.join(self.cfg.channels)}, "
                               f"{len(self.names)} modules, {1 / self.cfg.sync_period_s:.0f} Hz, {self.cfg.mode}")

    def _autostart(self):
        """configure + activate once the node spins and its monitoring relay is up (what ~/init,
        ~/enable do); a failure (a module slow to boot, a machine busy starting the graph) is
        retried -- from inactive, ~/init boots the modules again -- then left to the services and
        ``ros2 lifecycle set``."""
        self._autostart_timer.cancel()
        if self.monitor is not None and self.monitor.alive and not self.monitor.up:
            # the modules' watchdogs run from the boot: not while the relay still starts (in the
            # one-CPU guest its start stalled the cycle past them); a relay that died is reported
            self._autostart_timer = self.create_timer(0.1, self._autostart)
            return
        self._autostart_tries -= 1
        ok, msg = self.step("init")
        if ok:
            ok, msg = self.step("enable")
        if ok:
            states = {n: st.cia402 for n, st in self.driver.state.items()} if self.driver else {}
            self.get_logger().info("modules initialised and enabled (active): "
                                   + ", ".join(f"{n} {s}" + ("" if self._boot.get(n) == cia402.SWITCH_ON_DISABLED
                                                            else f" (boot: {self._boot.get(n)})")
                                               for n, s in states.items()))
        elif self._autostart_tries > 0:
            self.get_logger().warn(f"autostart: {msg}; retrying ({self._autostart_tries} tries left)")
            self._autostart_timer = self.create_timer(1.0, self._autostart)
        else:
            self.get_logger().error(f"autostart gave up: {msg}; call ~/init and ~/enable (or `ros2 lifecycle "
                                    "set /can_driver configure`, then `activate`) when fixed")

    # ------------------------------------------------------------------ lifecycle
    def _guard_change_state(self):
        """rclpy 7.1.6's ChangeState service raises out of the executor for a transition the current
        state does not have (`ros2 lifecycle set /can_driver activate` while unconfigured): the
        whole process ended, with the modules left to their watchdogs. Answered "not done" instead."""
        service = self._service_change_state
        rclpy_callback = service.callback

        def change_state(request, response):
            try:
                return rclpy_callback(request, response)
            except RCLError:
                t = request.transition
                self.get_logger().error(f"change_state: no transition {t.label or t.id} from "
                                        f"{self.lifecycle_state()}; nothing done")
                response.success = False
                return response
        service.callback = change_state

    def lifecycle_state(self) -> str:
        """The lifecycle state's label (lifecycle_msgs/State: "unconfigured", "inactive", "active",
        "finalized", or a transition state while one runs): what GetState answers."""
        return self._state_machine.current_state[1]   # rclpy 7.1 has no public accessor

    def step(self, service: str, fn=None) -> tuple[bool, str]:
        """One Trigger service's work in the current state (lifecycle.ACTIONS): the transitions it
        drives, or ``fn()`` (the driver's step), or the refusal. -> (success, message)."""
        act = lifecycle.action(service, self.lifecycle_state())
        if act.reason:
            return False, f"{service} refused: {act.reason}"
        for label in act.transitions:
            if getattr(self, f"trigger_{label}")() != SUCCESS:
                return False, f"{service} failed: {self._failure or label + ' failed'}"
        if act.transitions:
            return True, f"{service}: ok ({' + '.join(act.transitions)}, now {self.lifecycle_state()})"
        try:
            out = fn()
        except (DriverError, RuntimeError, ValueError) as exc:
            return False, f"{service} failed: {exc}"
        return True, f"{service}: ok" + (f" ({out})" if out else "")

    def _service(self, name, fn):
        def handler(request, response):
            response.success, response.message = self.step(name, fn)
            if not response.success:
                self.get_logger().error(response.message)
            return response
        return handler

    def _transition(self, name: str, body) -> TransitionCallbackReturn:
        """Run a transition's ``body()`` -> None (done) or the reason it failed: logged, kept for
        /diagnostics until a transition succeeds. An unexpected exception is logged and re-raised:
        rclpy then goes to error processing (on_error)."""
        self._diagnostics_due = True
        try:
            why = body()
        except Exception as exc:
            self._failure = f"{name}: unexpected {type(exc).__name__}: {exc}; modules halted, buses released"
            self.get_logger().error(f"{name} raised; error processing:\n{traceback.format_exc()}")
            raise
        if why:
            self._failure = f"{name} failed: {why}"
            self.get_logger().error(self._failure)
            return FAILURE
        self._failure = ""
        self.get_logger().info(f"{name}: done")
        return SUCCESS

    def on_configure(self, state) -> TransitionCallbackReturn:
        """Boot: open the buses (from the bus source, or the driver's interface), NMT reset, wait
        for every boot-up, configure by SDO, NMT start, SYNC cycle. A failure releases again."""
        def body():
            if self.cycle is None:
                return "composed, but no controller attached (attach())"
            try:
                drv = self.cycle.open()
            except (ValueError, OSError, DriverError) as exc:
                self._release()
                return f"cannot open the buses: {exc}"
            # the driver's counters start again from 0; the node's own go on (counted since now)
            self._since, self._tpdo1_lost = diagnostics.Delta(), diagnostics.Lost()
            self._since("rejected", self.rejected)
            self._since("dropped", self.monitor.dropped)
            self._faults_published = ()
            self.driver = drv
            try:
                self._boot = drv.init(booting=self._still_booting)
            except DriverError as exc:
                # kept for /diagnostics (an ERROR per failed module) and the retry (no second NMT
                # reset for a drive still booting)
                self._boot = {n: st.boot for n, st in drv.state.items()}
                self._boot_errors = {n: st.fault for n, st in drv.state.items() if st.boot.startswith("failed")}
                self._still_booting = drv.booting()
                self._release()
                return str(exc)
            self._boot_errors, self._still_booting = {}, set()
            return None
        return self._transition("configure", body)

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Enable: every module without a fault to OPERATION ENABLED (holding its position); a walk
        that fails disables the others again (inactive = torque off)."""
        def body():
            try:
                self.driver.enable(self.walk_s)
            except DriverError as exc:
                try:
                    self.driver.disable(self.walk_s)
                except DriverError as again:
                    self.driver.halt()
                    return f"{exc}; disabling again failed too ({again}): modules halted"
                return str(exc)
            return None
        return self._transition("activate", body)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Disable: every enabled module to READY TO SWITCH ON (no torque); stays configured."""
        def body():
            try:
                self.driver.disable(self.walk_s)
            except DriverError as exc:
                return str(exc)
            return None
        return self._transition("deactivate", body)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Release: stop the cycle, close the buses (and the bus source); configure can run again."""
        return self._transition("cleanup", self._release)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """From any state: disable if active (a failed walk: halt), then release."""
        def body():
            if state.label == lifecycle.ACTIVE and self.driver is not None:
                try:
                    self.driver.disable(self.walk_s)
                except DriverError as exc:
                    self.get_logger().error(f"shutdown: {exc}; halting the modules")
                    self.driver.halt()
            self._release()
        return self._transition("shutdown", body)

    def on_error(self, state) -> TransitionCallbackReturn:
        """Error processing (a transition raised): quick stop every module (zero torque), give the
        cycle a few SYNCs to send it, release; -> unconfigured."""
        drv = self.driver
        if drv is not None:
            sent = drv.syncs
            drv.halt()
            end = time.monotonic() + 0.25   # a stalled cycle does not hold the release up for long
            while drv.syncs < sent + HALT_FLUSH_SYNCS and time.monotonic() < end:
                time.sleep(self.cfg.sync_period_s)
        self._release()
        self._diagnostics_due = True
        self.get_logger().error(f"error processing: modules halted, buses released ({self._failure})")
        return SUCCESS

    def _release(self) -> None:
        """Stop the cycle, close the buses, then the bus source's (the modules' own watchdogs stop
        the motors once SYNC and the host heartbeat are gone)."""
        self.driver = None
        if self.cycle is not None:
            self.cycle.release()

    def halt(self) -> None:
        """Quick stop every module (the composed controller's ESTOP); nothing to stop while released."""
        drv = self.driver
        if drv is not None:
            drv.halt()

    def recover(self):
        """The driver's recover (the composed controller's /exo/recover): active only (it
        re-enables modules); raises DriverError with the reason otherwise. -> the modules recovered."""
        act = lifecycle.action("recover", self.lifecycle_state())
        if act.reason:
            raise DriverError(act.reason)
        return self.driver.recover(self.walk_s)

    def _reject(self, why: str):
        self.rejected += 1
        now = time.monotonic()
        if now - self._last_reject_log > 1.0:
            self._last_reject_log = now
            self.get_logger().warn(f"motor command rejected, nothing sent: {why} ({self.rejected} so far)")

    def on_command(self, msg: JointState):
        drv = self.driver   # read once: a cleanup on the executor thread may release it meanwhile
        if drv is None:
            return self._reject(f"the driver is {self.lifecycle_state()} (buses closed)")
        stamp = stamp_s(msg.header)
        age = self.get_clock().now().nanoseconds * 1e-9 - stamp if stamp else math.nan
        try:   # the whole message checked, and every module's command, before any is set
            cmds = commands.from_joint_state(msg, self.names, age, self.stale_s)
            for name, p, e in cmds:
                drv.check_command(name, p, e)
        except ValueError as exc:
            return self._reject(str(exc))
        self.command_ages.append(age)
        valid_for = self.stale_s - max(age, 0.0)
        for name, p, e in cmds:
            drv.set_command(name, position=p, torque=e, valid_for=valid_for)
        self._silent_logged = False

    @property
    def commands_silent(self) -> bool:
        drv = self.driver
        return drv is not None and drv.commands_expired()

    def check_command_stream(self):
        """Log once when the commands stopped (the cycle itself already applies zero torque); publish
        /diagnostics at once when a module fault is new, not at the next period: the controller
        learns of driver faults from there (measured before: 0.5-0.8 s from an EMCY to the
        controller's FAULT at a 0.5 s diagnostics period); and at once after a lifecycle transition
        (a failed configure is seen there)."""
        if self._diagnostics_due and self.lifecycle_state() in lifecycle.PRIMARY:   # not mid-transition
            self._diagnostics_due = False
            self.publish_diagnostics()
        if self.host is not None:   # the cycle, the modules' driver, gone: HostGone ends the process
            self.host.check()       # (also while unconfigured, when nothing else calls it)
        if self.driver is None:
            return
        if not self.composed and self.commands_silent and not self._silent_logged:
            self._silent_logged = True
            self.get_logger().warn(f"no valid motor command for more than {self.stale_s} s: zero torque")
        faults = self.driver.module_faults()
        if faults != self._faults_published:
            self._faults_published = faults
            if any(faults):
                self.publish_diagnostics()

    def attach(self, host, controller, monitor_topics):
        """Compose with a controller, its cycle in the cycle process ``host`` (exo_common.
        object_host.Host): ``controller`` (a proxy of, e.g., exo_control.cycle_update.CycleUpdate
        made there) has ``update(feedback)``, run in the cycle thread between read and write
        (driver.CanDriver.update), and ``monitor_fill(*blocks)``, which fills the blocks of
        ``monitor_topics`` [(topic, names)] in each cycle's record after the write (the
        controller's /exo/motor_commands, /exo/joint_states, published by the monitoring relay).
        Once, before the first configure; the node must have been made ``composed``."""
        if not self.composed:
            raise RuntimeError("attach() needs CanDriverNode(composed=True)")
        if self.cycle is not None:
            raise RuntimeError("attach() twice: the cycle runs already")
        self.host = host
        self._make_cycle(monitor_topics, controller, host)

    def _make_cycle(self, monitor_topics, controller, host):
        """The node's Cycle (cycle.py), here or in ``host``; its monitoring relay boots now (a
        Python process, a DDS participant: seconds in the UML guest) while the modules do."""
        topics = [(self.resolve_topic_name(t), names) for t, names in [(contract.MOTOR_STATES, self.names),
                                                                       *monitor_topics]]
        monitor = {"node_name": f"{self.get_name()}_monitor", "namespace": self.get_namespace(), "blocks": topics,
                   "slots": int(MONITOR_DEPTH_S / self.cfg.sync_period_s), "domain_id": self.context.get_domain_id(),
                   "batch_s": MONITOR_BATCH_S if self.composed else 0.0}
        source = self.bus_source.source(host) if self.bus_source is not None else None
        args = (self.cfg, self.realtime, self.get_parameter("can_log").value, monitor, source, controller)
        try:
            # one CAN log for the node's life: a configure after a cleanup appends to it, never truncates
            self.cycle = Cycle(*args) if host is None else host.new("exo_can_driver.cycle:Cycle", *args)
        except (ValueError, OSError) as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        self.monitor = self.cycle.monitor

    def publish_diagnostics(self):
        """One status per module and per bus; levels by exo_common.diagnostics' rules. Module: ERROR
        on a fault, STALE when its heartbeat is older than module_timeout_s (or never came) without a
        fault yet, WARN when not OPERATION ENABLED or its feedback frames went missing since the last
        report. Bus: ERROR on send errors, WARN on load, bad frames, rejected or expired commands or
        a slow SYNC cycle since the last report."""
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        state = self.lifecycle_state()
        level, message = lifecycle.status(state, self._failure)
        s = self.cycle.status() if self.cycle is not None else None   # composed: one request to the cycle process
        arr.status.append(diagnostic_status(contract.DRIVER_LIFECYCLE_STATUS, contract.CAN_DRIVER, level, message, (
            ("state", state), ("last_failure", self._failure),
            ("monitor_up", s is not None and s.monitor_up))))   # what autostart waits for
        d = s.driver if s is not None and self.driver is not None else None
        if d is None:   # released: no module or bus to report on but why a boot failed
            for name, why in self._boot_errors.items():
                arr.status.append(diagnostic_status(contract.driver_status(name), "boot", diagnostics.ERROR, why,
                                                    (("boot", self._boot.get(name, "")), ("fault", why))))
            self.diag_pub.publish(arr)
            return
        now = time.monotonic()
        syncs = self._since("syncs for tpdo1", d.syncs)
        for name in self.names:
            st = d.state[name]
            hb_age = now - st.heartbeat_stamp if st.heartbeat_stamp else math.inf
            missing = self._tpdo1_lost(name, d.syncs - st.tpdo1_frames)
            level, why = diagnostics.worst(
                (diagnostics.ERROR, st.fault) if st.fault else (diagnostics.OK, ""),
                (diagnostics.STALE, "no heartbeat" + ("" if hb_age == math.inf else f" for {hb_age:.2f} s"))
                if hb_age > self.cfg.module_timeout_s else (diagnostics.OK, ""),
                (diagnostics.WARN, f"{missing:.0f} of {syncs:.0f} feedback frames missing")
                if missing > max(2, diagnostics.FRAMES_MISSING_WARN * syncs) else (diagnostics.OK, ""),
                (diagnostics.WARN, st.warning) if st.warning else (diagnostics.OK, ""),
                (diagnostics.WARN, "") if st.cia402 != cia402.ENABLED else (diagnostics.OK, ""))
            arr.status.append(diagnostic_status(
                contract.driver_status(name), f"node {st.node_id}", level,
                st.fault if level == diagnostics.ERROR else st.cia402 + (f" ({why})" if why else ""), (
                    ("nmt", st.nmt), ("cia402", st.cia402), ("statusword", f"0x{st.statusword:04X}"),
                    ("error_code", f"0x{st.error_code:04X}"), ("last_emcy", st.last_emcy), ("fault", st.fault),
                    ("warning", st.warning), ("boot", st.boot),
                    ("heartbeat_age_s", f"{hb_age:.3f}" if st.heartbeat_stamp else "never"),
                    ("temperature_c", f"{st.temperature_c:.1f}"), ("position_rad", f"{st.position:.5f}"),
                    ("velocity_rad_s", f"{st.velocity:.4f}"), ("torque_Nm", f"{st.torque:.3f}"),
                    ("tpdo1_frames", st.tpdo1_frames), ("tpdo1_missing", f"{missing:.0f}"))))
        timing = cycle_timing_of(d.samples)   # the statistics here, not in the cycle's process
        since = self._since
        slow = diagnostics.loop_finding(timing, self.cfg.sync_period_s, since("missed", timing["missed"]))
        cmd_bad = {"rejected": since("rejected", self.rejected), "expired": since("expired", d.expired_cycles),
                   "monitoring records dropped": since("dropped", s.monitor_dropped)}
        relay = (diagnostics.WARN, "monitoring relay not running: no per-cycle topics") if not s.monitor_alive \
            else (diagnostics.OK, "")
        # the measurement -> command delay: composed, SYNC -> the RPDO1s in the same cycle (the cycle
        # timing's, over its last cycles: not the 5,000 samples pickled out of the cycle process);
        # alone, the age of the received command (from the stamp of the motor states it used)
        age = {k: timing[f"sync_to_rpdo_{k}"] for k in ("p50_ms", "p99_ms", "max_ms")} if self.composed \
            else spread_ms(list(self.command_ages))
        for i, b in enumerate(d.buses):
            bad = {k: since(f"{k}{i}", b[k]) for k in ("malformed_frames", "error_frames", "send_errors",
                                                         "receive_errors")}
            level, why = diagnostics.worst(
                (diagnostics.ERROR, f"{bad['send_errors']} send errors") if bad["send_errors"] else (diagnostics.OK, ""),
                (diagnostics.ERROR, f"{bad['receive_errors']} receive errors ({b['last_receive_error']})")
                if bad["receive_errors"] else (diagnostics.OK, ""),
                (diagnostics.WARN, f"load {100 * b['load']:.0f} %") if b["load"] > diagnostics.BUS_LOAD_WARN
                else (diagnostics.OK, ""),
                *((diagnostics.WARN, f"{n} {k.replace('_', ' ')}" + (f" (last: {b['last_error_frame']})"
                                                                      if k == "error_frames" else ""))
                  for k, n in {**bad, **cmd_bad}.items() if n and k not in ("send_errors", "receive_errors")),
                slow, relay)
            arr.status.append(diagnostic_status(
                contract.driver_bus_status(self.cfg.channels[i]), b["channel"], level,
                f"load {100 * b['load']:.1f} % (budget {100 * b['budget_load']:.1f} %)" + (f"; {why}" if why else ""), (
                    ("frames_per_s", f"{b['frames_per_s']:.0f}"), ("load", f"{b['load']:.4f}"),
                    ("budget_load", f"{b['budget_load']:.4f}"), ("malformed_frames", b["malformed_frames"]),
                    ("padded_frames", b["padded_frames"]),   # longer than their map: the mapped bytes used
                    ("foreign_frames", b["foreign_frames"]), ("callback_errors", b["callback_errors"]),
                    ("error_frames", b["error_frames"]), ("last_error_frame", b["last_error_frame"]),
                    ("bus_off", b["bus_off"]), ("send_errors", b["send_errors"]),
                    ("receive_errors", b["receive_errors"]),
                    ("cycle_p50_ms", f"{timing['p50_ms']:.3f}"), ("cycle_p99_ms", f"{timing['p99_ms']:.3f}"),
                    ("cycle_max_ms", f"{timing['max_ms']:.3f}"), ("overruns", timing["overruns"]),
                    ("missed", timing["missed"]),
                    *((f"skipped_by_{c}", timing[f"skipped_by_{c}"]) for c in SKIP_CAUSES),
                    *((k, f"{v:.3f}") for k, v in timing.items() if k.startswith(("wake_", "read_", "update_", "write_"))),
                    *((f"realtime_{k}", v) for k, v in s.realtime.items()),
                    *((f"realtime_ros_side_{k}", v) for k, v in self.ros_realtime.items()),
                    ("feedback_late", timing["feedback_late"]), ("update_errors", d.update_errors),
                    ("cycle_errors", d.cycle_errors),
                    ("monitor_dropped", s.monitor_dropped), ("monitor_behind", s.monitor_behind),
                    ("syncs", d.syncs), ("commands_rejected", self.rejected),
                    ("commands_silent", d.commands_expired), ("expired_command_cycles", d.expired_cycles),
                    ("can_log_frames", s.log_frames), ("can_log_dropped", s.log_dropped),
                    *((f"command_age_{k}", f"{v:.3f}") for k, v in age.items()))))
        self.diag_pub.publish(arr)

    def destroy_node(self):
        """Release (the driver's orderly stop: disable, shutdown, NMT pre-operational), then the node."""
        self.io.close()
        self.driver = None
        if self.cycle is not None:
            try:
                self.cycle.close()   # release, the relay, the log
            except HostGone:   # the cycle process ended already (with its watchdog's close)
                pass
        super().destroy_node()


def main(args=None):
    run(CanDriverNode, args)


if __name__ == "__main__":
    main()
