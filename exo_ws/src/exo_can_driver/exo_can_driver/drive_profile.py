"""Drive profiles: what the driver needs to know of a CiA 402 drive beyond its EDS (rclpy-free).

A module's drive is described by its EDS (which can be the vendor's) and a small profile, one YAML
file per drive type in the package's ``config/drives/`` (or any path), named by ``modules.profile``
of can_driver.yaml. The profile says:

- ``eds_file``: the drive's EDS (beside the profile, or in the package's config/);
- ``identity``: the vendor id and product code 0x1018:1/2 must read at boot;
- ``mapping``: per direction (``rpdo``, ``tpdo``) ``remap`` -- the driver writes ``pdos``' maps (and
  falls back to the drive's own when the drive refuses mapping writes) -- or ``fixed``: the driver
  reads the drive's map by SDO and checks that it carries what the cycle needs (``need``);
- ``velocity``: the velocity object the cycle reads, 0x6044 (vl velocity actual, INTEGER16 motor
  rpm) or 0x606C (velocity actual value, INTEGER32 increments/s of the output);
- ``temperature``: the object giving the motor temperature and its scale (degC per unit), or null;
- ``host_silence``: how the drive stops its motor when the host goes silent, in order of preference:
  ``rpdo_event_timer`` (CiA 301 RPDO deadline monitoring, 0x1400:5 in ms), ``heartbeat_consumer``
  (0x1016: the host's heartbeat watched), or a vendor object index (a command watchdog in ms). The
  driver sets every one the drive accepts and refuses a drive that takes none;
- ``partial_start``: whether the other modules may be enabled when one of them fails to boot.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from .cia402 import MODES

VELOCITY_OBJECTS = {0x6044: "vl velocity actual value (motor rpm)", 0x606C: "velocity actual value"}
RPDO_EVENT_TIMER, HEARTBEAT_CONSUMER = "rpdo_event_timer", "heartbeat_consumer"
POLICIES = ("remap", "fixed")
STATUSWORD, POSITION, TORQUE, ERROR_CODE = 0x6041, 0x6064, 0x6077, 0x603F
CONTROLWORD, TARGET_TORQUE, TARGET_POSITION = 0x6040, 0x6071, 0x607A
TARGET = {"CST": TARGET_TORQUE, "CSP": TARGET_POSITION}   # the set-point RPDO1 must carry in each mode


@dataclass(frozen=True)
class DriveProfile:
    name: str
    eds: Path
    vendor_id: int | None          # 0x1018:1 (None: not checked)
    product_code: int | None       # 0x1018:2
    rpdo_mapping: str              # remap | fixed
    tpdo_mapping: str
    pdos: dict                     # "RPDO1"/"TPDO1"/"TPDO2" -> tuple of object indices (what remap writes)
    velocity: int                  # 0x6044 | 0x606C
    temperature: int | None        # object index, None = the drive reports none
    temperature_scale_c: float     # degC per unit of that object
    host_silence: tuple            # of "rpdo_event_timer" | "heartbeat_consumer" | int (vendor object, ms)
    partial_start: bool = False

    def need_tpdo(self) -> tuple:
        """What the TPDOs sent on every SYNC must carry between them: statusword, position, velocity."""
        return (STATUSWORD, POSITION, self.velocity)

    def need_rpdo(self, mode: str) -> tuple:
        """What RPDO1 must carry in ``mode`` (CST | CSP): the controlword and the mode's set-point."""
        return (CONTROLWORD, TARGET[mode])

    def optional_tpdo(self) -> tuple:
        """Read when mapped, on a divided SYNC: torque, error code, temperature."""
        return (TORQUE, ERROR_CODE) + ((self.temperature,) if self.temperature is not None else ())


def drives_dir() -> Path:
    from .config import config_path   # one package-data root
    return config_path("drives")


def _hex(v) -> int:
    return int(v, 0) if isinstance(v, str) else int(v)


def load(name_or_path: str) -> DriveProfile:
    """The profile ``name`` (config/drives/<name>.yaml) or at a path (``*.yaml``); ValueError in one
    line naming the file and the key for what it cannot be."""
    p = Path(name_or_path)
    path = p if p.suffix in (".yaml", ".yml") else drives_dir() / f"{name_or_path}.yaml"
    return _load(path)


