"""Emulator of the hip and knee motor-reduction modules: CANopen CiA 402 slaves on a python-can bus.

Each module is a canopen LocalNode built from the same EDS as the driver's RemoteNode: the SDO
server, PDO codecs, NMT slave with heartbeat producer and EMCY producer are canopen's; this module
adds what a drive's firmware does: the CiA 402 state machine (cia402.py), reset/boot-up, PDOs on
SYNC (RPDO values take effect at the next SYNC, TPDO1 every SYNC, TPDO2 every n-th), the host
heartbeat consumer (0x1016) and the command-stream watchdog (0x2001): either timing out in
Operation Enabled sends an EMCY and drops to FAULT with zero torque, by itself. A watchdog thread
keeps checking (and the plant keeps moving, torque-free) when the host falls silent, SYNC included.

On SYNC k, as a drive does: the RPDO received since SYNC k-1 is latched (controlword, set-points),
the inputs are sampled -- the plant's state at the instant of SYNC k -- and every module's TPDO1 is
sent at once; then the TPDO2s that are due. The work not needed for the answer -- the plant
integrated over the period to SYNC k+1 under the latched commands, the thermal model -- waits for
the first RPDO after the SYNC (the host has read its TPDO1s by then; in one process with the host
it would otherwise hold the GIL while the host's cycle waits for them), or for the next SYNC if no
RPDO comes. The plant is the leg, so it runs in real time: a SYNC later than the period (a skipped
cycle, a host stall) first brings it to that SYNC's time. The TPDO1s cost little (the plant in
plain floats, the TPDO encoders built at NMT start; see benchmarks/emulator_sync.py).

Faults to inject (``Fault``): overcurrent (EMCY 0x2310 -> FAULT), overtemperature (temperature
ramps past 80 degC -> EMCY 0x4310 -> FAULT), heartbeat_stop (the module stops its heartbeat),
pdo_silence (no more TPDOs), statusword_fault (internal fault: EMCY 0x5530 -> FAULT), bad_frame
(TPDO1 sent with 5 instead of 8 bytes on every SYNC).
"""
from __future__ import annotations

import logging
import struct
import threading
import time
from dataclasses import dataclass, field

import can
import canopen

from exo_can_driver import cia402, emcy
from exo_can_driver.config import BusConfig, ModuleConfig
from exo_can_driver.network import GuardedNetwork, PdoCodec

from .plant import LegPlant, ModuleDrive

log = logging.getLogger(__name__)

# fault kind -> (EMCY code, error register 0x1001)
EMCY = {"overcurrent": (emcy.OVERCURRENT, 0x03), "overtemperature": (emcy.OVERTEMPERATURE, 0x09),
        "heartbeat_lost": (emcy.HEARTBEAT_LOST, 0x11), "command_timeout": (emcy.RPDO_TIMEOUT, 0x11),
        "statusword_fault": (emcy.DEVICE_INTERNAL, 0x01)}
FAULT_KINDS = ("overcurrent", "overtemperature", "heartbeat_stop", "pdo_silence", "statusword_fault",
               "bad_frame", "reboot")   # reboot: a power glitch -- boot-up frame, configuration lost
OVERTEMP_C = 80.0
IDLE_AFTER_S = 0.25
CW_INDEX, SW_INDEX = 0x6040, 0x6041


# What a module reports for an object it can map into a TPDO or answer by SDO: index -> f(module)
# in device units (units.py). Torque 0x6077 is the torque sensor's reading (noise included).
_SAMPLE = {
    SW_INDEX: lambda m: cia402.statusword(m.state),
    0x6061: lambda m: m.mode,
    0x6064: lambda m: m.cfg.scaling.position_to_device(m.plant.module_angles()[m.index]),
    0x606C: lambda m: m.cfg.scaling.velocity_to_device(m.plant.module_speeds()[m.index]),
    0x6044: lambda m: m.cfg.scaling.velocity_to_rpm(m.plant.module_speeds()[m.index]),
    0x6077: lambda m: m.cfg.scaling.torque_to_device(m.plant.measured_torques()[m.index]),
    0x2000: lambda m: int(round(m.temperature_c * 10)),
    0x603F: lambda m: m.error_code,
}


