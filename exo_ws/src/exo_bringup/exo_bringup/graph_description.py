"""The node graph as data: which processes run, with which parameters, on which bus (rclpy- and
launch-free). The one description behind exo-bringup, the demo, the tests' graphs (bringup.node_commands
turns it into command lines) and the launch file (launch_args.processes adds its recorder and panel).

Buses (``bus``):
    can      the real modules on can0 (can1): no emulator; the model node's load ``ground``
    vcan     the module emulator as its own process on vcan0 (vcan1); load ``suspended`` (the
             emulated modules are the exo on a test stand, legs in the air)
    virtual  python-can's virtual bus, the emulated modules inside the control process; ``suspended``

Every process gets the graph profile's values (exo_common.profile) over its packages' parameter
files; the bus cycle's rate is ``rate_hz``, else the profile's. ``buses`` 2 puts each leg on its own
bus. Parameter values are Python values (units as in the files: s, Hz, m/s).
"""
from __future__ import annotations

from dataclasses import dataclass

from exo_common import profile as graph_profile

BUSES = ("can", "vcan", "virtual")
CHANNELS = {"can": ["can0", "can1"], "vcan": ["vcan0", "vcan1"], "virtual": ["exo0", "exo1"]}
DRIVER_FILE, CONTROL_FILE = ("exo_can_driver", "can_driver.yaml"), ("exo_control", "exo_control.yaml")


@dataclass(frozen=True)
class Process:
    """One process: ``files`` (package, file) parameter files in order, then ``parameters``."""
    package: str
    executable: str
    files: tuple
    parameters: dict


def channels(bus: str, buses: int = 1) -> list[str]:
    """The CAN channels of a graph on ``bus`` with ``buses`` buses (the virtual bus alone is 'exo')."""
    if bus not in BUSES:
        raise ValueError(f"bus {bus!r}: one of {', '.join(BUSES)}")
    if buses not in (1, 2):
        raise ValueError(f"buses must be 1 or 2, got {buses}")
    return ["exo"] if (bus, buses) == ("virtual", 1) else CHANNELS[bus][:buses]


def describe(bus: str, profile: str = "simulation", rate_hz: float | None = None, buses: int = 1,
             speed: float | None = None, autostart: bool = True, can_log: str = "") -> dict[str, Process]:
    """name -> Process of the graph (see the module docstring); ``speed`` m/s (None: the file's),
    ``autostart``: the driver configures and enables the modules at start, ``can_log`` its CAN
    log ('' none)."""
    prof = graph_profile.load(profile)
    chans = channels(bus, buses)
    layout = {"channels": chans, **({"modules.bus": [0, 0, 1, 1]} if buses == 2 else {})}
    model = {"model_node.load": "ground" if bus == "can" else "suspended",
             **({"gait.speed_m_s": float(speed)} if speed is not None else {}), **prof.parameters("model_node")}
    out = {"model_node": Process("exo_model", "model_node", (("exo_model", "exo_model.yaml"),), model)}
    if bus == "vcan":
        out["module_emulator"] = Process("exo_module_sim", "module_emulator", (DRIVER_FILE,), {
            "interface": "socketcan", **layout, **prof.parameters("module_emulator", rate_hz)})
    # the CAN driver and the controller composed in one process: the controller's update runs in
    # the driver's bus cycle; both files apply to both nodes ('/**'), each declares its own keys
    out["control_process"] = Process("exo_bringup", "control_process", (DRIVER_FILE, CONTROL_FILE), {
        "interface": "virtual" if bus == "virtual" else "socketcan", **layout,
        "emulate_modules": bus == "virtual", "autostart": bool(autostart),
        **({"can_log": can_log} if can_log else {}), **prof.parameters("control_process", rate_hz)})
    return out
