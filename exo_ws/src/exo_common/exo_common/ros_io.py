"""What the suite's ROS 2 shells share (rclpy): ``run`` (a node's main) and high-rate
subscriptions on a minimal node with its own executor thread; a /diagnostics status builder; a
service call with retry (``call_service``). (Publishing off a real-time thread: monitor_relay.)

rclpy's executor rebuilds its wait set from every entity of a node (publishers' and subscriptions'
QoS event handlers, parameter services, timers, services) on each wake-up; a node receiving two
500 Hz topics spent ~40 % of a CPU in that alone (measured with yappi). The high-rate
subscriptions therefore live on a second node with nothing else (no parameter services, no
rosout), taken by a plain wait-set loop on their own thread.
"""
from __future__ import annotations

import difflib
import os
import sys
import threading
import time
import traceback

import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from . import leave_realtime, os_thread
from .polling import poll_until


def guarded_tick(node, fn):
    """Wrap a callback of a thread of its own (a loop, a publisher thread) that publishes: at
    shutdown rclpy invalidates the context before that thread stops, and a publish then raises;
    that one case is not an error."""
    def tick(now):
        try:
            fn(now)
        except RCLError:
            if node.context.ok():
                raise
    return tick


def stamp_msg(t: float, cls=Time):
    """builtin_interfaces/Time (or ``cls`` = Duration) of ``t`` s (nanosec in 0..999999999)."""
    sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
    return cls(sec=sec, nanosec=nanosec)


def diagnostic_status(name: str, hardware_id: str, level: int, message: str, values) -> DiagnosticStatus:
    """A diagnostic_msgs/DiagnosticStatus; ``level`` one of exo_common.diagnostics' (int),
    ``values`` (key, value) pairs, values as text."""
    return DiagnosticStatus(name=name, hardware_id=hardware_id, level=bytes([level]), message=message,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values])


class ServiceError(RuntimeError):
    """A service that did not appear or did not answer (the message says which, in one line)."""


def call_service(node, srv_type, name: str, request, timeout_s: float = 20.0, attempt_s: float = 5.0):
    """The response of service ``name`` (type ``srv_type``) to ``request``, called from ``node``,
    whose executor spins on another thread. Waits up to ``timeout_s`` s for the service, then calls
    it, again after each ``attempt_s`` s without an answer (the first call right after discovery can
    be lost) while ``timeout_s`` s have not passed; ``attempt_s`` >= ``timeout_s`` = one call. A call
    that acts again when retried (an init) needs an ``attempt_s`` longer than it can take. Raises
    ServiceError."""
    cli = node.create_client(srv_type, name)
    if not cli.wait_for_service(timeout_sec=timeout_s):
        raise ServiceError(f"service {name} did not appear within {timeout_s} s")
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        fut = cli.call_async(request)
        if poll_until(fut.done, attempt_s, step_s=0.01):
            return fut.result()
    raise ServiceError(f"service {name} did not answer within {timeout_s} s")


def run(node_cls, args=None):
    """rclpy.init, spin one node of ``node_cls`` single-threaded, clean shutdown on Ctrl-C/SIGTERM;
    returns the node (destroyed) for its exit status. (rclpy's MultiThreadedExecutor alone burnt
    ~45 % of a CPU idling in the UML guest.)"""
    nodes = run_nodes(lambda: [node_cls()], args)
    return nodes[0] if nodes else None


def check_overrides(nodes) -> None:
    """SystemExit with one line when a -p / --params-file value names a parameter no node of this
    process has (a typo, or the nested name given short: speed_m_s for gait.speed_m_s): rclpy
    would ignore it, and the node run with its default. The closest declared names are suggested."""
    declared = {n for node in nodes for n in node._parameters}
    given = {n for node in nodes for n in node._parameter_overrides}
    unknown = sorted(n for n in given - declared if not n.startswith("qos_overrides."))
    if unknown:
        hints = []
        for n in unknown:
            near = [d for d in declared if d.endswith("." + n)] or difflib.get_close_matches(n, declared, 1, 0.6)
            hints.append(f"{n}" + (f" (did you mean {' or '.join(sorted(near))}?)" if near else ""))
        names = ", ".join(node.get_name() for node in nodes)
        raise SystemExit(f"{os.path.basename(sys.argv[0])}: no parameter {'; '.join(hints)} in {names}: "
                         "`ros2 param list` on a running node shows its parameters")