def _encoder(codec: PdoCodec, mod: "_Module"):
    """f() -> the PDO's bytes with the module's values now: the samplers looked up once, here."""
    try:
        fns = tuple(_SAMPLE[i] for i in codec.indices)
    except KeyError as exc:
        raise ValueError(f"module {mod.cfg.name}: object 0x{exc.args[0]:04X} cannot be mapped to a TPDO here") from None
    pack = codec.struct.pack
    return lambda: pack(*[f(mod) for f in fns])


@dataclass
class Fault:
    module: str
    kind: str
    at_s: float  # seconds after the module entered NMT OPERATIONAL

    def __post_init__(self):
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {self.kind!r}; one of {FAULT_KINDS}")


@dataclass
class _Module:
    cfg: ModuleConfig
    node: canopen.LocalNode
    plant: LegPlant
    index: int  # 0 hip, 1 knee within its leg plant
    state: str = cia402.NOT_READY
    last_cw: int = 0
    cmd_torque: float = 0.0
    cmd_position: float = 0.0
    pending: tuple | None = None     # (controlword, torque permille, position counts) of last RPDO
    last_rpdo: float = 0.0
    last_host_hb: float = 0.0
    operational_since: float | None = None
    temperature_c: float = 25.0
    error_code: int = 0
    heartbeat_on: bool = True
    tpdo_on: bool = True
    bad_frames: bool = False
    faults: list = field(default_factory=list)
    sync_count: int = 0
    codecs: tuple = ()  # PdoCodec of RPDO1, TPDO1, TPDO2 (set at NMT start from the configured maps)
    tpdo1: tuple = ()   # (COB-ID, encoder) of TPDO1 (set at NMT start)
    tpdo2: tuple | None = None  # (COB-ID, encoder, every n-th SYNC) of TPDO2, None when disabled
    # configuration the host writes by SDO, cached (read on every SYNC and watchdog tick)
    mode: int = 10
    host_hb_timeout_s: float = 0.0
    command_timeout_s: float = 0.0
    sync_period_s: float = 0.002


