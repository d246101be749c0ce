"""The graph probe: a node in the caller's process that records what the node graph publishes
(subscriptions, in memory), keeps the latest /diagnostics status of every name, and calls the
graph's services; ``start_walking`` takes a started graph to WALKING. Used by the demo (demo.py)
and by the tests' walking graph (tests/rig.py)."""
from __future__ import annotations

import threading
import time
from array import array

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from exo_common import contract
from exo_common.contract import GaitState
from exo_common.polling import poll_until
from exo_common.ros_io import FastSubscriptions, call_service
from exo_common.stamps import stamp_s

from .bringup import Graph


def reference_points(chunks, n_joints: int) -> list[tuple[float, list[float]]]:
    """(s since the epoch, joint positions) of the points of /exo/reference chunks (JointTrajectory:
    header stamp + time_from_start), in time order; where chunks overlap, the later chunk's point.
    Points without ``n_joints`` positions (not the model's) are left out."""
    points = {}
    for m in chunks:
        t0 = stamp_s(m.header)
        for pt in m.points:
            if len(pt.positions) == n_joints:
                t = t0 + pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9
                points[round(t, 6)] = list(pt.positions)
    return sorted(points.items())


def joint_series(messages, fields: tuple[str, ...], t_from: float, t_to: float):
    """(stamps, {field: values[n, joints]}) of the JointState ``messages`` ((receive time, message)
    pairs) stamped within [t_from, t_to] (s since the epoch); a value a message lacks is NaN."""
    stamps, values = array("d"), {f: array("d") for f in fields}
    width = None
    for _, m in messages:
        s = stamp_s(m.header)
        if not t_from <= s <= t_to:
            continue
        width = width or len(m.name)
        stamps.append(s)
        for f in fields:
            seq = getattr(m, f)
            values[f].extend(float(seq[i]) if i < len(seq) else float("nan") for i in range(width))
    return (np.frombuffer(stamps), {f: np.frombuffer(v).reshape(-1, width or 1) for f, v in values.items()})


class Collector:
    """A node in the caller's process (the demo's, a test's) recording what the graph publishes (in
    memory), in the graph's ``namespace`` (its topics and services by their relative names,
    exo_common.contract).

    The three 500 Hz topics are taken serialized (FastSubscriptions, raw) and decoded only after
    the walk, by ``stop_recording``: decoding them live cost this process half a CPU, which the
    graph's own 500 Hz loops then missed on a 2-core machine."""

    HIGH_RATE = {"ref": (JointTrajectory, contract.REFERENCE), "js": (JointState, contract.JOINT_STATES),
                 "ms": (JointState, contract.MOTOR_STATES), "cmd": (JointState, contract.MOTOR_COMMANDS)}

    def __init__(self, joints=contract.JOINTS, name: str = "exo_demo", namespace: str = contract.NAMESPACE):
        self.namespace = contract.ros_namespace(namespace)
        self.node = rclpy.create_node(name, namespace=self.namespace)
        self.joints = list(joints)
        self.motors = [contract.motor_name(j) for j in joints]
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.raw: dict[str, list[tuple[float, bytes]]] = {k: [] for k in self.HIGH_RATE}  # (receive time, CDR)
        self._decoded = {k: [] for k in self.HIGH_RATE}
        self.gait: list[tuple[float, GaitState]] = []   # (receive time s, the model's gait state)
        self.diag: dict[str, object] = {}
        self.transitions: list[str] = []
        self.io = FastSubscriptions(f"{name}_io", namespace=self.namespace)
        for key, (msg_type, topic) in self.HIGH_RATE.items():
            self.io.subscribe(msg_type, topic, lambda b, out=self.raw[key]: out.append((time.time(), b)), qos, raw=True)
        self.io.start()
        n = self.node
        n.create_subscription(Float64MultiArray, contract.GAIT_STATE, lambda m: self.gait.append(
            (time.time(), GaitState.from_msg(m))), qos)
        n.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag, 100)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(n)
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._spin, daemon=True)
        self._th.start()

    def received(self, key: str) -> int:
        return len(self.raw[key])

    def messages(self, key: str) -> list[tuple[float, object]]:
        """(receive time s, message) of every ``key`` message so far, decoded on first request."""
        done, raw = self._decoded[key], self.raw[key]
        msg_type = self.HIGH_RATE[key][0]
        done.extend((t, deserialize_message(b, msg_type)) for t, b in raw[len(done):len(raw)])
        return done

    def stream(self, key: str):
        """(receive time s, message) of every ``key`` message so far, decoded one at a time and not
        kept (for one pass over a long walk: decoded all at once, a message takes ~2.5 KB)."""
        msg_type = self.HIGH_RATE[key][0]
        for t, b in self.raw[key][:]:
            yield t, deserialize_message(b, msg_type)

    @property
    def ref(self):
        """(s since the epoch, joint positions) of every point of every /exo/reference chunk."""
        return reference_points((m for _, m in self.messages("ref")), len(self.joints))

    @property
    def js(self):
        """(stamp s, joint positions, joint torques) of /exo/joint_states."""
        return [(stamp_s(m.header), list(m.position), list(m.effort)) for _, m in self.messages("js")]

    @property
    def ms(self):
        """(stamp s, module torques) of /exo/motor_states."""
        return [(stamp_s(m.header), list(m.effort)) for _, m in self.messages("ms")]

    def _spin(self):
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg):
        for st in msg.status:
            old = self.diag.get(st.name)
            if st.level == b"\x02" and (old is None or old.level != b"\x02"):
                self.transitions.append(f"{st.name}: {st.message}")
            self.diag[st.name] = st

    def value(self, name, key):
        st = self.diag.get(name)
        return None if st is None else {kv.key: kv.value for kv in st.values}.get(key)

    @property
    def gait_state(self) -> GaitState | None:
        """The newest gait state received (None before the first)."""
        return self.gait[-1][1] if self.gait else None

    def call(self, srv_type, name, request, timeout=20.0):
        """The response of service ``name`` (relative: in the graph's namespace, e.g. contract.ENABLE); retried (ros_io.call_service); raises ServiceError
        (a RuntimeError)."""
        return call_service(self.node, srv_type, name, request, timeout_s=timeout, attempt_s=5.0)

    def stop_recording(self):
        """Stop receiving (what was received stays as it is while it is evaluated)."""
        if not self._stop.is_set():
            self._stop.set()
            self._th.join(timeout=2)
            self.io.close()

    def close(self):
        self.stop_recording()
        self.node.destroy_node()


