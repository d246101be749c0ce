"""ROS 2 shell of the model: publishes the gait reference with feed-forward torques (exo_model.walk)
as trajectory chunks (exo_model.reference_stream).

Publishes at ``model_node.publish_rate_hz`` (<= 50 Hz; own thread, absolute deadlines):
Topics and services are the graph's contract (exo_common.contract), relative names that resolve in
the node's namespace (the graph's: /exo):
- /exo/reference (trajectory_msgs/JointTrajectory): the points every ``point_period_s`` from the
  last one at or before now to now + ``horizon_s`` (>= 2 publish periods); joint_names = the
  contract's joints, positions rad, velocities rad/s, accelerations rad/s^2, effort = feed-forward joint
  torque N m (Lagrange dynamics of the current support phase x assist ratio); header stamp = the
  absolute time (ROS clock) of time_from_start = 0, the first point's. The controller samples it
  at its cycle rate (exo_control.trajectory).
- /exo/gait_state (std_msgs/Float64MultiArray; same rate) for the walk's sample at now, not the
  look-ahead: contract.GaitState (phase, support, walking, strides, blend, speed_m_s,
  assist_ratio), one layout dim per field labelled with its name; read it with GaitState.from_msg.
- /diagnostics (2 Hz): state, speed, strides, loop period p50/p99/max (levels: exo_common.diagnostics).
Services: ~/start, ~/stop (std_srvs/Trigger). Parameters: every key of config/exo_model.yaml
under its own name (exo_model.node_parameters), so ``--params-file exo_model.yaml`` applies the
file; ``gait.speed_m_s``, ``model_node.assist_ratio`` and ``model_node.load`` (suspended | ground |
ground_paper) may change at run time (applied at the next stride boundary, smoothly), the others
are read at start (read-only).
The walk runs ahead of wall time by the horizon: start, stop, speed and assist take effect at the
walk's clock, up to horizon_s + point_period_s later in wall time than the call.
"""
from __future__ import annotations

import itertools
import threading
from collections import deque

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_common import contract, diagnostics
from exo_common.parameters import NodeParameters
from exo_common.periodic import PeriodicLoop
from exo_common.ros_io import diagnostic_status, guarded_tick, run, stamp_msg

from . import node_parameters
from .reference_stream import ReferenceStream, StreamChunk
from .walk import WalkReference


class ChunkMessages:
    """/exo/reference messages of a ReferenceStream's chunks, each point's message built once.

    Consecutive chunks share all but their newest points (StreamChunk.first: a grid index is one
    sample in every chunk), so at 50 Hz a chunk of 0.4 s in 10 ms points builds the 2 points new
    since the last chunk and re-times the others (time_from_start from the chunk's start). The messages are
    filled anew for every chunk: publish one before asking for the next."""

    def __init__(self):
        self._points: deque = deque()   # (grid index, JointTrajectoryPoint), indices consecutive
        self._offsets: list = []        # Duration of i point periods (the same grid in every chunk)

    def message(self, c: StreamChunk) -> JointTrajectory:
        n, pts = len(c.t), self._points
        while len(self._offsets) < n:
            self._offsets.append(stamp_msg(c.t[len(self._offsets)], Duration))
        while pts and pts[0][0] < c.first:
            pts.popleft()
        if pts and pts[0][0] > c.first:   # never (a chunk's first index does not go back): rebuild
            pts.clear()
        for k in range(pts[-1][0] + 1 if pts else c.first, c.first + n):
            i = k - c.first
            pts.append((k, JointTrajectoryPoint(positions=c.position[i].tolist(), velocities=c.velocity[i].tolist(),
                                                accelerations=c.acceleration[i].tolist(),
                                                effort=c.effort[i].tolist())))
        points = [p for _, p in itertools.islice(pts, n)]   # a clock stepped back: a shorter chunk
        for p, offset in zip(points, self._offsets):
            p.time_from_start = offset
        return JointTrajectory(header=Header(stamp=stamp_msg(c.start)), joint_names=list(c.joints), points=points)