class ModuleEmulator:
    """All emulated modules of one python-can bus (``bus``), sharing one leg plant per leg."""

    def __init__(self, bus, config: BusConfig, module_names=None, faults=(), seed: int = 0,
                 bus_index: int = 0):
        self.cfg = config
        self.network = GuardedNetwork(bus, config.bitrate)
        self._lock = threading.RLock()
        names = module_names or [m.name for m in config.modules if m.bus == bus_index]
        mods = [config.module(n) for n in names]
        self.plants = {}
        for leg in sorted({m.leg for m in mods}):
            drive = {m.joint: ModuleDrive(gear_ratio=m.scaling.gear_ratio, max_torque_Nm=m.max_torque_Nm)
                     for m in config.modules if m.leg == leg}
            self.plants[leg] = LegPlant(drive.get("hip", ModuleDrive()), drive.get("knee", ModuleDrive()),
                                        seed=seed + (leg == "right"))
        self.modules = {}
        for m in mods:
            node = canopen.LocalNode(m.node_id, str(config.eds))
            self.network.add_node(node)
            mod = _Module(m, node, self.plants[m.leg], 0 if m.joint == "hip" else 1)
            mod.faults = [f for f in faults if f.module == m.name]
            node.add_write_callback(lambda mod=mod, **kw: self._on_write(mod, **kw))
            node.add_read_callback(lambda mod=mod, **kw: self._on_read(mod, **kw))
            self.modules[m.node_id] = mod
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(0x080, self._on_sync)
        self.network.subscribe(0x700 + config.host_node_id, self._on_host_heartbeat)
        for mod in self.modules.values():  # RPDO1 is 8 bytes; shorter ones are dropped, not decoded
            self.network.expected_length[0x200 + mod.cfg.node_id] = 8
        # the per-SYNC loops, resolved once: modules in node-id order; per leg plant its hip and
        # knee module (None where that module is not on this bus: it then produces no torque)
        self._mods = tuple(self.modules[k] for k in sorted(self.modules))
        self._legs = tuple((plant, [next((m for m in self._mods if m.plant is plant and m.index == i), None)
                                    for i in (0, 1)]) for plant in self.plants.values())
        self.network.connect()
        self._last_sync = self._last_idle = time.monotonic()
        self._plant_t = 0.0   # s since the epoch up to which the plants are integrated
        self._step_due = None  # (SYNC time s, period s) of the plant step still to integrate
        self._stop = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="module-watchdog", daemon=True)
        self._watchdog.start()
        for mod in self.modules.values():  # power on: boot-up
            self._boot(mod)

    # --------------------------------------------------------------------- lifecycle
    def close(self):
        self._stop.set()
        self._watchdog.join(timeout=1)
        for mod in self.modules.values():
            mod.node.nmt.stop_heartbeat()
        self.network.notifier.stop(1.0)

    def _boot(self, mod: _Module):
        """Reset: object dictionary back to defaults, boot-up message, PRE-OPERATIONAL."""
        with self._lock:
            mod.node.nmt.stop_heartbeat()
            mod.node.data_store.clear()
            mod.node.rpdo.read(from_od=True)
            mod.node.tpdo.read(from_od=True)
            mod.state = cia402.SWITCH_ON_DISABLED
            mod.operational_since = None
            mod.pending = None
            mod.error_code = 0
            mod.heartbeat_on = True
            mod.tpdo_on = True
            mod.bad_frames = False
            od = mod.node.object_dictionary
            mod.mode = od[0x6060].default
            mod.command_timeout_s = od[0x2001].default / 1000.0
            mod.sync_period_s = od[0x1006].default * 1e-6
            mod.host_hb_timeout_s = 0.0
            mod.node.nmt.send_command(0x81)   # -> INITIALISING, sends the boot-up frame
            mod.node.nmt.send_command(0x80)   # -> PRE-OPERATIONAL, starts the heartbeat (0x1017)

    def _on_nmt(self, can_id, data, timestamp):
        if len(data) != 2:
            return
        cmd, node_id = struct.unpack("BB", data)
        targets = self.modules.values() if node_id == 0 else [self.modules[node_id]] if node_id in self.modules else []
        for mod in targets:
            if cmd in (0x81, 0x82):
                self._boot(mod)
            elif cmd == 0x01:
                with self._lock:
                    # the host may have remapped the PDOs by SDO: use what is in the dictionary now
                    for pdo in (mod.node.rpdo, mod.node.tpdo):
                        for m in pdo.map.values():
                            self.network.unsubscribe(m.cob_id)
                    mod.node.rpdo.read()
                    mod.node.tpdo.read()
                    for m in mod.node.tpdo.map.values():
                        self.network.unsubscribe(m.cob_id)  # a slave does not listen to its own TPDOs
                    mod.codecs = (PdoCodec(mod.node.rpdo[1]), PdoCodec(mod.node.tpdo[1]),
                                  PdoCodec(mod.node.tpdo[2]) if mod.node.tpdo[2].enabled else None)
                    t1, t2 = mod.node.tpdo[1], mod.node.tpdo[2]
                    mod.tpdo1 = (t1.cob_id, _encoder(mod.codecs[1], mod))
                    mod.tpdo2 = (None if mod.codecs[2] is None else
                                 (t2.cob_id, _encoder(mod.codecs[2], mod), max(1, t2.trans_type or 1)))
                    mod.node.rpdo[1].add_callback(lambda pdo, mod=mod: self._on_rpdo(mod, pdo))
                    now = time.monotonic()
                    mod.operational_since = now
                    mod.last_rpdo = mod.last_host_hb = now

    # --------------------------------------------------------------------- object dictionary hooks
    def _on_read(self, mod: _Module, index, subindex, od):
        f = _SAMPLE.get(index)
        return None if f is None else f(mod)

    def _on_write(self, mod: _Module, index, subindex, od, data):
        value = od.decode_raw(data)
        if index == CW_INDEX:  # controlword by SDO
            self._apply_controlword(mod, value)
        elif index == 0x6060:
            mod.mode = value
        elif index == 0x1016 and subindex == 1:
            node = (value >> 16) & 0x7F
            mod.host_hb_timeout_s = (value & 0xFFFF) / 1000.0 if node == self.cfg.host_node_id else 0.0
        elif index == 0x2001:
            mod.command_timeout_s = value / 1000.0
        elif index == 0x1006:
            mod.sync_period_s = (value or 2000) * 1e-6

    def _on_rpdo(self, mod: _Module, pdo):
        vals = mod.codecs[0].decode(pdo.data)  # length already checked by GuardedNetwork
        with self._lock:
            mod.pending = (vals.get(CW_INDEX, mod.last_cw), vals.get(0x6071, 0), vals.get(0x607A, 0))
            mod.last_rpdo = time.monotonic()
            self._integrate()   # the host has read this cycle's TPDO1s: the plant's step now costs it nothing

    def _integrate(self):
        """Integrate the plants from the last SYNC to the next one (``_step_due``), once per SYNC: on
        the first RPDO after it (the host's read is over, so in one process this step does not hold
        up the host's reception of the TPDO1s), else at the next SYNC."""
        if self._step_due is not None:
            t, period = self._step_due
            self._step_due = None
            self._advance(period)
            self._plant_t = t + period

    def _on_host_heartbeat(self, can_id, data, timestamp):
        now = time.monotonic()
        with self._lock:
            for mod in self.modules.values():
                mod.last_host_hb = now

    def _apply_controlword(self, mod: _Module, cw: int):
        new = cia402.next_state(mod.state, cw, mod.last_cw)
        if new != mod.state:
            log.info("module %s: %s -> %s (cw 0x%04X)", mod.cfg.name, mod.state, new, cw)
            if new == cia402.SWITCH_ON_DISABLED and mod.state == cia402.FAULT:
                mod.error_code = 0
            if new == cia402.ENABLED:  # hold position where it is: no jump on enable
                mod.cmd_position = mod.plant.module_angles()[mod.index]
                mod.cmd_torque = 0.0
            mod.state = new
        mod.last_cw = cw

    def _fault(self, mod: _Module, kind: str):
        code, register = EMCY[kind]
        text = emcy.TEXT[code]
        log.warning("module %s: %s (EMCY 0x%04X) -> FAULT", mod.cfg.name, text, code)
        mod.state = cia402.FAULT
        mod.error_code = code
        mod.cmd_torque = 0.0
        try:
            mod.node.emcy.send(code, register)
        except (can.CanError, OSError) as exc:   # bus down: the module faults all the same
            log.warning("module %s: EMCY not sent: %s", mod.cfg.name, exc)

    # --------------------------------------------------------------------- cyclic
    def _on_sync(self, can_id, data, timestamp):
        """SYNC k: latch the RPDOs, send every TPDO1 (state at SYNC k), the TPDO2s due; the plant's
        step to SYNC k+1 follows on the first RPDO (``_integrate``)."""
        with self._lock:
            self._last_sync = time.monotonic()
            # the plant is the leg, which moves in real time: it was integrated one period ahead at
            # the last SYNC; a SYNC that comes later (a skipped cycle, a stall of the host) first
            # brings it to this SYNC's time, under the torque the drives held meanwhile
            t = timestamp or time.time()
            self._integrate()   # no RPDO since the last SYNC: its step now
            gap = t - self._plant_t
            if 0.0 < gap <= IDLE_AFTER_S:
                self._advance(gap)
            send = self.network.send_message
            for mod in self._mods:
                if mod.node.nmt.state != "OPERATIONAL":
                    continue
                if mod.pending is not None:  # synchronous RPDO: applies now
                    cw, tq, pos = mod.pending
                    mod.pending = None
                    self._apply_controlword(mod, cw)
                    mod.cmd_torque = mod.cfg.scaling.torque_to_si(tq)
                    mod.cmd_position = mod.cfg.scaling.position_to_si(pos)
                mod.sync_count += 1
                if mod.tpdo_on:
                    cob_id, encode = mod.tpdo1
                    data = encode()
                    send(cob_id, data[:5] if mod.bad_frames else data)
            for mod in self._mods:
                if mod.tpdo2 is not None and mod.tpdo_on and mod.node.nmt.state == "OPERATIONAL":
                    cob_id, encode, every = mod.tpdo2
                    if mod.sync_count % every == 0:
                        send(cob_id, encode())
            self._step_due = (t, self._sync_period())

    def _sync_period(self) -> float:
        """SYNC period (s) the host configured in 0x1006 (the plant's integration step per SYNC)."""
        return self._mods[0].sync_period_s if self._mods else 0.002

    def _output_torque(self, mod: _Module) -> float:
        if mod.state != cia402.ENABLED:
            return 0.0  # every other state, quick stop and fault included, produces no torque
        if mod.mode == 8:  # CSP: the drive's own position loop
            pos = mod.plant.module_angles()[mod.index]
            vel = mod.plant.module_speeds()[mod.index]
            kp, kd = 0.5 * mod.cfg.max_torque_Nm / 0.1, 0.05 * mod.cfg.max_torque_Nm / 1.0
            return kp * (mod.cmd_position - pos) - kd * vel
        return mod.cmd_torque

    def _advance(self, dt: float):
        for plant, (hip, knee) in self._legs:
            plant.step(dt, 0.0 if hip is None else self._output_torque(hip),
                       0.0 if knee is None else self._output_torque(knee))
        for mod in self._mods:
            tau = mod.plant.torque[mod.index]
            # thermal RC model: copper losses ~ tau^2, 60 s time constant
            rise = 60.0 * (tau / mod.cfg.scaling.rated_torque_Nm) ** 2
            mod.temperature_c += dt / 60.0 * (25.0 + rise - mod.temperature_c)

    # --------------------------------------------------------------------- watchdog
    def _watch(self):
        while not self._stop.wait(0.01):
            now = time.monotonic()
            with self._lock:
                for mod in self.modules.values():
                    self._check_faults(mod, now)
                # no SYNC for IDLE_AFTER_S (host silent or stopped): time goes on for the plant, which
                # then moves under gravity and whatever torque the drives still produce (none once
                # their watchdogs have tripped). Shorter gaps are brought up to time by the next SYNC.
                if now - self._last_sync > IDLE_AFTER_S:
                    self._step_due = None   # the last SYNC's step is part of this time: not again later
                    self._advance(now - max(self._last_sync, self._last_idle))
                    self._last_idle = now
                    self._plant_t = time.time()

    def _check_faults(self, mod: _Module, now: float):
        if mod.operational_since is None:
            return
        t = now - mod.operational_since
        for f in list(mod.faults):
            if t >= f.at_s:
                mod.faults.remove(f)
                self._inject(mod, f.kind)
        if mod.state == cia402.ENABLED:
            if mod.host_hb_timeout_s and now - mod.last_host_hb > mod.host_hb_timeout_s:
                self._fault(mod, "heartbeat_lost")
            elif mod.command_timeout_s and now - mod.last_rpdo > mod.command_timeout_s:
                self._fault(mod, "command_timeout")
            elif mod.temperature_c > OVERTEMP_C:
                self._fault(mod, "overtemperature")

    def _inject(self, mod: _Module, kind: str):
        log.warning("module %s: injecting %s", mod.cfg.name, kind)
        if kind == "overcurrent":
            self._fault(mod, "overcurrent")
        elif kind == "statusword_fault":
            self._fault(mod, "statusword_fault")
        elif kind == "overtemperature":
            mod.temperature_c = OVERTEMP_C + 5.0
        elif kind == "heartbeat_stop":
            mod.node.nmt.stop_heartbeat()
        elif kind == "pdo_silence":
            mod.tpdo_on = False
        elif kind == "bad_frame":
            mod.bad_frames = True
        elif kind == "reboot":
            self._boot(mod)   # the plant (the leg) keeps its position: only the module restarted

    def inject(self, module: str, kind: str):
        """Inject a fault now (the emulator node's service)."""
        Fault(module, kind, 0.0)
        with self._lock:
            for mod in self.modules.values():
                if mod.cfg.name == module:
                    self._inject(mod, kind)
                    return
        raise KeyError(f"module {module!r} is not emulated here")

    def snapshot(self) -> dict:
        """Per module: state, output torque (N m), module angle (rad), temperature (degC)."""
        with self._lock:
            return {m.cfg.name: {"state": m.state, "torque_Nm": float(m.plant.torque[m.index]),
                                 "angle_rad": float(m.plant.module_angles()[m.index]),
                                 "speed_rad_s": float(m.plant.module_speeds()[m.index]),
                                 "temperature_c": m.temperature_c, "error_code": m.error_code,
                                 "nmt": m.node.nmt.state} for m in self.modules.values()}

