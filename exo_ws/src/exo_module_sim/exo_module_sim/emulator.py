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
(TPDO1 sent with 5 instead of 8 bytes on every SYNC), reboot, warning (a device-specific warning,
EMCY 0xFF01 with error register 0x80, the drive stays enabled; its error reset EMCY 0x0000
WARNING_S later).

Drive options (``OPTIONS``, per module): what real CiA 402 drives do that our module does not --
the variations the driver must handle (issue 18): slow_boot (the boot-up comes SLOW_BOOT_S after an
NMT reset; a reset meanwhile starts the boot again; no SDO answer while booting), power_up_fault
(the drive boots in FAULT: EMCY 0x3210, statusword 0x0008; a fault reset clears it), stuck_fault
(the same, and a fault reset does not clear it), fixed_mapping (every PDO mapping write aborted
with 0x06040043), readonly_heartbeat_consumer (0x1016 writes aborted with 0x06010002), csp_only
(0x6060 writes taken, but the drive stays in CSP: 0x6061 reads 8), padded_tpdo (every TPDO padded to
8 bytes). The module's drive profile (modules.profile: its EDS) says which objects it has: the
cia402_servo profile has no manufacturer objects and a fixed TPDO mapping. The RPDO event timer
(0x1400:5, CiA 301 deadline monitoring) faults the drive with EMCY 0x8250 like the command watchdog.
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
from exo_common import os_thread

from .plant import LegPlant, ModuleDrive

log = logging.getLogger(__name__)

# fault kind -> (EMCY code, error register 0x1001)
EMCY = {"overcurrent": (emcy.OVERCURRENT, 0x03), "overtemperature": (emcy.OVERTEMPERATURE, 0x09),
        "heartbeat_lost": (emcy.HEARTBEAT_LOST, 0x11), "command_timeout": (emcy.RPDO_TIMEOUT, 0x11),
        "statusword_fault": (emcy.DEVICE_INTERNAL, 0x01)}
FAULT_KINDS = ("overcurrent", "overtemperature", "heartbeat_stop", "pdo_silence", "statusword_fault",
               "bad_frame", "reboot", "warning")   # reboot: a power glitch -- boot-up frame, configuration lost
OPTIONS = ("slow_boot", "power_up_fault", "stuck_fault", "fixed_mapping", "readonly_heartbeat_consumer",
           "csp_only", "padded_tpdo")
SLOW_BOOT_S = 2.5   # slow_boot: from NMT reset to the boot-up message (s)
WARNING_S = 0.5     # warning: from the warning EMCY to the drive's error reset (s)
MAPPING_OBJECTS = (0x1600, 0x1A00, 0x1A01)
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


def _encoder(codec: PdoCodec, mod: "_Module", pad: bool = False):
    """f() -> the PDO's bytes with the module's values now: the samplers looked up once, here;
    ``pad``: zeros up to 8 bytes (a drive that always sends whole frames)."""
    try:
        fns = tuple(_SAMPLE[i] for i in codec.indices)
    except KeyError as exc:
        raise ValueError(f"module {mod.cfg.name}: object 0x{exc.args[0]:04X} cannot be mapped to a TPDO here") from None
    pack = codec.struct.pack
    if pad and codec.size < 8:
        tail = bytes(8 - codec.size)
        return lambda: pack(*[f(mod) for f in fns]) + tail
    return lambda: pack(*[f(mod) for f in fns])


@dataclass
class Fault:
    module: str
    kind: str
    at_s: float  # seconds after the module entered NMT OPERATIONAL

    def __post_init__(self):
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {self.kind!r}; one of {FAULT_KINDS}")


def check_options(options: dict) -> None:
    """ValueError (one line) for an option not in OPTIONS."""
    for module, opts in options.items():
        bad = [o for o in opts if o not in OPTIONS]
        if bad:
            raise ValueError(f"module {module}: unknown drive option {bad[0]!r}; one of {OPTIONS}")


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
    options: frozenset = frozenset()   # OPTIONS of this drive
    booting_until: float | None = None   # slow_boot: monotonic time of the boot-up to come
    resets: int = 0                    # NMT resets received
    warning_until: float | None = None   # warning: monotonic time of the error reset to come
    sync_count: int = 0
    codecs: tuple = ()  # PdoCodec of RPDO1, TPDO1, TPDO2 (set at NMT start from the configured maps)
    tpdo1: tuple = ()   # (COB-ID, encoder) of TPDO1 (set at NMT start)
    tpdo2: tuple | None = None  # (COB-ID, encoder, every n-th SYNC) of TPDO2, None when disabled
    # configuration the host writes by SDO, cached (read on every SYNC and watchdog tick)
    mode: int = 10
    host_hb_timeout_s: float = 0.0
    command_timeout_s: float = 0.0     # 0x2001 (our firmware's command watchdog), s
    rpdo_deadline_s: float = 0.0       # 0x1400:5 (RPDO event timer: deadline monitoring), s
    sync_period_s: float = 0.002