class ModelNode(Node):
    def __init__(self, **node_kw):
        """``node_kw``: rclpy Node's (a context of its own, parameter_overrides: tests)."""
        super().__init__(contract.MODEL_NODE, **node_kw)
        self.parameters = NodeParameters(self, node_parameters.specs())
        try:
            node_parameters.check(self.parameters.values)
        except ValueError as exc:
            raise SystemExit(f"model_node: {exc}") from None
        p = {**self.parameters.nested(), "joints": list(contract.JOINTS)}   # the joints: the contract's
        mp = p["model_node"]
        try:   # the data files named by the parameters, the model's own checks
            self.walk = WalkReference(p)
        except (ValueError, OSError) as exc:
            raise SystemExit(f"model_node: {exc}") from None
        self.stream = ReferenceStream(self.walk, mp["horizon_s"], mp["point_period_s"], mp["step_s"])
        self.messages = ChunkMessages()
        self.dt = 1.0 / mp["publish_rate_hz"]
        self._lock = threading.Lock()   # the walk: stepped by the loop thread, commanded by services
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.ref_pub = self.create_publisher(JointTrajectory, contract.REFERENCE, qos)
        self.state_pub = self.create_publisher(Float64MultiArray, contract.GAIT_STATE, qos)
        start, stop = contract.MODEL_SERVICES
        self.create_service(Trigger, contract.node_private(start), self.on_start)
        self.create_service(Trigger, contract.node_private(stop), self.on_stop)
        self.parameters.on_change(self.on_parameter)
        if mp["start_walking"]:
            self.walk.start()
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self._since = diagnostics.Delta()
        self.last = None   # the walk's sample at now of the latest chunk (walk.Sample)
        self.create_timer(0.5, self.publish_diagnostics)
        self.loop = PeriodicLoop(self.dt, guarded_tick(self, self.tick), "model",
                                 priority=mp["loop_priority"]).start()
        self.get_logger().info(f"gait reference: chunks of {mp['horizon_s']} s every {mp['point_period_s']} s at "
                               f"{mp['publish_rate_hz']:g} Hz, {self.walk.speed} m/s, assist {self.walk.assist}, "
                               f"load {self.walk.load}")

    def tick(self, _monotonic: float):
        with self._lock:
            c = self.stream.chunk(self.get_clock().now().nanoseconds * 1e-9)
        if not self.context.ok():
            return
        self.ref_pub.publish(self.messages.message(c))
        s = self.last = c.current
        self.state_pub.publish(contract.GaitState(
            phase=s.phase, support=int(s.support), walking=bool(s.walking), strides=int(s.stride), blend=s.blend,
            speed_m_s=s.speed, assist_ratio=s.assist).to_msg())

    def publish_diagnostics(self):
        """OK, or WARN when the reference loop is behind its budget (exo_common.diagnostics)."""
        t, s = self.loop.timing(), self.last
        level, why = diagnostics.loop_finding(t, self.dt, self._since("missed", t["missed"]))
        state = "no step yet" if s is None else ("walking" if s.walking else "standing")
        values = [("state", state), ("loop_priority", self.loop.priority_report),
                  ("speed_m_s", self.walk.speed), ("assist_ratio", self.walk.assist),
                  ("load", self.walk.load), ("period_p50_ms", f"{t['p50_ms']:.3f}"),
                  ("period_p99_ms", f"{t['p99_ms']:.3f}"), ("period_max_ms", f"{t['max_ms']:.3f}"),
                  ("missed", t["missed"]), ("cycles", self.loop.cycles),
                  ("walk_ahead_s", f"{self.walk.t - (s.t if s is not None else 0.0):.3f}"),
                  ("skipped_s", f"{self.stream.skipped_s:.3f}")]
        if s is not None:
            values += [("strides", s.stride), ("phase", f"{s.phase:.3f}"), ("blend", f"{s.blend:.3f}")]
        d = diagnostic_status(contract.MODEL_STATUS, "model", level, state + (f" ({why})" if why else ""), values)
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[d]))

    def on_start(self, request, response):
        with self._lock:
            self.walk.start()
        response.success, response.message = True, f"walking at {self.walk.speed} m/s (ramping in)"
        return response

    def on_stop(self, request, response):
        with self._lock:
            self.walk.stop()
        response.success, response.message = True, "stopping at the next stride boundary (ramping out)"
        return response

    def on_parameter(self, name, value):
        """A run-time change of a settable parameter (validated already; the walk applies it at the
        next stride boundary). ValueError refuses it."""
        setter = {node_parameters.SPEED: self.walk.set_speed, node_parameters.ASSIST: self.walk.set_assist,
                  node_parameters.LOAD: self.walk.set_load}.get(name)
        if setter is not None:
            with self._lock:
                setter(value)

    def destroy_node(self):
        self.loop.stop()
        super().destroy_node()


def main(args=None):
    run(ModelNode, args)


if __name__ == "__main__":
    main()
