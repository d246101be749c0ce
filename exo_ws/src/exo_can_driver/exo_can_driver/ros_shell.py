"""The package's parameter file as ROS parameters of its nodes (rclpy through exo_common.parameters)."""
from __future__ import annotations

from exo_common.param_spec import Spec, is_list, specs_from_file
from exo_common.parameters import NodeParameters

from . import config


def bus_specs() -> list[Spec]:
    """One spec per key of config/can_driver.yaml (names with dots: realtime.priority, modules.bus),
    described by the file's comments, with config.RULES; all read at start (read-only)."""
    return specs_from_file(config.config_path(), config.RULES)


def declare_bus_parameters(node, extra=()) -> NodeParameters:
    """Every entry of config/can_driver.yaml becomes a parameter of ``node`` with the file's value
    as default, plus the specs ``extra`` (the node's own); --ros-args --params-file / -p override
    them as usual, and a value the rules refuse ends the node with one line (SystemExit)."""
    return NodeParameters(node, [*bus_specs(), *extra])


def bus_config(node) -> config.BusConfig:
    """The BusConfig of ``node``'s parameters; SystemExit (one line) where they do not fit together."""
    names = config.flatten(config.raw()).keys()
    flat = {n: node.get_parameter(n).value for n in names}
    try:
        return config.from_dict(config.unflatten({n: list(v) if is_list(v) else v for n, v in flat.items()}))
    except ValueError as exc:
        raise SystemExit(f"{node.get_name()}: {exc}") from None
