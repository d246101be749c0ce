"""What the suite's ROS 2 shells share (rclpy): ``run`` (a node's main) and high-rate
subscriptions on a minimal node with its own executor thread.

rclpy's executor rebuilds its wait set from every entity of a node (publishers' and subscriptions'
QoS event handlers, parameter services, timers, services) on each wake-up; a node receiving two
500 Hz topics spent ~40 % of a CPU in that alone (measured with yappi). The high-rate
subscriptions therefore live on a second node with nothing else (no parameter services, no
rosout), spun by its own SingleThreadedExecutor thread.
"""
from __future__ import annotations

import threading

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def guarded_tick(node, fn):
    """Wrap a loop-thread callback that publishes: at shutdown rclpy invalidates the context before
    the node's loop thread stops, and a publish then raises; that one case is not an error."""
    def tick(now):
        try:
            fn(now)
        except RCLError:
            if node.context.ok():
                raise
    return tick


def run(node_cls, args=None) -> None:
    """rclpy.init, spin one node of ``node_cls`` single-threaded, clean shutdown on Ctrl-C/SIGTERM.
    (rclpy's MultiThreadedExecutor alone burnt ~45 % of a CPU idling in the UML guest.)"""
    rclpy.init(args=args)
    node = None
    try:
        node = node_cls()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


class FastSubscriptions:
    def __init__(self, name: str, context=None):
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False,
                                      enable_rosout=False)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=f"{name}-io", daemon=True)

    def subscribe(self, msg_type, topic, callback, qos):
        return self.node.create_subscription(msg_type, topic, callback, qos)

    def start(self):
        self._thread.start()
        return self

    def _spin(self):
        while not self._stop.is_set() and self.node.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - context shutting down under us
                if self.node.context.ok():
                    raise
                return

    def close(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        self.node.destroy_node()
