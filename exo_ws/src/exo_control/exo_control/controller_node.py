"""ROS 2 shell of the controller: parameters, topics and services wired to controller.Controller.

It runs composed with the CAN driver node in one control process (exo_bringup.control_process):
the driver's cycle thread calls the core's update through ``cycle_update`` (cycle_update.py: read
-> update -> write, no DDS in between). The core and its CycleUpdate live in the control process's
cycle process (exo_common.object_host), which imports no rclpy; this node reads and writes the
core there (``self.core`` is its proxy): a reference chunk, the walking flag, a service's request,
the figures for /diagnostics.

Topics and services are the graph's contract (exo_common.contract), relative names that resolve in
the node's namespace (the graph's: /exo). Subscribes /exo/reference (trajectory_msgs/JointTrajectory:
a chunk of points with time_from_start; joint_names = the contract's joints; positions rad, velocities rad/s,
accelerations rad/s^2, effort = feed-forward N m; controller.trajectory samples it every cycle;
from each enable on only the stream of the first reference after it, reference_source.py) and
/exo/gait_state (its walking field, contract.GaitState). Publishes, through the driver's monitoring relay, one message
per cycle each: /exo/motor_commands (sensor_msgs/JointState, motor side: <joint>_motor, position
rad, velocity rad/s, effort N m) and /exo/joint_states (joint side, measured: rad, rad/s, N m), both
stamped with the SYNC time of the motor states they come from; /diagnostics (2 Hz).
Services: /exo/enable (SetBool), /exo/estop, /exo/reset, /exo/recover (Trigger).
Parameters (read at start, read-only): exo_control.yaml's and, from exo_model.yaml, the joint
ranges and knee geometry it enforces (exo_control.params.node_specs).
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from exo_common import contract, diagnostics
from exo_common.parameters import NodeParameters
from exo_model import params as model_params
from exo_common.ros_io import FastSubscriptions, diagnostic_status

from . import params as control_params
from .controller import Controller
from .cycle_update import CycleUpdate
from .safety import ESTOP, FAULT
from .reference_source import ReferenceSource
from .trajectory import NonFiniteReference, chunk_from_msg


class ControllerNode(Node):
    def __init__(self, module_names, halt, recover, host=None, **node_kw):
        """``module_names``: the CAN driver's modules in its order; ``halt()`` quick-stops them
        (ESTOP), ``recover()`` fault-resets and re-enables them (the driver node's, same process).
        ``host``: the cycle process (exo_common.object_host.Host) that makes and keeps the
        controller core and its CycleUpdate, next to the driver's cycle; None = in this process."""
        super().__init__(contract.CONTROLLER, **node_kw)
        prm = NodeParameters(self, control_params.node_specs())   # all read at start (read-only)
        try:   # before the driver's bus starts (its autostart waits for the executor)
            control_params.check(prm.values)
        except ValueError as exc:
            raise SystemExit(f"controller: {exc}") from None
        nested = prm.nested()
        # exo_model's joint ranges and knee geometry as declared (its file's, or -p's); the joints
        # are the contract's (model_params.load adds them)
        mp = {**model_params.load(), **{k: nested[k] for k in control_params.MODEL_KEYS}}
        cp = {k: v for k, v in nested.items() if k not in control_params.MODEL_KEYS}
        self.halt, self.recover = halt, recover
        self._modules_halted = False   # by this node's ESTOP, until a recover enables them again
        if host is None:
            self.core = Controller(contract.JOINTS, mp, cp)
        else:   # reads, writes and calls of self.core go to the cycle process from here on
            self.core = host.new("exo_control.controller:Controller", contract.JOINTS, mp, cp)
        self.joints, self.motors = self.core.joints, self.core.motors
        self.reference_hold_s = float(cp["reference_timeout_s"])
        try:   # what the driver's cycle thread calls: controller update, monitoring record
            args = (self.core, list(module_names))
            self.cycle_update = CycleUpdate(*args) if host is None else host.new(
                "exo_control.cycle_update:CycleUpdate", *args)
        except ValueError as exc:
            raise SystemExit(f"controller: {exc}") from None
        self.rejected_references = 0
        self.foreign_publishers = ""   # the reference topic's publishers when one was last refused
        self.gait_state_errors = 0   # /exo/gait_state messages without the fields (contract.GaitState)
        # the walking flag as last handed to the core: composed, each hand-over is a call into the
        # cycle process (answered there between two cycles), and the flag changes a few times a walk
        self._walking_handed = None
        # on a thread of their own: /exo/recover blocks this node's executor for a while, and the
        # reference must keep coming meanwhile. Every chunk is looked at (a NaN one must fault even
        # if a valid one follows it)
        self.io = FastSubscriptions("controller_io", context=self.context, namespace=self.get_namespace())
        # from enable on, one publisher's stream only (reference_source: the graph's integrity)
        self.source = ReferenceSource()
        self._publishers_at_lock: set[str] = set()
        self._publishers_looked_up = -math.inf   # monotonic s
        self.reference_topic = self.io.subscribe(JointTrajectory, contract.REFERENCE, self.on_reference, QoSProfile(
            depth=20, reliability=ReliabilityPolicy.RELIABLE), with_info=True).topic_name   # resolved
        self.io.subscribe(Float64MultiArray, contract.GAIT_STATE, self.on_gait_state,
                          QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.io.start()
        # /exo/motor_commands and /exo/joint_states: published by the driver's monitoring relay
        self.monitor_topics = [(contract.MOTOR_COMMANDS, self.motors), (contract.JOINT_STATES, self.joints)]
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.create_service(SetBool, contract.ENABLE, self.on_enable)
        self.create_service(Trigger, contract.ESTOP, self.on_estop)
        self.create_service(Trigger, contract.RESET, self.on_reset)
        self.create_service(Trigger, contract.RECOVER, self.on_recover)
        self._since = diagnostics.Delta()
        self._logged_transitions = 0
        self.create_timer(0.5, self.publish_diagnostics)
        self.get_logger().info(f"controller for {self.joints}, in the CAN driver's cycle")

    # ------------------------------------------------------------------ ROS inputs
    def on_reference(self, msg: JointTrajectory, info: dict):
        why = self.source.admit(info.get("publication_sequence_number"))
        if why:
            now = time.monotonic()
            if now - self._publishers_looked_up > 1.0:   # a graph query, not one per message of a flood
                self._publishers_looked_up = now
                self.foreign_publishers = self._other_publishers()
            self.get_logger().error(f"reference refused: {why}; {self.foreign_publishers}", throttle_duration_sec=1.0)
            return
        try:
            chunk = chunk_from_msg(msg, self.joints, self.reference_hold_s, self.get_clock().now().nanoseconds * 1e-9)
        except NonFiniteReference as exc:
            self.core.nonfinite_references += 1   # never used, and the next update faults on it
            self.get_logger().error(f"reference ignored: {exc}", throttle_duration_sec=1.0)
            return
        except ValueError as exc:
            self.rejected_references += 1
            self.get_logger().error(f"reference ignored: {exc}", throttle_duration_sec=1.0)
            return
        self.core.reference = chunk

    def on_gait_state(self, msg: Float64MultiArray):
        try:
            walking = contract.GaitState.from_msg(msg).walking
        except contract.GaitStateError as exc:   # the walking flag stays as it was
            self.gait_state_errors += 1
            self.get_logger().error(f"gait state ignored: {exc}", throttle_duration_sec=1.0)
            return
        if walking != self._walking_handed:
            self.core.walking = self._walking_handed = walking

    def _reference_publishers(self) -> dict[str, str]:
        """endpoint GID (hex) -> node of every publisher on the reference topic (the graph's view)."""
        return {bytes(i.endpoint_gid).hex(): f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.io.node.get_publishers_info_by_topic(self.reference_topic)}

    def _other_publishers(self) -> str:
        """The publishers on the reference topic, those new since the enable first (one line)."""
        now = self._reference_publishers()
        new = [f"{n} (gid {g[-12:]}, new since enable)" for g, n in now.items() if g not in self._publishers_at_lock]
        old = [f"{n} (gid {g[-12:]})" for g, n in now.items() if g in self._publishers_at_lock]
        return f"publishers on {self.reference_topic}: " + ", ".join(new + old)

    def _take_stream(self):
        """At a successful enable: the next reference's stream is obeyed (reference_source)."""
        self._publishers_at_lock = set(self._reference_publishers())
        self.source.lock()

    # ------------------------------------------------------------------ services
    def on_enable(self, request, response):
        if request.data and self._modules_halted and self.core.state not in (FAULT, ESTOP):
            # the ESTOP quick-stopped the modules (latched in the driver): torque again needs them
            # enabled, or the controller would stand over limp legs
            try:
                self.recover()
            except RuntimeError as exc:   # DriverError
                response.success = False
                response.message = f"the modules the ESTOP quick-stopped were not enabled again: {exc}"
                self.get_logger().error(response.message)
                return response
            self._modules_halted = False
        response.success, response.message = self.core.enable(request.data)
        if response.success and request.data:
            self._take_stream()
        elif response.success:
            self.source.release()
        self.get_logger().info(f"{self.get_namespace().rstrip('/')}/{contract.ENABLE} {request.data}: {response.message}")
        return response

    def on_estop(self, request, response):
        response.success, response.message = self.core.estop()
        self.halt()   # the modules quick-stop too
        self._modules_halted = True
        self.get_logger().error(response.message)
        return response

    def on_reset(self, request, response):
        response.success, response.message = self.core.reset()
        self.get_logger().info(f"{self.get_namespace().rstrip('/')}/{contract.RESET}: {response.message}")
        return response

    def on_recover(self, request, response):
        """After a fault: the driver's recover (fault reset, faulted or rebooted modules configured
        again and enabled, positions kept), then reset and enable with the soft start -- back to
        WALKING if the model still walks, without restarting the process."""
        core = self.core
        was = f"{core.state}: {core.sm.reason}"
        if core.state == ESTOP:
            response.success, response.message = False, "in ESTOP: an emergency stop is left by /exo/reset only"
            return response
        try:
            recovered = self.recover()
        except RuntimeError as exc:   # DriverError
            response.success, response.message = False, f"driver recover failed: {exc}"
            return response
        self._modules_halted = False
        ok, msg = core.reset_and_enable()
        if ok:
            self._take_stream()
        response.success = ok
        response.message = f"{was} -> driver: recovered {recovered or 'nothing'}; controller: {msg}"
        self.get_logger().warn(f"{self.get_namespace().rstrip('/')}/{contract.RECOVER}: {response.message}")
        return response

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self):
        """Level by exo_common.diagnostics' rules: ERROR in FAULT/ESTOP; STALE when the reference has
        gone quiet outside a fault (e.g. DISABLED, the model node stopped); WARN for torque clipped
        since the last report. The cycle's timing is the driver's (its /diagnostics)."""
        st = self.core.status(self._logged_transitions)   # composed: one request to the cycle process
        for prev, new, why in st.transitions:
            self.get_logger().warn(f"{prev} -> {new}: {why}")
        self._logged_transitions = st.transition_count
        late = st.reference_late
        quiet = "no reference ever" if late is None else (f"reference {late:.1f} s past its end" if late > 0 else "")
        clipped = self._since("clipped", st.clipped)
        foreign = self._since("foreign", self.source.refused)
        level, why = diagnostics.worst(
            (diagnostics.ERROR, "") if st.state in (ESTOP, FAULT) else (diagnostics.OK, ""),
            (diagnostics.ERROR, f"{foreign} references of a second publisher refused; {self.foreign_publishers}")
            if foreign else (diagnostics.OK, ""),
            (diagnostics.STALE, quiet) if quiet else (diagnostics.OK, ""),
            (diagnostics.WARN, f"torque clipped in {clipped} cycles") if clipped else (diagnostics.OK, ""))
        message = st.state + (f": {st.reason}" if st.reason else "") + (
            f" ({why})" if why and (level != diagnostics.ERROR or foreign) else "")
        d = diagnostic_status(contract.CONTROLLER_STATUS, "controller", level, message, (
            ("state", st.state), ("reason", st.reason), ("cycles", st.cycles),
            ("torque_clipped_cycles", st.clipped), ("driver_fault", st.driver_fault),
            ("nonfinite_references", st.nonfinite_references),
            ("rejected_references", self.rejected_references), ("gait_state_errors", self.gait_state_errors),
            ("foreign_references", self.source.refused), ("foreign_publishers", self.foreign_publishers),
            ("unnumbered_references", self.source.unnumbered)))
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[d]))

    def destroy_node(self):
        self.io.close()
        super().destroy_node()