def _load(p: Path) -> DriveProfile:
    if not p.is_file():
        known = sorted(f.stem for f in drives_dir().glob("*.yaml"))
        raise ValueError(f"drive profile {p}: no such file (the package ships {', '.join(known)}; or give a path)")
    with open(p, encoding="utf-8") as fh:
        d = yaml.safe_load(fh) or {}
    where = p.name

    def get(key, default=KeyError):
        if key not in d:
            if default is KeyError:
                raise ValueError(f"drive profile {where}: no key {key!r}")
            return default
        return d[key]

    try:
        eds = Path(get("eds_file"))
        if not eds.is_absolute():
            eds = p.parent / eds if (p.parent / eds).is_file() else p.parent.parent / eds
        ident = get("identity", {}) or {}
        mapping = get("mapping")
        policies = {k: mapping.get(k) for k in ("rpdo", "tpdo")}
        bad = {k: v for k, v in policies.items() if v not in POLICIES}
        if bad:
            raise ValueError(f"drive profile {where}: mapping {bad} refused: each of rpdo, tpdo is one of {POLICIES}")
        pdos = {k: tuple(_hex(i) for i in v) for k, v in (get("pdos", {}) or {}).items()}
        for direction, names in (("rpdo", ("RPDO1",)), ("tpdo", ("TPDO1", "TPDO2"))):
            missing = [n for n in names if policies[direction] == "remap" and n not in pdos]
            if missing:
                raise ValueError(f"drive profile {where}: mapping {direction}: remap needs pdos.{missing[0]}")
        velocity = _hex(get("velocity"))
        if velocity not in VELOCITY_OBJECTS:
            raise ValueError(f"drive profile {where}: velocity 0x{velocity:04X} refused: one of "
                             + ", ".join(f"0x{k:04X} ({v})" for k, v in VELOCITY_OBJECTS.items()))
        temp = get("temperature", None)
        means = tuple(m if m in (RPDO_EVENT_TIMER, HEARTBEAT_CONSUMER) else _hex(m) for m in get("host_silence"))
        if not means:
            raise ValueError(f"drive profile {where}: host_silence is empty: the motors must stop when the host "
                             f"goes silent ({RPDO_EVENT_TIMER}, {HEARTBEAT_CONSUMER} or a vendor watchdog object)")
        prof = DriveProfile(
            p.stem, eds, None if ident.get("vendor_id") is None else _hex(ident["vendor_id"]),
            None if ident.get("product_code") is None else _hex(ident["product_code"]),
            policies["rpdo"], policies["tpdo"], pdos, velocity,
            None if temp is None else _hex(temp["index"]), 1.0 if temp is None else float(temp.get("scale_c", 1.0)),
            means, bool(get("partial_start", False)))
    except (TypeError, AttributeError, ValueError) as exc:
        if str(exc).startswith("drive profile"):
            raise
        raise ValueError(f"drive profile {where}: {exc}") from None
    return prof


def check_against_eds(prof: DriveProfile, od, mode: str) -> None:
    """ValueError (one line) unless the EDS ``od`` has what the profile uses: the objects of its
    maps, each mappable where the driver remaps, the velocity, temperature and watchdog objects,
    and the modes' objects."""
    where = f"drive profile {prof.name} ({prof.eds.name})"
    for index in (0x6060, 0x6061, STATUSWORD, POSITION, prof.velocity, CONTROLWORD, *prof.need_rpdo(mode)):
        if od.get(index) is None:
            raise ValueError(f"{where}: the EDS has no object 0x{index:04X}, which the driver needs")
    if mode not in MODES:
        raise ValueError(f"{where}: mode {mode} is not one of {tuple(MODES)}")
    for means in prof.host_silence:
        if isinstance(means, int) and od.get(means) is None:
            raise ValueError(f"{where}: host_silence names 0x{means:04X}, which the EDS does not have")
    if prof.temperature is not None and od.get(prof.temperature) is None:
        raise ValueError(f"{where}: temperature 0x{prof.temperature:04X} is not in the EDS")
