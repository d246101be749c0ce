"""The package's parameter file as ROS parameters of its nodes (rclpy)."""
from __future__ import annotations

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