def wait(pred, timeout, what, graph):
    """Until ``pred()`` (polled every 50 ms); RuntimeError (one line) after ``timeout`` s or as soon
    as a process of ``graph`` ended."""
    def alive():
        dead = graph.dead()
        if dead:
            raise RuntimeError(f"while waiting for {what}: {', '.join(dead)} ended")
    if not poll_until(pred, timeout, step_s=0.05, check=alive):
        raise RuntimeError(f"timed out after {timeout} s waiting for {what}; see the logs in {graph.log_dir}")


def recording_every_topic(c: Collector) -> bool:
    """The recorder's /diagnostics say every topic it records (but the optional ones) has received messages."""
    st = c.diag.get(contract.RECORDER_STATUS)
    if st is None:
        return False
    values = {kv.key: kv.value for kv in st.values}
    optional = values.get("optional_topics", "").split()   # may stay silent (operator_events)
    counts = [int(v) for k, v in values.items() if k.endswith(" received") and k[: -len(" received")] not in optional]
    return bool(counts) and all(n > 0 for n in counts)


def start_walking(c: Collector, graph: Graph, record: bool, start_timeout_s: float) -> float:
    """Wait for the graph (enabled modules, references and joint states, and with ``record`` every
    topic in the bag; each up to ``start_timeout_s``, the graph profile's; a module that faulted
    meanwhile gets one ~/recover of the driver, printed, and stays among ``c.transitions``), enable the controller,
    start the model's gait and wait for the ramp-in to end. Returns when the gait was started
    (time.time()). Used by the demo and by the tests' walking graph (tests/rig.py)."""
    drv = [contract.driver_status(m) for m in c.motors]
    wait(lambda: all(c.value(n, "cia402") == "OPERATION ENABLED" for n in drv),
         start_timeout_s, "the modules to be OPERATION ENABLED", graph)
    wait(lambda: c.received("ref") > 20 and c.received("js") > 20, start_timeout_s, "references and joint states",
         graph)
    ctl = contract.CONTROLLER_STATUS   # and the controller has them too (DDS matches each pair on its own)
    wait(lambda: ctl in c.diag and "no reference" not in c.diag[ctl].message, start_timeout_s,
         "the controller's first reference", graph)
    if record:   # no walk before its recording is on: every configured topic has reached the bag
        wait(lambda: recording_every_topic(c), start_timeout_s, "the recorder to record every topic", graph)
    def ok(n):
        return c.diag[n].level != b"\x02" and c.value(n, "cia402") == "OPERATION ENABLED"
    faulted = [m for m, n in zip(c.motors, drv) if not ok(n)]
    if faulted:   # before any walk, as an operator would: one ~/recover, said and kept among the faults
        print(f"exo-demo: {', '.join(faulted)} faulted while the graph started "
              f"({c.diag[contract.driver_status(faulted[0])].message}); the driver's ~/recover, once", flush=True)
        r = c.call(Trigger, contract.private(contract.CAN_DRIVER, "recover"), Trigger.Request())
        if not r.success:
            raise RuntimeError(f"the driver's ~/recover refused: {r.message}")
        wait(lambda: all(ok(n) for n in drv), start_timeout_s, "the modules to be OPERATION ENABLED again", graph)
    r = c.call(SetBool, contract.ENABLE, SetBool.Request(data=True))
    if not r.success:
        raise RuntimeError(f"{contract.resolve(contract.ENABLE, c.namespace)} refused: {r.message}")
    print("exo-demo: modules enabled, controller STANDING; walking")
    c.call(Trigger, contract.private(contract.MODEL_NODE, "start"), Trigger.Request())
    t0 = time.time()
    wait(lambda: c.gait and c.gait_state.blend >= 1.0, 30, "the ramp-in", graph)
    return t0
