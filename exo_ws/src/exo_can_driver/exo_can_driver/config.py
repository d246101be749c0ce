"""The driver's and emulator's parameter file (config/can_driver.yaml), the one place that defines
node ids, bus layout, timing and scaling, read by the library and by both nodes. The module names
it lists (``modules.names``: the index of the per-module lists) must be the graph's modules
(exo_common.contract.MOTORS; a subset, in any order, for a test bench).

``RULES``: what each of its keys allows (the nodes' parameter descriptors and checks, ros_shell);
``from_dict`` checks what spans keys (list lengths, bus indices)."""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from exo_common import contract
from exo_common.param_file import flatten, load as _load, unflatten  # noqa: F401 - the suite's reader
from exo_common.param_spec import NON_NEGATIVE, POSITIVE, Rule
from exo_common.periodic import FIFO_PRIORITIES

from .cia402 import MODES
from .realtime import GC_MODES
from .units import Scaling

PACKAGE = "exo_can_driver"


def config_path(name: str = "can_driver.yaml") -> Path:
    return Path(str(resources.files(PACKAGE) / "config" / name))


@dataclass(frozen=True)
class ModuleConfig:
    name: str          # e.g. left_knee_motor
    node_id: int
    bus: int           # index into BusConfig.channels
    joint: str         # hip | knee
    leg: str           # left | right
    scaling: Scaling
    max_torque_Nm: float


@dataclass(frozen=True)
class BusConfig:
    interface: str
    channels: tuple
    bitrate: int
    host_node_id: int
    sync_period_s: float
    host_heartbeat_s: float
    module_heartbeat_s: float
    heartbeat_timeout_s: float    # host heartbeat consumer timeout in each module (0x1016)
    module_timeout_s: float       # driver's timeout on a module's heartbeat
    feedback_timeout_s: float     # driver's timeout on a module's TPDO1
    command_timeout_s: float      # module's timeout on the RPDO stream (0x2001)
    tpdo2_divider: int
    mode: str                     # CST | CSP
    eds: Path
    modules: tuple
    feedback_window: float = 0.5  # of the SYNC period: how long a cycle waits for the TPDO1s of its SYNC

    def module(self, name: str) -> ModuleConfig:
        for m in self.modules:
            if m.name == name:
                return m
        raise KeyError(f"unknown module {name!r}; known: {[m.name for m in self.modules]}")


NODE_IDS = (1, 127)   # CANopen node ids (0 = broadcast)

_FIFO = Rule(low=FIFO_PRIORITIES[0], high=FIFO_PRIORITIES[1], note="SCHED_FIFO, 0 = normal scheduling")
#: name (dots) -> exo_common.param_spec.Rule of the keys that allow less than their type; every key
#: is read at start (the nodes' parameters are read-only)
RULES = {
    "bitrate": Rule(low=1),
    "host_node_id": Rule(low=NODE_IDS[0], high=NODE_IDS[1], note="CANopen node id"),
    "sync_period_s": POSITIVE,
    "feedback_window": Rule(above=0.0, high=1.0, note="a fraction of the SYNC period"),
    **{k: POSITIVE for k in ("host_heartbeat_s", "module_heartbeat_s", "heartbeat_timeout_s", "module_timeout_s",
                             "feedback_timeout_s", "command_timeout_s", "stale_command_s", "state_change_timeout_s",
                             "diagnostics_period_s")},
    "tpdo2_divider": Rule(low=1),
    "mode": Rule(choices=tuple(MODES)),
    "realtime.priority": _FIFO,
    "realtime.process_priority": _FIFO,
    "realtime.cpus": Rule(low=-1, note="CPU numbers, -1 = any"),
    "realtime.switch_interval_s": NON_NEGATIVE,
    "realtime.gc": Rule(choices=GC_MODES),
    "modules.node_ids": Rule(low=NODE_IDS[0], high=NODE_IDS[1], note="CANopen node ids"),
    "modules.bus": Rule(low=0, note="index into channels"),
    "modules.encoder_increments": Rule(low=1),
    **{f"modules.{k}": POSITIVE for k in ("gear_ratio", "rated_torque_Nm", "max_torque_Nm")},
}


def raw(path: str | Path | None = None) -> dict:
    """The parameter file's ``ros__parameters`` mapping (a copy)."""
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in _load(str(path or config_path())).items()}


def load(path: str | Path | None = None, **overrides) -> BusConfig:
    """BusConfig from the parameter file; keyword overrides replace top-level entries."""
    p = raw(path)
    p.update({k: v for k, v in overrides.items() if v is not None})
    return from_dict(p)


def from_dict(p: dict) -> BusConfig:
    """BusConfig from a ``ros__parameters`` mapping (the file's, or a node's parameters)."""
    m = p["modules"]
    names = list(m["names"])
    contract.check_modules(names, "can_driver parameters modules.names")
    lengths = {k: len(v) for k, v in m.items() if isinstance(v, list)}
    if any(n != len(names) for n in lengths.values()):
        raise ValueError(f"modules.* lists must all have {len(names)} entries, got {lengths}")
    mods = []
    for i, name in enumerate(names):
        leg, joint = name.split("_")[:2]
        sc = Scaling(int(m["encoder_increments"][i]), float(m["gear_ratio"][i]), float(m["rated_torque_Nm"][i]))
        mods.append(ModuleConfig(name, int(m["node_ids"][i]), int(m["bus"][i]), joint, leg, sc,
                                 float(m["max_torque_Nm"][i])))
    channels = p["channels"] if isinstance(p["channels"], (list, tuple)) else [p["channels"]]
    beyond = [b for b in m["bus"] if not 0 <= int(b) < len(channels)]
    if beyond:
        raise ValueError(f"modules.bus entries must index channels (0..{len(channels) - 1}), got {list(m['bus'])}")
    eds = Path(p["eds_file"]) if Path(p["eds_file"]).is_absolute() else config_path(p["eds_file"])
    return BusConfig(p["interface"], tuple(channels), int(p["bitrate"]), int(p["host_node_id"]),
                     float(p["sync_period_s"]), float(p["host_heartbeat_s"]), float(p["module_heartbeat_s"]),
                     float(p["heartbeat_timeout_s"]), float(p["module_timeout_s"]), float(p["feedback_timeout_s"]),
                     float(p["command_timeout_s"]), int(p["tpdo2_divider"]), str(p["mode"]).upper(),
                     eds, tuple(mods), float(p.get("feedback_window", 0.5)))
