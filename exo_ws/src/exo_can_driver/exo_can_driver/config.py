"""The driver's and emulator's parameter file (config/can_driver.yaml), the one place that defines
node ids, bus layout, timing and scaling, read by the library and by both nodes. The module names
it lists (``modules.names``: the index of the per-module lists) must be the graph's modules
(exo_common.contract.MOTORS; a subset, in any order, for a test bench).

``RULES``: what each of its keys allows (the nodes' parameter descriptors and checks, ros_shell);
``from_dict`` checks what spans keys (list lengths, bus indices)."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from exo_common import contract
from exo_common.param_file import flatten, load as _load, unflatten  # noqa: F401 - the suite's reader
from exo_common.param_spec import NON_NEGATIVE, POSITIVE, Rule, Spec, fmt_value
from exo_common.periodic import FIFO_PRIORITIES

from . import drive_profile
from .bus_load import CyclicTraffic
from .cia402 import MODES
from .drive_profile import DriveProfile
from .realtime import GC_MODES, GIL_HOLD_MAX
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
    profile: DriveProfile   # the drive: its EDS, identity, mapping policy, objects (drive_profile.py)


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
    modules: tuple
    feedback_window: float = 0.5  # of the SYNC period: how long a cycle waits for the TPDO1s of its SYNC
    sdo_timeout_s: float = 0.3    # the SDO client's wait for each answer (canopen's default)
    boot_timeout_s: float = 5.0   # how long init waits for a module's boot-up after its NMT reset

    def module(self, name: str) -> ModuleConfig:
        for m in self.modules:
            if m.name == name:
                return m
        raise KeyError(f"unknown module {name!r}; known: {[m.name for m in self.modules]}")


NODE_IDS = (1, 127)   # CANopen node ids (0 = broadcast)

PDO_MAX_BITS = 64   # CiA 301: a PDO is one CAN frame of at most 8 bytes

_FIFO = Rule(low=FIFO_PRIORITIES[0], high=FIFO_PRIORITIES[1], note="SCHED_FIFO, 0 = normal scheduling")
#: name (dots) -> exo_common.param_spec.Rule of the keys that allow less than their type; every key
#: is read at start (the nodes' parameters are read-only)
RULES = {
    "bitrate": Rule(low=1),
    "host_node_id": Rule(low=NODE_IDS[0], high=NODE_IDS[1], note="CANopen node id"),
    "sync_period_s": POSITIVE,
    "feedback_window": Rule(above=0.0, high=1.0, note="a fraction of the SYNC period"),
    **{k: POSITIVE for k in ("host_heartbeat_s", "module_heartbeat_s", "heartbeat_timeout_s", "module_timeout_s",
                             "feedback_timeout_s", "command_timeout_s", "stale_command_s", "state_change_timeout_s", "sdo_timeout_s",
                             "boot_timeout_s",
                             "diagnostics_period_s")},
    "tpdo2_divider": Rule(low=1),
    "mode": Rule(choices=tuple(MODES)),
    "realtime.priority": _FIFO,
    "realtime.process_priority": _FIFO,
    "realtime.cpus": Rule(low=-1, note="CPU numbers, -1 = any"),
    "realtime.switch_interval_s": NON_NEGATIVE,
    "realtime.gil_hold": Rule(low=0.0, high=GIL_HOLD_MAX, note="a fraction of the SYNC period, 0 = off"),
    "realtime.gc": Rule(choices=GC_MODES),
    "realtime.cpu_latency_us": Rule(low=-1, note="us, -1 = off"),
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
    return from_dict(p, Path(path or config_path()).name)


def _refuse(where: str, key: str, value, why: str):
    raise ValueError(f"{where}: {key}:={fmt_value(value)} refused: {why}")


def _check_keys(p: dict, where: str) -> None:
    """Every key with a rule (RULES), as the nodes' descriptors check them, for the library's load too."""
    flat = flatten(p)
    for key, rule in RULES.items():
        if key in flat:
            why = Spec(key, flat[key], "", rule).refusal(flat[key])
            if why:
                _refuse(where, key, flat[key], why)


def _check_node_ids(p: dict, channels, where: str) -> None:
    """One node id per module on each bus, and not the host's (CiA 301: an id is one node's)."""
    m = p["modules"]
    host = int(p["host_node_id"])
    for b, ch in enumerate(channels):
        ids = [int(n) for n, bus in zip(m["node_ids"], m["bus"]) if int(bus) == b]
        twice = sorted({n for n in ids if ids.count(n) > 1})
        if twice:
            _refuse(where, "modules.node_ids", list(m["node_ids"]),
                    f"node id {', '.join(map(str, twice))} twice on bus {ch}: each module on a bus needs its own id "
                    f"({NODE_IDS[0]}-{NODE_IDS[1]})")
        if host in ids:
            _refuse(where, "host_node_id", host, f"module {names_on(m, host, b)} on bus {ch} has that id too")


def names_on(m: dict, node_id: int, bus: int) -> str:
    return ", ".join(n for n, i, b in zip(m["names"], m["node_ids"], m["bus"]) if int(i) == node_id and int(b) == bus)


def check_rate(config: "BusConfig") -> list[CyclicTraffic]:
    """The cyclic traffic of each bus; raises ValueError if a bus would be over its bitrate."""
    out = []
    for b, ch in enumerate(config.channels):
        n = sum(1 for m in config.modules if m.bus == b)
        tr = CyclicTraffic(1.0 / config.sync_period_s, n, config.tpdo2_divider,
                           config.host_heartbeat_s, config.module_heartbeat_s)
        if tr.load(config.bitrate) > 1.0:
            raise ValueError(
                f"bus {ch}: {n} modules at {tr.rate_hz:.0f} Hz need {tr.frames_per_second():.0f} frames/s = "
                f"{100 * tr.load(config.bitrate):.0f} % of {config.bitrate / 1e6:g} Mbit/s (worst-case "
                "stuffing); lower the rate (sync_period_s) or put the legs on separate buses (channels, modules.bus)")
        out.append(tr)
    return out


def from_dict(p: dict, where: str = "can_driver parameters") -> BusConfig:
    """BusConfig from a ``ros__parameters`` mapping (the file's, or a node's parameters); ValueError
    with one line (``where``, the key, the value, what is allowed) for what its keys' rules refuse,
    list lengths, bus indices, node ids used twice and a rate the bus cannot carry."""
    _check_keys(p, where)
    m = p["modules"]
    names = list(m["names"])
    contract.check_modules(names, f"{where} modules.names")
    lengths = {k: len(v) for k, v in m.items() if isinstance(v, list)}
    if any(n != len(names) for n in lengths.values()):
        raise ValueError(f"modules.* lists must all have {len(names)} entries, got {lengths}")
    mods = []
    for i, name in enumerate(names):
        leg, joint = name.split("_")[:2]
        sc = Scaling(int(m["encoder_increments"][i]), float(m["gear_ratio"][i]), float(m["rated_torque_Nm"][i]))
        try:
            prof = drive_profile.load(str(m["profile"][i]))
        except ValueError as exc:
            raise ValueError(f"{where}: modules.profile of {name}: {exc}") from None
        mods.append(ModuleConfig(name, int(m["node_ids"][i]), int(m["bus"][i]), joint, leg, sc,
                                 float(m["max_torque_Nm"][i]), prof))
    channels = p["channels"] if isinstance(p["channels"], (list, tuple)) else [p["channels"]]
    beyond = [b for b in m["bus"] if not 0 <= int(b) < len(channels)]
    if beyond:
        raise ValueError(f"modules.bus entries must index channels (0..{len(channels) - 1}), got {list(m['bus'])}")
    _check_node_ids(p, channels, where)
    cfg = BusConfig(p["interface"], tuple(channels), int(p["bitrate"]), int(p["host_node_id"]),
                     float(p["sync_period_s"]), float(p["host_heartbeat_s"]), float(p["module_heartbeat_s"]),
                     float(p["heartbeat_timeout_s"]), float(p["module_timeout_s"]), float(p["feedback_timeout_s"]),
                     float(p["command_timeout_s"]), int(p["tpdo2_divider"]), str(p["mode"]).upper(),
                     tuple(mods), float(p.get("feedback_window", 0.5)), float(p.get("sdo_timeout_s", 0.3)),
                     float(p.get("boot_timeout_s", 5.0)))
    try:
        check_rate(cfg)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    for prof in {m.profile.name: m.profile for m in mods}.values():
        check_eds(prof, cfg.mode)
    return cfg


def check_eds(prof: DriveProfile, mode: str) -> None:
    """ValueError, one line naming the EDS, the PDO and its objects, unless the profile's EDS has
    what the driver uses (drive_profile.check_against_eds) and every map it remaps has objects the
    EDS has as PDO-mappable variables, within PDO_MAX_BITS; a fixed TPDO mapping (as the EDS gives
    it: the boot reads the drive's own) must carry the statusword, position and velocity."""
    path = prof.eds
    if not path.is_file():
        raise ValueError(f"eds_file {path}: no such file: give an EDS path, absolute or beside the drive profile")
    od = _object_dictionary(str(path))
    drive_profile.check_against_eds(prof, od, mode)
    remapped = {k: v for k, v in prof.pdos.items() if getattr(prof, f"{k[:4].lower()}_mapping") == "remap"}
    for pdo, indices in remapped.items():
        bits = []
        for index in indices:
            var = od.get(index)
            if var is None or not hasattr(var, "pdo_mappable"):
                raise ValueError(f"{path.name}: {pdo} needs object 0x{index:04X} as a variable; the EDS "
                                 f"{'has no such object' if var is None else 'gives it sub-indices'}")
            if not var.pdo_mappable:
                raise ValueError(f"{path.name}: 0x{index:04X} ({var.name}) refused for {pdo}: the EDS says "
                                 "PDOMapping=0, a drive would abort the mapping (SDO 0x06040041)")
            bits.append(len(var))
        if sum(bits) > PDO_MAX_BITS:
            terms = " + ".join(f"0x{i:04X} ({b})" for i, b in zip(indices, bits))
            raise ValueError(f"{path.name}: {pdo} maps {terms} = {sum(bits)} bits, refused: a PDO carries at "
                             f"most {PDO_MAX_BITS} bits (CiA 301, one 8-byte frame)")
    if prof.tpdo_mapping == "fixed":
        carried = {od[n][k].default >> 16 for n in (0x1A00, 0x1A01) if n in od
                   for k in range(1, 9) if k in od[n] and od[n][k].default}
        lacking = [i for i in prof.need_tpdo() if i not in carried]
        if lacking:
            raise ValueError(f"{path.name}: the fixed TPDO mapping (0x1A00/0x1A01) lacks "
                             + ", ".join(f"0x{i:04X}" for i in lacking) + ", which the cycle needs")


@functools.lru_cache(maxsize=8)
def _object_dictionary(path: str):
    import canopen   # the driver's CANopen stack reads the EDS as the boot will
    try:
        return canopen.import_od(path)
    except Exception as exc:   # noqa: BLE001 - a file canopen cannot parse, in one line
        raise ValueError(f"{Path(path).name}: not an EDS canopen can read ({type(exc).__name__}: {exc})") from None
