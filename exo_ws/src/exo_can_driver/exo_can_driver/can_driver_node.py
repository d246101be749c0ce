"""ROS 2 shell of the CAN driver: parameters, topics, services and timers wired to driver.CanDriver.

Topics and services are the graph's contract (exo_common.contract), relative names that resolve in
the node's namespace (the graph's: /exo). Topics: publishes /exo/motor_states (sensor_msgs/JointState, motor side: names
<leg>_<joint>_motor, position rad, velocity rad/s, effort N m; one message per SYNC cycle, stamped
with the SYNC's time, the instant the modules sampled) and /diagnostics
(diagnostic_msgs/DiagnosticArray, 2 Hz). The cycle thread never publishes: it hands each cycle to a
publisher thread through a bounded queue (ros_io.QueuedPublisher; dropped entries are counted).

Composed with the controller in one process (exo_bringup.control_process, ``attach``), the
controller's update runs in the cycle thread and /exo/motor_commands is published for monitoring.
Alone (the HIL driver tests, a host-side controller of one's own), it subscribes /exo/motor_commands
(same names and units).
Services (std_srvs/Trigger): ~/init, ~/enable, ~/disable, ~/halt, ~/recover (/exo/can_driver/init ...).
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

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_common import contract, diagnostics
from exo_common.periodic import spread_ms
from std_msgs.msg import Header

from exo_common.ros_io import FastSubscriptions, QueuedPublisher, diagnostic_status, guarded_tick, run, stamp_msg

from . import cia402, realtime
from .can_log import CanLog
from .driver import CanDriver, DriverError
from .ros_shell import bus_config, declare_bus_parameters

AUTOSTART_TRIES = 3


MONITOR_DEPTH_S = 2.0   # the publisher queue holds this much of the cycle (a stalled DDS write, a frozen reader)


class CanDriverNode(Node):
    def __init__(self, composed: bool = False, bus_source=None, **node_kw):
        """``composed``: a controller in this process will ``attach`` (no /exo/motor_commands input).
        ``bus_source``: test equipment that provides the buses (``open(node, cfg)`` -> one python-can
        bus per channel, or None for the driver's own; ``close()`` after the driver's), e.g.
        exo_module_sim.in_process.InProcessModules; None = the driver opens its interface."""
        super().__init__(contract.CAN_DRIVER, **node_kw)
        declare_bus_parameters(self)
        try:
            self.cfg = bus_config(self)
        except ValueError as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        self.stale_s = self.get_parameter("stale_command_s").value
        try:
            self.realtime = realtime.Settings.from_parameters(
                {k.split(".", 1)[1]: self.get_parameter(k).value for k in realtime.PARAMETERS})
        except ValueError as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        self.realtime_report = realtime.apply_to_process(self.realtime)
        self.bus_source = bus_source
        buses = bus_source.open(self, self.cfg) if bus_source else None
        log_path = self.get_parameter("can_log").value
        try:
            self.driver = CanDriver(self.cfg, buses=buses, can_log=CanLog(log_path) if log_path else None)
        except (ValueError, OSError) as exc:
            raise SystemExit(f"can_driver: {exc}") from None
        self.names = [m.name for m in self.cfg.modules]
        self.rejected = 0
        self._since = diagnostics.Delta()   # counters since the last diagnostics report
        self._tpdo1_lost = diagnostics.Lost()   # per module: TPDO1 frames lost since the last report
        self._last_reject_log = 0.0
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.state_pub = self.create_publisher(JointState, contract.MOTOR_STATES, qos)
        self._state_msg = JointState(name=self.names)
        self._guarded_publish_states = guarded_tick(self, self._publish_states)
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        # commands: only the newest matters; a deeper queue would hand a loaded driver old ones
        self.io = FastSubscriptions("can_driver_io", context=self.context,  # the commands, on their own thread
                                    namespace=self.get_namespace())
        if not composed:
            self.io.subscribe(JointState, contract.MOTOR_COMMANDS, self.on_command,
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.monitor = QueuedPublisher("can_driver", int(MONITOR_DEPTH_S / self.cfg.sync_period_s),
                                       self.get_logger()).start()
        self._cycle_extra = None    # attach(): the controller's part of each cycle's monitoring
        self.composed = composed
        walk_s = self.get_parameter("state_change_timeout_s").value   # CiA 402 state walks
        self.recover = lambda: self.driver.recover(walk_s)
        services = {"init": self.driver.init, "enable": lambda: self.driver.enable(walk_s),
                    "disable": lambda: self.driver.disable(walk_s), "halt": self.driver.halt, "recover": self.recover}
        for name in contract.DRIVER_SERVICES:
            self.create_service(Trigger, contract.node_private(name), self._service(name, services[name]))
        self.create_timer(self.get_parameter("diagnostics_period_s").value, self.publish_diagnostics)
        self.command_ages = collections.deque(maxlen=5000)  # s, measurement -> command at this node
        self._silent_logged = False
        self._faults_published = ()
        self.create_timer(0.05, self.check_command_stream)
        self.driver.on_cycle = self._on_cycle
        self.driver.on_thread_start = lambda: self.realtime_report.update(realtime.apply_to_thread(self.realtime))
        self.io.start()  # last: its callbacks use everything above
        self._autostart_tries = AUTOSTART_TRIES if self.get_parameter("autostart").value else 0
        if self._autostart_tries:
            self._autostart_timer = self.create_timer(0.05, self._autostart)
        self.get_logger().info(f"CAN driver on {self.cfg.interface}:{','.join(self.cfg.channels)}, "
                               f"{len(self.names)} modules, {1 / self.cfg.sync_period_s:.0f} Hz, {self.cfg.mode}")

    def _autostart(self):
        """init + enable once the node spins; a failure (a module slow to boot, a machine busy
        starting the graph) is retried, then left to the ~/init and ~/enable services."""
        self._autostart_timer.cancel()
        self._autostart_tries -= 1
        try:
            self.driver.init()
            self.driver.enable(self.get_parameter("state_change_timeout_s").value)
            self.get_logger().info("modules initialised and enabled")
        except DriverError as exc:
            if self._autostart_tries > 0:
                self.get_logger().warn(f"autostart: {exc}; retrying ({self._autostart_tries} tries left)")
                self._autostart_timer = self.create_timer(1.0, self._autostart)
            else:
                self.get_logger().error(f"autostart gave up: {exc}; call ~/init and ~/enable when fixed")

    def _service(self, name, fn):
        def handler(request, response):
            try:
                out = fn()
                response.success, response.message = True, f"{name}: ok" + (f" ({out})" if out else "")
            except (DriverError, RuntimeError, ValueError) as exc:
                response.success, response.message = False, f"{name} failed: {exc}"
                self.get_logger().error(response.message)
            return response
        return handler

    def _reject(self, why: str):
        self.rejected += 1
        now = time.monotonic()
        if now - self._last_reject_log > 1.0:
            self._last_reject_log = now
            self.get_logger().warn(f"motor command rejected, nothing sent: {why} ({self.rejected} so far)")

    def on_command(self, msg: JointState):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        age = self.get_clock().now().nanoseconds * 1e-9 - stamp
        if stamp == 0 or age > self.stale_s:
            return self._reject(f"computed from motor states {age:.3f} s old (limit {self.stale_s} s)")
        unknown = [n for n in msg.name if n not in self.names]
        if unknown:
            return self._reject(f"unknown names {unknown}; expected {self.names}")
        n = len(msg.name)
        pos = list(msg.position) if len(msg.position) == n else [0.0] * n
        eff = list(msg.effort) if len(msg.effort) == n else None
        if eff is None:
            return self._reject(f"effort must have {n} entries, got {len(msg.effort)}")
        if not all(math.isfinite(v) for v in pos + eff + list(msg.velocity)):
            return self._reject("NaN or inf in position/velocity/effort")
        self.command_ages.append(age)
        valid_for = self.stale_s - max(age, 0.0)
        for name, p, e in zip(msg.name, pos, eff):
            self.driver.set_command(name, position=p, torque=e, valid_for=valid_for)
        self._silent_logged = False

    @property
    def commands_silent(self) -> bool:
        return self.driver.commands_expired()

    def check_command_stream(self):
        """Log once when the commands stopped (the cycle itself already applies zero torque); publish
        /diagnostics at once when a module fault is new, not at the next period: the controller
        learns of driver faults from there (measured before: 0.5-0.8 s from an EMCY to the
        controller's FAULT at a 0.5 s diagnostics period)."""
        if not self.composed and self.commands_silent and not self._silent_logged:
            self._silent_logged = True
            self.get_logger().warn(f"no valid motor command for more than {self.stale_s} s: zero torque")
        faults = tuple(st.fault for st in self.driver.state.values())
        if faults != self._faults_published:
            self._faults_published = faults
            if any(faults):
                self.publish_diagnostics()

    def attach(self, update, cycle_extra):
        """Compose with a controller: ``update(feedback)`` runs in the cycle thread between read and
        write (driver.CanDriver.update); ``cycle_extra()`` -> (fn, data) is queued for the publisher
        thread after each cycle (the controller's /exo/motor_commands, /exo/joint_states). The node
        must have been made ``composed`` (no /exo/motor_commands subscription)."""
        if not self.composed:
            raise RuntimeError("attach() needs CanDriverNode(composed=True)")
        self.driver.update = update
        self._cycle_extra = cycle_extra

    def _on_cycle(self, fb, commanded: bool):
        """In the cycle thread: the cycle's states (and the controller's outputs) to the queue."""
        self.monitor.put(self._guarded_publish_states, (fb.t_sync, fb.position.tolist(), fb.velocity.tolist(),
                                                        fb.torque.tolist()))
        if self._cycle_extra is not None:
            self.monitor.put(*self._cycle_extra())
        self.monitor.wake()

    def _publish_states(self, data):
        """In the publisher thread. One message object, filled anew each time (publish serializes it
        at once): building a JointState field by field costs several times the filling."""
        t, pos, vel, tau = data
        msg = self._state_msg
        msg.header.stamp = stamp_msg(t)
        msg.position, msg.velocity, msg.effort = pos, vel, tau
        self.state_pub.publish(msg)

    def publish_diagnostics(self):
        """One status per module and per bus; levels by exo_common.diagnostics' rules. Module: ERROR
        on a fault, STALE when its heartbeat is older than module_timeout_s (or never came) without a
        fault yet, WARN when not OPERATION ENABLED or its feedback frames went missing since the last
        report. Bus: ERROR on send errors, WARN on load, bad frames, rejected or expired commands or
        a slow SYNC cycle since the last report."""
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        now = time.monotonic()
        syncs = self._since("syncs for tpdo1", self.driver.syncs)
        for name in self.names:
            st = self.driver.state[name]
            hb_age = now - st.heartbeat_stamp if st.heartbeat_stamp else math.inf
            missing = self._tpdo1_lost(name, self.driver.syncs - st.tpdo1_frames)
            level, why = diagnostics.worst(
                (diagnostics.ERROR, st.fault) if st.fault else (diagnostics.OK, ""),
                (diagnostics.STALE, "no heartbeat" + ("" if hb_age == math.inf else f" for {hb_age:.2f} s"))
                if hb_age > self.cfg.module_timeout_s else (diagnostics.OK, ""),
                (diagnostics.WARN, f"{missing:.0f} of {syncs:.0f} feedback frames missing")
                if missing > max(2, diagnostics.FRAMES_MISSING_WARN * syncs) else (diagnostics.OK, ""),
                (diagnostics.WARN, "") if st.cia402 != cia402.ENABLED else (diagnostics.OK, ""))
            arr.status.append(diagnostic_status(
                contract.driver_status(name), f"node {st.node_id}", level,
                st.fault if level == diagnostics.ERROR else st.cia402 + (f" ({why})" if why else ""), (
                    ("nmt", st.nmt), ("cia402", st.cia402), ("statusword", f"0x{st.statusword:04X}"),
                    ("error_code", f"0x{st.error_code:04X}"), ("last_emcy", st.last_emcy), ("fault", st.fault),
                    ("heartbeat_age_s", f"{hb_age:.3f}" if st.heartbeat_stamp else "never"),
                    ("temperature_c", f"{st.temperature_c:.1f}"), ("position_rad", f"{st.position:.5f}"),
                    ("velocity_rad_s", f"{st.velocity:.4f}"), ("torque_Nm", f"{st.torque:.3f}"),
                    ("tpdo1_frames", st.tpdo1_frames), ("tpdo1_missing", f"{missing:.0f}"))))
        timing = self.driver.cycle_timing()
        since = self._since
        slow = diagnostics.loop_finding(timing, self.cfg.sync_period_s, since("missed", timing["missed"]))
        cmd_bad = {"rejected": since("rejected", self.rejected), "expired": since("expired", self.driver.expired_cycles),
                   "monitoring entries dropped": since("dropped", self.monitor.dropped)}
        # the measurement -> command delay: composed, SYNC -> the RPDO1s in the same cycle; alone,
        # the age of the received command (from the stamp of the motor states it used)
        ages = self.driver.write_delays if self.composed else self.command_ages
        for i, b in enumerate(self.driver.bus_stats()):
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
                slow)
            arr.status.append(diagnostic_status(
                contract.driver_bus_status(self.cfg.channels[i]), b["channel"], level,
                f"load {100 * b['load']:.1f} % (budget {100 * b['budget_load']:.1f} %)" + (f"; {why}" if why else ""), (
                    ("frames_per_s", f"{b['frames_per_s']:.0f}"), ("load", f"{b['load']:.4f}"),
                    ("budget_load", f"{b['budget_load']:.4f}"), ("malformed_frames", b["malformed_frames"]),
                    ("error_frames", b["error_frames"]), ("last_error_frame", b["last_error_frame"]),
                    ("bus_off", b["bus_off"]), ("send_errors", b["send_errors"]),
                    ("receive_errors", b["receive_errors"]),
                    ("cycle_p50_ms", f"{timing['p50_ms']:.3f}"), ("cycle_p99_ms", f"{timing['p99_ms']:.3f}"),
                    ("cycle_max_ms", f"{timing['max_ms']:.3f}"), ("overruns", timing["overruns"]),
                    ("missed", timing["missed"]),
                    *((k, f"{v:.3f}") for k, v in timing.items() if k.startswith(("wake_", "read_", "update_", "write_"))),
                    *((f"realtime_{k}", v) for k, v in self.realtime_report.items()),
                    ("feedback_late", timing["feedback_late"]), ("update_errors", self.driver.update_errors),
                    ("cycle_errors", self.driver.cycle_errors),
                    ("monitor_dropped", self.monitor.dropped), ("monitor_high_water", self.monitor.high_water),
                    ("syncs", self.driver.syncs), ("commands_rejected", self.rejected),
                    ("commands_silent", self.commands_silent), ("expired_command_cycles", self.driver.expired_cycles),
                    ("can_log_frames", self.driver.can_log.frames if self.driver.can_log else 0),
                    *((f"command_age_{k}", f"{v:.3f}") for k, v in spread_ms(list(ages)).items()))))
        self.diag_pub.publish(arr)
        if self.driver.can_log is not None:
            self.driver.can_log.flush()   # a killed driver loses at most one diagnostics period of log

    def destroy_node(self):
        self.io.close()
        self.driver.close()
        self.monitor.close()
        if self.bus_source is not None:
            self.bus_source.close()
        super().destroy_node()


def main(args=None):
    run(CanDriverNode, args)


if __name__ == "__main__":
    main()
