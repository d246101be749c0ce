"""What the package's ROS 2 nodes share: the parameter file as node parameters, and main()."""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException

from . import config


def declare_bus_parameters(node, extra: dict | None = None) -> None:
    """Every entry of config/can_driver.yaml becomes a parameter of ``node`` with the file's value
    as default; --ros-args --params-file / -p override them as usual."""
    for name, value in {**config.flatten(config.raw()), **(extra or {})}.items():
        node.declare_parameter(name, value)


def bus_config(node) -> config.BusConfig:
    names = config.flatten(config.raw()).keys()
    flat = {n: node.get_parameter(n).value for n in names}
    return config.from_dict(config.unflatten(flat))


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