class ModuleEmulator:
    """All emulated modules of one python-can bus (``bus``), sharing one leg plant per leg."""

    def __init__(self, bus, config: BusConfig, module_names=None, faults=(), seed: int = 0,
                 bus_index: int = 0, options: dict | None = None):
        """``options``: module name -> drive options (OPTIONS) of that module."""
        options = options or {}
        check_options(options)
        self.cfg = config
        self.network = GuardedNetwork(bus, config.bitrate, meter=False)   # the driver reports the load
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
            node = canopen.LocalNode(m.node_id, str(m.profile.eds))
            self.network.add_node(node)
            mod = _Module(m, node, self.plants[m.leg], 0 if m.joint == "hip" else 1)
            mod.faults = [f for f in faults if f.module == m.name]
            mod.options = frozenset(options.get(m.name, ()))
            node.add_write_callback(lambda mod=mod, **kw: self._on_write(mod, **kw))
            node.add_read_callback(lambda mod=mod, **kw: self._on_read(mod, **kw))
            self.modules[m.node_id] = mod
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(0x080, self._on_sync)
        self.network.subscribe(0x700 + config.host_node_id, self._on_host_heartbeat)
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
        self._watchdog = os_thread.Thread(target=self._watch, name="module-watchdog", daemon=True)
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
        """Reset: object dictionary back to defaults, boot-up message, PRE-OPERATIONAL; with
        slow_boot the boot-up comes SLOW_BOOT_S later (``_watch``) and the SDO server is silent till then."""
        with self._lock:
            if "slow_boot" in mod.options:
                # canopen's NMT slave took the reset already (INITIALISING: no PDO); no heartbeat
                # and no SDO answer until the boot-up
                mod.node.nmt.stop_heartbeat()
                mod.operational_since = None
                self.network.unsubscribe(mod.node.sdo.rx_cobid)
                mod.booting_until = time.monotonic() + SLOW_BOOT_S
                return
            self._boot_up(mod)

    def _boot_up(self, mod: _Module):
        with self._lock:
            if mod.booting_until is not None:
                mod.booting_until = None
                self.network.subscribe(mod.node.sdo.rx_cobid, mod.node.sdo.on_request)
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
            mod.mode = 8 if "csp_only" in mod.options else od[0x6060].default
            mod.command_timeout_s = od[0x2001].default / 1000.0 if 0x2001 in od else 0.0
            mod.rpdo_deadline_s = 0.0
            mod.sync_period_s = od[0x1006].default * 1e-6
            mod.host_hb_timeout_s = 0.0
            mod.warning_until = None
            mod.node.nmt.send_command(0x81)   # -> INITIALISING, sends the boot-up frame
            mod.node.nmt.send_command(0x80)   # -> PRE-OPERATIONAL, starts the heartbeat (0x1017)
            if mod.options & {"power_up_fault", "stuck_fault"}:
                self._emcy(mod, emcy.DC_LINK_OVERVOLTAGE, 0x05)   # generic + voltage
                mod.state, mod.error_code = cia402.FAULT, emcy.DC_LINK_OVERVOLTAGE

    def _on_nmt(self, can_id, data, timestamp):
        if len(data) != 2:
            return
        cmd, node_id = struct.unpack("BB", data)
        targets = self.modules.values() if node_id == 0 else [self.modules[node_id]] if node_id in self.modules else []
        for mod in targets:
            if cmd in (0x81, 0x82):
                mod.resets += 1
                self._boot(mod)
            elif mod.booting_until is not None:
                continue   # still booting: NMT commands other than a reset are not taken yet
            elif cmd == 0x80:
                mod.node.nmt.state = "PRE-OPERATIONAL"   # PDOs stop; SDO and heartbeat go on
                mod.operational_since = None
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
                    pad = "padded_tpdo" in mod.options
                    mod.tpdo1 = (t1.cob_id, _encoder(mod.codecs[1], mod, pad))
                    mod.tpdo2 = (None if mod.codecs[2] is None else
                                 (t2.cob_id, _encoder(mod.codecs[2], mod, pad), max(1, t2.trans_type or 1)))
                    # the mapped length; a shorter RPDO is dropped, not decoded (a longer one is cut)
                    self.network.pdo_length[mod.node.rpdo[1].cob_id] = mod.codecs[0].size
                    mod.node.rpdo[1].add_callback(lambda pdo, mod=mod: self._on_rpdo(mod, pdo))
                    now = time.monotonic()
                    mod.operational_since = now
                    mod.last_rpdo = mod.last_host_hb = now

    # --------------------------------------------------------------------- object dictionary hooks
    def _on_read(self, mod: _Module, index, subindex, od):
        f = _SAMPLE.get(index)
        return None if f is None else f(mod)

    def _on_write(self, mod: _Module, index, subindex, od, data):
        if "fixed_mapping" in mod.options and index in MAPPING_OBJECTS:
            raise canopen.SdoAbortedError(0x06040043)   # general parameter incompatibility
        if "readonly_heartbeat_consumer" in mod.options and index == 0x1016:
            raise canopen.SdoAbortedError(0x06010002)   # attempt to write a read only object
        value = od.decode_raw(data)
        if index == CW_INDEX:  # controlword by SDO
            self._apply_controlword(mod, value)
        elif index == 0x6060:
            mod.mode = 8 if "csp_only" in mod.options else value
        elif index == 0x1400 and subindex == 5:
            mod.rpdo_deadline_s = value / 1000.0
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
        # no lock: one float per module, which the watchdog reads. On the demo's bus this runs in
        # the host's heartbeat task (the sender's thread), and a faulthandler dump of a 500 Hz walk's
        # late cycle found the cycle thread blocked on this lock in its RPDO write, this one waiting too
        now = time.monotonic()
        for mod in self._mods:
            mod.last_host_hb = now

    def _apply_controlword(self, mod: _Module, cw: int):
        new = cia402.next_state(mod.state, cw, mod.last_cw)
        if new != mod.state:
            log.info("module %s: %s -> %s (cw 0x%04X)", mod.cfg.name, mod.state, new, cw)
            if new == cia402.SWITCH_ON_DISABLED and mod.state == cia402.FAULT:
                if "stuck_fault" in mod.options:
                    mod.last_cw = cw
                    return   # the fault stays whatever the host does
                mod.error_code = 0
                self._emcy(mod, 0, 0)   # CiA 301: the error reset, once no error is left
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
        self._emcy(mod, code, register)

    def _emcy(self, mod: _Module, code: int, register: int):
        try:
            mod.node.emcy.send(code, register)
        except (can.CanError, OSError) as exc:   # bus down: the module faults (or warns) all the same
            log.warning("module %s: EMCY 0x%04X not sent: %s", mod.cfg.name, code, exc)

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
                    if mod.booting_until is not None and now >= mod.booting_until:
                        self._boot_up(mod)
                    if mod.warning_until is not None and now >= mod.warning_until:
                        mod.warning_until = None
                        self._emcy(mod, 0, 0)   # the warning is gone: error reset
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
        # CiA 301: the heartbeat consumer runs in pre-operational too (an enabled drive sent there
        # still stops when the host goes silent); the PDO watchdogs only where PDOs run
        if mod.state == cia402.ENABLED and mod.host_hb_timeout_s and now - mod.last_host_hb > mod.host_hb_timeout_s:
            self._fault(mod, "heartbeat_lost")
        if mod.operational_since is None:
            return
        t = now - mod.operational_since
        for f in list(mod.faults):
            if t >= f.at_s:
                mod.faults.remove(f)
                self._inject(mod, f.kind)
        if mod.state == cia402.ENABLED:
            if mod.command_timeout_s and now - mod.last_rpdo > mod.command_timeout_s:
                self._fault(mod, "command_timeout")
            elif mod.rpdo_deadline_s and now - mod.last_rpdo > mod.rpdo_deadline_s:
                self._fault(mod, "command_timeout")   # CiA 301 deadline monitoring: EMCY 0x8250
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
        elif kind == "warning":
            self._emcy(mod, emcy.WARNING_DEVICE, 0x80)   # manufacturer-specific bit only: not a fault
            mod.warning_until = time.monotonic() + WARNING_S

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

