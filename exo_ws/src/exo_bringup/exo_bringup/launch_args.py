"""The launch file's arguments, parsed once, and the processes they give (rclpy- and launch-free).

``launch/exo.launch.py`` is a thin adapter over this module: it hands the text of every argument
to ``parse`` and starts what ``processes`` lists. Every argument is read by exactly one function
here, so ``emulate:=True`` cannot start the emulator and drive the real bus at once (launch's
IfCondition takes "True" and "1", a text comparison elsewhere took only "true").

The rules: the emulator runs exactly when ``emulate`` is true, and then the driver takes vcan0 and
nothing else; otherwise the driver takes can0 and no emulator runs. The driver configures and
enables the modules at start (autostart) only with an explicit ``enable_on_start:=true``; else
``ros2 lifecycle set /exo/can_driver configure`` / ``activate`` does, by hand.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from exo_common import profile as graph_profile

from .graph_description import Process, describe

TRUE, FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")

#: argument -> (default, description): the launch file declares these
ARGUMENTS = {
    "emulate": ("false", "module emulator on vcan0 instead of the modules on can0"),
    "enable_on_start": ("false", "configure and enable the modules at start (else ros2 lifecycle set, by hand)"),
    "profile": ("realtime", "graph profile: timeouts and rate (exo_common/config/graph.yaml)"),
    "record": ("true", "record the walk (recorder node)"),
    "bag": ("", "bag directory; '' = rosbag2_<date> here"),
    "can_log": ("", "CAN log of the driver (.log / .asc); '' = none"),
    "panel": ("true", "the operator panel (exo_panel, port 8080)"),
    "panel_host": ("127.0.0.1", "address the panel serves on; 0.0.0.0 = the exo's network (token for all)"),
    "discovery_range": ("LOCALHOST", "ROS_AUTOMATIC_DISCOVERY_RANGE of every node"),
    "static_peers": ("", "ROS_STATIC_PEERS: ';'-separated hosts let in beyond the range"),
}


@dataclass(frozen=True)
class LaunchArgs:
    emulate: bool
    enable_on_start: bool
    profile: str
    record: bool
    bag: str
    can_log: str
    panel: bool
    panel_host: str
    discovery_range: str
    static_peers: str


def parse_bool(name: str, text: str) -> bool:
    """A launch argument's boolean: true/1/yes/on or false/0/no/off, any case; else ValueError."""
    t = str(text).strip().lower()
    if t in TRUE:
        return True
    if t in FALSE:
        return False
    raise ValueError(f"launch argument {name}:={text!r}: give true or false (also 1/0, yes/no, on/off)")


def parse(raw: Mapping[str, str]) -> LaunchArgs:
    """LaunchArgs of the arguments' texts (missing ones: their defaults); ValueError, one line, for
    an unknown argument or a value it does not take."""
    unknown = sorted(set(raw) - set(ARGUMENTS))
    if unknown:
        raise ValueError(f"unknown launch arguments {unknown}; the arguments: {', '.join(ARGUMENTS)}")
    a = {k: str(raw.get(k, default)) for k, (default, _) in ARGUMENTS.items()}
    if a["profile"] not in graph_profile.names():
        raise ValueError(f"launch argument profile:={a['profile']!r}: one of {', '.join(graph_profile.names())}")
    rng = a["discovery_range"].strip().upper()
    if rng not in DISCOVERY_RANGES:
        raise ValueError(f"launch argument discovery_range:={a['discovery_range']!r}: one of {', '.join(DISCOVERY_RANGES)}")
    return LaunchArgs(parse_bool("emulate", a["emulate"]), parse_bool("enable_on_start", a["enable_on_start"]),
                      a["profile"], parse_bool("record", a["record"]), a["bag"], a["can_log"],
                      parse_bool("panel", a["panel"]), a["panel_host"], rng, a["static_peers"])


def environment(a: LaunchArgs) -> dict[str, str]:
    """The environment every process of the graph gets (discovery: docs/architecture.md, the graph's threat)."""
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": a.discovery_range, "ROS_STATIC_PEERS": a.static_peers}


def processes(a: LaunchArgs) -> dict[str, Process]:
    """name -> Process of the graph the arguments ``a`` describe (graph_description.describe on can0,
    or vcan0 with the emulator), with the recorder and the panel as asked."""
    out = describe("vcan" if a.emulate else "can", a.profile, autostart=a.enable_on_start, can_log=a.can_log)
    if a.panel:
        out["exo_panel"] = Process("exo_panel", "exo_panel", (("exo_panel", "exo_panel.yaml"),), {"host": a.panel_host})
    if a.record:
        out["recorder"] = Process("exo_bringup", "recorder", (("exo_bringup", "recorder.yaml"),), {"output": a.bag})
    return out