def run_nodes(build, args=None):
    """rclpy.init, ``build()`` -> the nodes of this process (composed in one SingleThreadedExecutor;
    rclpy.experimental.EventsExecutor was tried: the control process's spin never ran its timers,
    docs/known-issues.md), spin, clean
    shutdown on Ctrl-C/SIGTERM; returns the nodes (destroyed in the order ``build`` gave them, so
    a node whose threads use a later node's publishers stops them first). A node refusing its
    parameters ends the process by SystemExit with one line (exo_common.parameters); so does a
    command line rcl cannot parse (e.g. a -p value that is not YAML)."""
    try:
        rclpy.init(args=args)
    except RCLError as exc:   # the user's command line, not a crash: no traceback
        raise SystemExit(f"{os.path.basename(sys.argv[0])}: {exc}") from None
    nodes = []
    try:
        nodes = list(build())
        check_overrides(nodes)
        ex = rclpy.executors.SingleThreadedExecutor()
        for n in nodes:
            ex.add_node(n)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in nodes:   # a node's bus cycle stops at its own priority (an orderly stop of the modules)
            n.destroy_node()
        # the rest of the shutdown (rclpy's and DDS's threads ending) at normal priority: leave_realtime
        leave_realtime.leave_fifo(all_threads=True)
        if rclpy.ok():
            rclpy.shutdown()
    return nodes


class FastSubscriptions:
    """High-rate subscriptions taken by a wait-set loop on their own thread.

    rclpy's executor costs ~190 us of CPU per received message here (tasks, futures, the wait set
    rebuilt from every entity of the node); waiting on these subscriptions alone and taking the
    messages directly costs ~75 us, ~50 us with ``raw=True`` (serialized CDR bytes, no Python
    message built) -- measured with 3 x 500 Hz JointState. Callbacks run on this thread, in order
    of arrival per topic; all queued messages are delivered (a depth-1 QoS keeps only the newest).
    """

    def __init__(self, name: str, context=None, namespace: str | None = None):
        """``namespace``: the node's (give the owning node's ``get_namespace()``, so that relative
        topic names resolve as the owner's do); None = the process's (``-r __ns:=``) or the root."""
        self.node = rclpy.create_node(name, context=context, namespace=namespace, start_parameter_services=False,
                                      enable_rosout=False)
        self._subs: list[tuple[object, object, bool, bool]] = []
        self.callback_errors = 0
        self._stop = threading.Event()
        self._thread = os_thread.Thread(target=self._spin, name=f"{name}-io", daemon=True)

    def subscribe(self, msg_type, topic, callback, qos, raw: bool = False, with_info: bool = False):
        """``callback(msg)``; with ``raw`` it gets the serialized bytes (rclpy.serialization), with
        ``with_info`` also the middleware's message info (``callback(msg, info)``: a dict with
        'source_timestamp' and 'received_timestamp' in ns). May be called while running."""
        sub = self.node.create_subscription(msg_type, topic, callback, qos, raw=raw)
        self._subs = self._subs + [(sub, callback, raw, with_info)]  # a new list: the loop reads it unlocked
        return sub

    def start(self):
        self._thread.start()
        return self

    def _spin(self):
        ctx = self.node.context
        ws, size = None, -1
        while not self._stop.is_set() and ctx.ok():
            subs = self._subs
            if not subs:   # rcl refuses to wait on an empty wait set
                self._stop.wait(0.05)
                continue
            try:
                if len(subs) != size:  # subscriptions added: a wait set of the new size
                    ws, size = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, ctx.handle), len(subs)
                ws.clear_entities()
                for sub, *_ in subs:
                    ws.add_subscription(sub.handle)
                ws.wait(100_000_000)  # ns; wakes up to look at the stop flag
                for sub, callback, raw, with_info in subs:
                    while not self._stop.is_set():
                        taken = sub.handle.take_message(sub.msg_type, raw)
                        if taken is None:
                            break
                        try:
                            if with_info:
                                callback(taken[0], taken[1])
                            else:
                                callback(taken[0])
                        except Exception:  # noqa: BLE001 - one bad message must not end the input stream
                            self.callback_errors += 1
                            self.node.get_logger().error(
                                f"callback of {sub.topic_name} failed ({self.callback_errors} so far):\n"
                                + traceback.format_exc(), throttle_duration_sec=1.0)
            except Exception:  # noqa: BLE001 - context shutting down under us
                if ctx.ok() and not self._stop.is_set():
                    raise
                return

    def close(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        self.node.destroy_node()
