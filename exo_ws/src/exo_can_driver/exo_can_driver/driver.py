"""Host side of the module bus: CANopen master for the CiA 402 hip and knee modules (rclpy-free).

Built on canopen: RemoteNode/BaseNode402 per module (SDO client, PDO codecs, NMT master with
heartbeat monitoring, EMCY consumer, the 402 state walk), the network's SYNC producer and periodic
sender for the host heartbeat. This module adds the cycle and the safety logic:

- ``init()``: NMT reset (not again for a drive still booting), wait for every boot-up
  (boot_timeout_s), configure every module by SDO as its drive profile says (drive_setup.py:
  identity, scaling, limits, mode, SYNC period, heartbeat, host-silence protection, PDO maps), NMT
  start, start the SYNC cycle and the host heartbeat; one fault reset for a drive found in FAULT.
  Every module's outcome is reported (``ModuleState.boot``); one failure fails the init unless
  every profile allows a partial start.
- The cycle (own thread, SYNC on absolute deadlines of ``sync_period_s``, late cycles skipped:
  sync_cycle.py) is ros2_control's read -> update -> write: SYNC k; *read* the TPDO1 (statusword,
  position, velocity) every module samples at SYNC k, waiting for them up to ``feedback_window`` of
  the period; *update*: the controller's update (``CanDriver.update``, called in this thread with
  those measurements, no DDS between) or, with none attached, the newest command set from outside
  (``set_command``); *write* one RPDO1 per module (controlword, target torque, target position),
  which the modules apply at SYNC k+1. On the wire each cycle is SYNC, TPDO1 x N, RPDO1 x N: one
  period from sample to actuation. TPDO2 (torque, temperature, error code) every
  ``tpdo2_divider``-th SYNC. The velocity comes every SYNC
  because the host closes the PD loop: a velocity held for 10 SYNCs (20 ms) cut the loop's delay
  margin from ~40 ms to ~30 ms in a closed-loop simulation of the leg (the knees ran away beyond).
  It is 0x6044 (INTEGER16, motor rpm) so that TPDO1 stays one 8-byte frame. A faulted or disabled module gets
  zero torque.
- ``enable()`` walks every module to OPERATION ENABLED (its mode confirmed by 0x6061), ``disable()``
  to READY TO SWITCH ON (no torque), ``stop_modules()`` (in ``close()``) also to NMT pre-operational,
  ``halt()`` quick-stops, ``recover()`` fault-resets and re-enables, keeping positions (no homing).
- Faults, each with the module, the error code and a text: EMCY, statusword FAULT, module heartbeat
  older than ``module_timeout_s``, TPDO1 older than ``feedback_timeout_s``, malformed frames,
  bus errors.
SI units at this API: output-shaft rad, rad/s, N m; device units only inside (units.Scaling).
"""
from __future__ import annotations

import logging
import math
import struct
import threading
import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import can
import canopen
import numpy as np
from can.interfaces.virtual import VirtualBus
from canopen.profiles.p402 import BaseNode402, State402
from exo_common import os_thread
from exo_common.periodic import SampleWindow, spread_ms

from . import cia402, drive_profile, emcy, realtime
from .bus_open import BusOpenError, open_bus
from .config import BusConfig, ModuleConfig, check_rate
from .can_log import CanLog
from .drive_setup import DriverError, SdoTrail, configure, refused
from .network import GuardedNetwork, worth_reporting
from .sync_cycle import SKIP_CAUSES, SyncSchedule, late_start_cause

log = logging.getLogger(__name__)
# BaseNode402 warns that the mode objects are not in a PDO: by design here, the mode is set by SDO
# at boot and does not change while cycling.
logging.getLogger("canopen.profiles.p402").setLevel(logging.ERROR)
MODES = cia402.MODES
READ_SLICE_S = 2e-4   # the read step waits for frames in slices of this (s)
STOP_TIMEOUT_S = 0.5   # the orderly stop's bound for each of its two controlword steps (s)
# in the cycle process the cycle thread answers the ROS side's requests between cycles; it begins
# none later than this fraction of the period before the GIL's hold: a request's socket calls may
# each wait for the GIL (measured up to 1.2 ms for one while the graph started)
SERVE_END = 0.25
# where a cycle's time goes: wake-up after its deadline, the read's wait for the TPDO1s, the
# update, the write (RPDO1s)
PHASES = ("wake", "read", "update", "write")
__all__ = ["CanDriver", "DriverError", "Feedback", "ModuleState", "cycle_timing_of"]


def _last_emcy(st: "ModuleState") -> str:
    """The tail of a fault text naming the module's last EMCY ("" when it sent none)."""
    return f", last EMCY: {st.last_emcy}" if st.last_emcy else ""


@dataclass
class ModuleState:
    name: str
    node_id: int
    nmt: str = "UNKNOWN"
    cia402: str = "UNKNOWN"
    statusword: int = 0
    position: float = math.nan      # rad, output shaft
    velocity: float = math.nan      # rad/s, the module's 0x6044 (TPDO1, every SYNC; 1 motor rpm resolution)
    torque: float = math.nan        # N m, 0x6077 (TPDO2, every tpdo2_divider-th SYNC)
    temperature_c: float = math.nan
    error_code: int = 0
    last_emcy: str = ""
    warning: str = ""               # an EMCY of a drive that stays operational ("" = none; EMCY 0x0000 clears it)
    fault: str = ""                 # "" = no driver fault
    boot: str = ""                  # how the last init went for this module (its state, or why it failed)
    stamp: float = 0.0              # monotonic time the last TPDO1 was processed here
    frame_time: float = 0.0         # s since the epoch: the CAN interface's receive time of that TPDO1
    frame_lag: float = 0.0          # s from that receive time to its processing here
    heartbeat_stamp: float = 0.0
    tpdo1_frames: int = 0           # TPDO1 received (one per SYNC expected: syncs - this = frames lost)


class _Cmd(NamedTuple):
    """One module's command; replaced whole (never mutated), so the cycle reads it without a lock.
    A tuple, not a frozen dataclass: the cycle makes one per module each period (0.6 against 1.1 us)."""
    position: float = 0.0
    torque: float = 0.0
    valid_until: float = math.inf   # SYNC count after which the module gets zero torque


class Feedback:
    """What the read step of one cycle hands the update, in ``config.modules`` order (``names``);
    the same arrays every cycle (the update must copy what it keeps).

    position rad, velocity rad/s (output shaft, TPDO1 of this SYNC, or the last one received when a
    module missed the window), torque N m (TPDO2, every tpdo2_divider-th SYNC), fresh: its TPDO1
    of this SYNC arrived in the window; fault: the driver's faults ("" none);
    cycle: SYNC count; t_sync: s since the epoch at which SYNC went out (the sampling instant, the
    stamp of everything derived from this cycle); t_mono: the same on the monotonic clock."""

    def __init__(self, names):
        self.names = tuple(names)
        n = len(self.names)
        self.position, self.velocity, self.torque = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
        self.fresh = np.zeros(n, dtype=bool)
        self.fault = ""
        self.cycle = 0
        self.t_sync = self.t_mono = 0.0


@dataclass(frozen=True)
class DriverStatus:
    """One look at the driver for its node's /diagnostics (``CanDriver.status``): ``state`` name ->
    a copy of its ModuleState; ``syncs`` the SYNC count read after them (so ``syncs -
    tpdo1_frames`` counts a frame still on its way, never one too few); the counters of CanDriver
    and its ``commands_expired()``; ``buses`` its ``bus_stats()``; ``samples`` its
    ``cycle_samples()`` (for ``cycle_timing_of``)."""
    state: dict
    syncs: int
    expired_cycles: int
    update_errors: int
    cycle_errors: int
    commands_expired: bool
    buses: list
    samples: dict


@dataclass
class _Bus:
    network: GuardedNetwork
    modules: list = field(default_factory=list)   # (ModuleConfig, BaseNode402)
    heartbeat_task: object = None
    direct_read: bool = False   # the cycle thread may take frames itself (a queue-based bus: _read)


def cycle_timing_of(samples: dict) -> dict:
    """The bus cycle's figures from ``CanDriver.cycle_samples``: SYNC period p50/p99/max (ms),
    SYNC -> last RPDO1 (``sync_to_rpdo_*_ms``), the phases (``wake_*``: after the deadline,
    ``read_*``: waiting for the TPDO1s, ``update_*``, ``write_*``: the RPDO1s; ms), and totals:
    ``missed``, the cycles skipped (periods without SYNC), ``overruns`` (write after the next
    deadline), ``feedback_late`` (module-cycles whose TPDO1 missed the read window), and
    ``skipped_by_<cause>`` (sync_cycle.SKIP_CAUSES): the cycles skipped because their start was
    late, by what made it late (each such skip once, whatever number of periods it lost)."""
    times = samples["sync_times"]
    out = {**spread_ms(np.diff(times) if len(times) > 1 else ()),
           **{f"sync_to_rpdo_{k}": v for k, v in spread_ms(samples["sync_to_rpdo"]).items()}}
    for k in PHASES:
        out.update({f"{k}_{q}": x for q, x in spread_ms(samples[k]).items()})
    out.update({k: samples[k] for k in ("missed", "overruns", "feedback_late")})
    out.update({f"skipped_by_{c}": samples["late_starts"][c] for c in SKIP_CAUSES})
    return out


def sync_on_wire(bus, send_began: float) -> float:
    """When the SYNC just sent on ``bus`` was on the wire (monotonic s), for the next one's spacing.
    A bus that hands each frame to its receivers within the send (the demo's inline modules,
    exo_module_sim.inline_bus) says when it stamped the frame (``stamped_monotonic``): the send may
    wait before it (a lock, the GIL: up to 1.8 ms measured) and the receivers' handling of SYNC
    comes after it. A frame another thread sent on the bus after the SYNC only makes that later:
    the spacing longer, never shorter. On any other bus the frame went out somewhere within the
    send, so at the latest now."""
    stamped = getattr(bus, "stamped_monotonic", None)
    return stamped if stamped is not None and stamped >= send_began else time.monotonic()


class CanDriver:
    def __init__(self, config: BusConfig, buses=None, can_log: CanLog | None = None):
        """``buses``: python-can buses, one per ``config.channels`` entry (default: opened here);
        ``can_log``: where every frame sent and received goes (None: nowhere)."""
        self.cfg = config
        self.can_log = can_log
        self.traffic = check_rate(config)
        self._own_buses = buses is None
        if buses is None:
            buses = []
            try:
                for ch in config.channels:
                    buses.append(open_bus(config.interface, ch, config.bitrate, receive_own_messages=False))
            except BusOpenError as exc:
                for bus in buses:
                    bus.shutdown()
                raise DriverError(str(exc)) from None
        self._lock = threading.RLock()
        self.buses: list[_Bus] = []
        self.state: dict[str, ModuleState] = {}
        self._cmd: dict[str, _Cmd] = {}
        self._faults: list[dict] = []
        self._booted: dict[str, threading.Event] = {}
        self._booting: set[str] = set()    # NMT reset sent, boot-up not seen yet: never reset again meanwhile
        self._inherited: set[str] = set()  # of those, reset by an earlier driver (its boot-up may have gone unseen)
        self._enabled: set[str] = set()    # walked to OPERATION ENABLED by this host (leaving it unasked = fault)
        # halt() latches quick stop: every RPDO1 carries it, whatever a CiA 402 walk running in
        # another thread writes, until the next enable, disable, recover or stop asks otherwise
        self._halted = False
        self._halts = 0
        self._trail: dict[str, SdoTrail] = {}
        self.setup_notes: dict[str, list] = {}   # per module: what its configuration had to work around
        self._rebooted: set[str] = set()   # modules that sent a boot-up after init: configuration lost
        self._tpdo_callbacks: dict[str, list] = {}
        self._codecs: dict[str, tuple] = {}   # per module: (RPDO1 codec, {TPDO number: (codec, every SYNC)})
        self._rpdo_values: dict[str, dict] = {}
        self.bus_errors = 0
        self.expired_cycles = 0   # module-cycles sent with zero torque because the command had expired
        self.syncs = 0            # SYNCs sent (the cycle count)
        for b, bus in enumerate(buses):
            net = GuardedNetwork(bus, config.bitrate, on_malformed=self._on_malformed, frame_log=can_log,
                                 channel=config.channels[b], on_bus_off=lambda b=b: self._on_bus_off(b))
            entry = _Bus(net, direct_read=isinstance(bus, VirtualBus))
            for m in (m for m in config.modules if m.bus == b):
                node = BaseNode402(m.node_id, str(m.profile.eds))
                node.sdo.RESPONSE_TIMEOUT = config.sdo_timeout_s
                self._trail[m.name] = SdoTrail(node.sdo)
                net.add_node(node)
                net.expected_length[0x080 + m.node_id] = 8   # EMCY (CiA 301); the TPDOs' once they are mapped
                node.emcy.add_callback(lambda err, m=m: self._on_emcy(m, err))
                # registered once, before any reset: canopen's wait_for_bootup() only sees a boot-up
                # that arrives after it is called, and a fast module answers the reset before that
                node.nmt.add_heartbeat_callback(lambda nmt_state, m=m: self._on_heartbeat(m, nmt_state))
                self._booted[m.name] = threading.Event()
                entry.modules.append((m, node))
                self.state[m.name] = ModuleState(m.name, m.node_id)
                self._cmd[m.name] = _Cmd()
            net.connect()
            self.buses.append(entry)
        self.names = [m.name for m in config.modules]
        self._index = {n: i for i, n in enumerate(self.names)}
        self.feedback = Feedback(self.names)
        self._fed_at = [0] * len(self.names)      # per module: the SYNC count at which all its cyclic TPDOs were in
        # per module: the TPDOs it sends every SYNC, and the SYNC count each last came in (one store
        # per frame: the Notifier and the cycle thread may both dispatch frames, on the virtual bus)
        self._need: list[tuple] = [()] * len(self.names)
        self._tpdo_at: list[dict] = [{} for _ in self.names]
        self._absent: tuple = ()                  # modules not configured by the last init (partial start)
        self._all_fed = threading.Event()         # every module's TPDO1 of this SYNC is in
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.schedule: SyncSchedule | None = None
        # per cycle, for the bus cycle's figures: SYNC send times (monotonic s), SYNC -> last RPDO1 (s)
        self.sync_times = SampleWindow(5000)
        self.write_delays = SampleWindow(5000)
        self.phases = {k: SampleWindow(5000) for k in PHASES}   # s, per PHASES
        self.feedback_late = 0    # module-cycles whose TPDO1 missed the window
        self.overruns = 0         # cycles whose write ended after the next deadline
        # update(feedback) -> (positions, torques) in ``names`` order (rad, N m) or None (zero torque):
        # the controller, called in the cycle thread between read and write. None: set_command's.
        self.update = None
        self.update_errors = 0
        self.cycle_errors = 0     # cycles that raised (logged; the cycle goes on)
        self.on_cycle = None      # on_cycle(feedback, commanded: bool): after the write (monitoring)
        self.on_thread_start = None   # called first in the cycle thread (real-time set-up)
        self.gil_hold_s = 0.0         # the end of each sleep before SYNC with the GIL held (realtime.py)
        # in the cycle process: its requests answered in this thread between cycles
        # (exo_common.object_host.serving(): serve_until(monotonic s), release()); None: slept through
        self.idle = None
        self._serve_end_s = SERVE_END * config.sync_period_s

    # ------------------------------------------------------------------ boot
    def _nodes(self):
        for entry in self.buses:
            for m, node in entry.modules:
                yield entry, m, node

    def booting(self) -> set:
        """The modules reset by the last init that have not booted yet (for the next driver's init)."""
        return set(self._booting)

    def init(self, boot_timeout: float | None = None, booting=()) -> dict:
        """NMT reset, wait for the boot-ups (``boot_timeout`` s, default the file's boot_timeout_s;
        a module still booting from an earlier reset is not reset again, it is waited for), configure
        every module by SDO (drive_setup), NMT start, SYNC and the host heartbeat; a module found in
        FAULT gets one fault reset. -> per module its state or why it failed (also ``state[n].boot``).
        DriverError naming every module and its state when one fails, unless every module's profile
        allows a partial start (the failed ones then keep their fault and are never enabled).
        ``booting``: modules an earlier driver reset that had not booted yet (not reset again)."""
        boot_timeout = self.cfg.boot_timeout_s if boot_timeout is None else boot_timeout
        self._inherited = {n for n in booting if n in self.state} - self._booting
        self._booting |= self._inherited
        self._enabled.clear()
        self.stop_cycle()
        self._rebooted.clear()   # every module is configured below
        for entry, m, node in self._nodes():
            self.state[m.name].stamp = 0.0
            if m.name not in self._booting:
                self._booted[m.name].clear()
                self._booting.add(m.name)
                node.nmt.state = "RESET"
        errors: dict[str, str] = {}
        deadline = time.monotonic() + boot_timeout
        for entry, m, node in self._nodes():
            if not self._booted[m.name].wait(max(0.0, deadline - time.monotonic())):
                errors[m.name] = (f"no boot-up within {boot_timeout} s after NMT reset (a slow drive: raise "
                                  "boot_timeout_s; else check power, wiring/termination and the node id)")
        for entry, m, node in self._nodes():
            if m.name not in errors:
                try:
                    self._configure(m, node)
                except DriverError as exc:
                    errors[m.name] = str(exc)
        for entry, m, node in self._nodes():
            st = self.state[m.name]
            st.fault = errors.get(m.name, "")
            if m.name not in errors:
                node.nmt.state = "OPERATIONAL"
        for entry in self.buses:
            if entry.heartbeat_task is None:
                entry.heartbeat_task = entry.network.send_periodic(
                    0x700 + self.cfg.host_node_id, [0x05], self.cfg.host_heartbeat_s)
        self.start_cycle()
        deadline = time.monotonic() + 1.0
        started = [n for n in self.names if n not in errors]
        while time.monotonic() < deadline and not all(self.state[n].stamp for n in started):
            time.sleep(0.01)
        for n in started:
            if not self.state[n].stamp:
                errors[n] = self.state[n].fault = "no TPDO after NMT start; check the PDO configuration"
            elif self.state[n].cia402 == cia402.FAULT:   # powered up in Fault: one fault reset
                before = self.state[n].fault or f"FAULT (statusword 0x{self.state[n].statusword:04X})"
                if self._fault_reset(n, max(1.0, 10 * self.cfg.sync_period_s)):
                    self.state[n].fault = ""
                    log.warning("%s was in FAULT at boot (%s): fault reset -> %s", n, before, self.state[n].cia402)
                else:
                    errors[n] = self.state[n].fault = f"in FAULT at boot ({before}); one fault reset did not clear it"
        self._absent = tuple(i for i, n in enumerate(self.names) if n in errors and not self._need[i])
        report = {}
        for n in self.names:
            st = self.state[n]
            st.boot = f"failed: {errors[n]}" if n in errors else st.cia402
            report[n] = st.boot
        if errors:
            partial = all(m.profile.partial_start for m in self.cfg.modules)
            text = "; ".join(f"{n}: {report[n]}" if n in errors else f"{n} {report[n]}" for n in self.names)
            if not partial:
                raise DriverError(f"init failed for {', '.join(errors)} (no module enabled: the drive profiles "
                                  f"allow no partial start): {text}")
            log.error("init: partial start (%s)", text)
        return report

    def _configure(self, m: ModuleConfig, node: BaseNode402, after: str = "") -> None:
        """Configure one module by SDO (drive_setup.configure), then its PDO reception here."""
        try:
            setup = configure(m, node, self.cfg, self._trail[m.name])
        except DriverError as exc:
            raise DriverError(f"{exc}{' ' + after if after else ''}") from None
        self.setup_notes[m.name] = setup.notes
        for note in setup.notes:
            log.warning(note)
        node.setup_402_state_machine(read_pdos=False)
        # the host sends the RPDOs and never takes them, but canopen subscribes every map to its
        # COB-ID (save() and setup_402_state_machine() both do): a foreign frame with an RPDO's COB-ID
        # (a second master, a fault) then overwrote the command buffer -- one of 3 bytes stopped the
        # SYNC cycle (found by tests/hil/test_faults_hil.py)
        node.network.unsubscribe(node.rpdo[1].cob_id)
        # decode with one struct per map; BaseNode402's own per-variable TPDO cache callback is
        # replaced by ours, which keeps its statusword entry (tpdo_values) current for the 402 walk
        for pdo in node.tpdo.map.values():
            if node.on_TPDOs_update_callback in pdo.callbacks:
                pdo.callbacks.remove(node.on_TPDOs_update_callback)
        self._codecs[m.name] = (setup.rpdo, setup.tpdos)
        i = self._index[m.name]
        self._need[i] = tuple(n for n, (_, cyclic) in setup.tpdos.items() if cyclic)
        self._tpdo_at[i] = {n: 0 for n in self._need[i]}
        for codec, _ in setup.tpdos.values():   # shorter is malformed; longer: the mapped bytes (CiA 301)
            node.network.pdo_length[codec.cob_id] = codec.size
        self._rpdo_values[m.name] = {k: 0 for k in setup.rpdo.indices}
        for pdo, cb in self._tpdo_callbacks.pop(m.name, []):   # configured again (init, recover)
            pdo.callbacks.remove(cb)
        cbs = [(node.tpdo[n], lambda pdo, m=m, node=node, n=n: self._on_tpdo(m, node, n, pdo)) for n in setup.tpdos]
        for pdo, cb in cbs:
            pdo.add_callback(cb)
        self._tpdo_callbacks[m.name] = cbs

    # ------------------------------------------------------------------ cyclic
    def start_cycle(self):
        if self._thread is None:
            self._stop.clear()
            self._cycle_reads(True)
            self._thread = os_thread.Thread(target=self._run, name="can-cycle", daemon=True)
            self._thread.start()

    def stop_cycle(self):
        if self._thread is not None:
            self._stop.set()
            if threading.current_thread() is not self._thread:
                self._thread.join(2.0)
            self._thread = None
            self._cycle_reads(False)

    def _cycle_reads(self, on: bool):
        """Tell the queue-based buses whether a cycle thread takes their frames (``_read``): such a
        bus may then have its Notifier look less often (exo_module_sim's DriverVirtualBus)."""
        for entry in self.buses:
            if entry.direct_read:
                entry.network.bus.cycle_reads = on

    def _run(self):
        if self.on_thread_start is not None:
            self.on_thread_start()
        self.schedule = sched = SyncSchedule(self.cfg.sync_period_s, time.monotonic())
        cycle_end = -math.inf   # when the last cycle's work ended (monotonic s)
        try:
            while not self._stop.is_set():
                if self.idle is not None:   # the idle part of the period, up to SERVE_END before the hold
                    try:
                        self.idle.serve_until(sched.wake_at() - self.gil_hold_s - self._serve_end_s)
                    except Exception:  # noqa: BLE001 - the bus cycle must not end on the host's error
                        self.cycle_errors += 1
                        if worth_reporting(self.cycle_errors):
                            log.exception("serving the cycle process's requests failed (%d so far)",
                                          self.cycle_errors)
                idle_end = time.monotonic()
                # not Event.wait: no lock shared with another thread here
                realtime.sleep_until(sched.wake_at(), self.gil_hold_s)
                now = time.monotonic()
                self.phases["wake"].append(now - sched.wake_at())
                if sched.late(now):
                    sched.skip(now, late_start_cause(cycle_end, idle_end, sched.wake_at()))
                    continue
                try:
                    self._cycle(now)
                except Exception:  # noqa: BLE001 - the bus cycle must not end on a bug: log, count, go on
                    self.cycle_errors += 1
                    if worth_reporting(self.cycle_errors):
                        log.exception("bus cycle failed (%d so far)", self.cycle_errors)
                    if sched.wake_at() <= now:   # it failed before its SYNC: that period is lost
                        sched.skip(now)
                cycle_end = time.monotonic()
                if cycle_end > sched.wake_at():   # the schedule already holds the next cycle's start
                    self.overruns += 1
        finally:
            if self.idle is not None:
                self.idle.release()

    def _cycle(self, now: float):
        """read -> update -> write of one SYNC period."""
        self.syncs += 1
        for i in self._absent:   # a module that sends no TPDO (a partial start) does not hold up the read
            self._fed_at[i] = self.syncs
        fb = self.feedback
        self._all_fed.clear()
        t_sync = time.monotonic()   # the sampling instant: the SYNC's send begins
        on_wire = t_sync
        for entry in self.buses:
            t_send = time.monotonic()
            try:
                entry.network.sync.transmit()
            except (can.CanError, OSError) as exc:
                self._bus_error(entry, exc)
                continue
            on_wire = max(on_wire, sync_on_wire(entry.network.bus, t_send))
        # the next SYNC's spacing counts from the last SYNC on the wire, not from when its send began
        self.schedule.sent(on_wire)
        self.sync_times.append(t_sync)
        fb.cycle, fb.t_mono, fb.t_sync = self.syncs, t_sync, time.time()
        # read: the TPDO1 of this SYNC from every module, until the window closes
        self._read(t_sync + self.cfg.feedback_window * self.cfg.sync_period_s)
        t_read = time.monotonic()
        self.phases["read"].append(t_read - t_sync)
        faults = ""
        fresh = 0   # counted here: a numpy reduction over four values costs more than the loop
        for i, name in enumerate(self.names):
            st = self.state[name]
            fb.position[i], fb.velocity[i], fb.torque[i] = st.position, st.velocity, st.torque
            fb.fresh[i] = here = self._fed_at[i] == self.syncs and i not in self._absent
            fresh += here
            if st.fault:
                faults = f"{faults}; {name}: {st.fault}" if faults else f"{name}: {st.fault}"
        fb.fault = faults
        self.feedback_late += len(self.names) - len(self._absent) - fresh
        # update: the controller, in this thread
        commanded = False
        if self.update is not None:
            try:
                out = self.update(fb)
            except Exception:  # noqa: BLE001 - a controller error must not stop the bus cycle: zero torque
                out = None
                self.update_errors += 1
                if worth_reporting(self.update_errors):
                    log.exception("controller update failed (%d so far); zero torque", self.update_errors)
            if out is not None:
                pos, tau = out
                for i, name in enumerate(self.names):
                    self._cmd[name] = _Cmd(float(pos[i]), float(tau[i]), self.syncs)
                commanded = True
        t_update = time.monotonic()
        self.phases["update"].append(t_update - t_read)
        # write: one RPDO1 per module, applied by the modules at the next SYNC
        for entry in self.buses:
            try:
                for m, node in entry.modules:
                    if m.name not in self._codecs:
                        continue   # never configured (its init failed, a partial start): nothing to send
                    try:
                        self._send_rpdo(m, node)
                    except (struct.error, ValueError, KeyError) as exc:   # never stop the cycle
                        if not self.state[m.name].fault:
                            self._set_fault(m, 0, f"{m.name}: command not encodable ({exc}); zero torque")
            except (can.CanError, OSError) as exc:
                self._bus_error(entry, exc)
        t_write = time.monotonic()
        self.write_delays.append(t_write - t_sync)
        self.phases["write"].append(t_write - t_update)
        self._check_timeouts(now)
        if self.on_cycle is not None:
            try:
                self.on_cycle(fb, commanded)
            except Exception:  # noqa: BLE001 - a monitoring error must not stop the bus cycle
                log.exception("cycle callback failed")

    def _read(self, until: float) -> None:
        """Wait until every module's TPDO1 of this SYNC is in or ``until`` (monotonic s).

        On python-can's virtual bus the frames are taken in this thread: the waiting ones go through
        the same listeners as the Notifier's (canopen's dispatch, meter, log), which saves a hand-over
        between two threads per frame under the GIL; the Notifier takes frames as well, and whichever
        takes a TPDO1 first handles it, once (the bus's queue is safe for two readers). On SocketCAN
        the Notifier alone reads the socket -- a second reader could block in recvmsg for a frame the
        other took, and with it the cycle (found: the modules' RPDO watchdogs tripped in the HIL
        tests) -- and this thread waits for the last TPDO1's callback."""
        direct = [entry for entry in self.buses if entry.direct_read]
        if not direct:
            self._all_fed.wait(max(0.0, until - time.monotonic()))
            return
        while min(self._fed_at) != self.syncs:
            remaining = until - time.monotonic()
            if remaining <= 0:
                return
            got = False
            for entry in direct:
                # in short slices: a TPDO1 the Notifier took meanwhile ends the wait as well
                try:
                    msg = entry.network.bus.recv(timeout=min(remaining, READ_SLICE_S) if len(direct) == 1 else 0.0)
                except (can.CanError, OSError):
                    return   # a bus that failed or closed: counted and reported by the send path and the Notifier
                if msg is not None:
                    got = True
                    for callback in entry.network.notifier.listeners:
                        callback(msg)
            if not got and len(direct) > 1:
                self._all_fed.wait(min(remaining, 5e-5))

    def _bus_error(self, entry, exc):
        self.bus_errors += 1
        if worth_reporting(self.bus_errors):
            self._set_fault(None, 0, f"bus error on {entry.network.bus.channel_info}: {exc}")

    def _send_rpdo(self, m: ModuleConfig, node: BaseNode402):
        st, cmd = self.state[m.name], self._cmd[m.name]
        values = self._rpdo_values[m.name]
        # the controlword is what BaseNode402's state walk last set (it writes the RPDO variable)
        codec = self._codecs[m.name][0]
        if len(node.rpdo[1].data) == codec.size:   # else: not ours; keep the last controlword
            values[0x6040] = codec.decode(node.rpdo[1].data)[0x6040]
        if self._halted:
            values[0x6040] = State402.CW_QUICK_STOP
        live = st.cia402 == cia402.ENABLED and not st.fault and not self._halted
        if live and self.syncs > cmd.valid_until:
            live = False
            self.expired_cycles += 1
        torque = cmd.torque if live else 0.0
        if 0x6071 in values:
            values[0x6071] = m.scaling.torque_to_device(min(max(torque, -m.max_torque_Nm), m.max_torque_Nm))
        if 0x607A in values:
            values[0x607A] = m.scaling.position_to_device(cmd.position)
        node.network.send_message(codec.cob_id, codec.encode(values))

    def _check_timeouts(self, now: float):
        for entry, m, node in self._nodes():
            st = self.state[m.name]
            if st.fault or not st.stamp:
                continue
            hb = node.nmt.timestamp
            if hb is not None and now - st.heartbeat_stamp > self.cfg.module_timeout_s and st.heartbeat_stamp:
                self._set_fault(m, emcy.HEARTBEAT_LOST, f"heartbeat of {m.name} lost ({now - st.heartbeat_stamp:.2f} s "
                                           f"old, timeout {self.cfg.module_timeout_s} s)")
            elif now - st.stamp > self.cfg.feedback_timeout_s:
                self._set_fault(m, emcy.RPDO_TIMEOUT, f"no TPDO1 from {m.name} for {now - st.stamp:.3f} s (feedback stale)")
            elif st.frame_lag > self.cfg.feedback_timeout_s:   # this host lags behind its socket
                self._set_fault(m, emcy.RPDO_TIMEOUT, f"TPDO1 of {m.name} processed {st.frame_lag:.3f} s after its "
                                           "reception (feedback stale: the driver lags)")

    # ------------------------------------------------------------------ reception
    def _on_tpdo(self, m: ModuleConfig, node: BaseNode402, n: int, pdo):
        """TPDO ``n`` of module ``m``, decoded by its map (drive_setup): statusword, position and
        velocity (the profile's object) on the PDOs sent every SYNC; torque, error code and
        temperature wherever they are mapped. The module's feedback of this SYNC is in once every
        PDO it sends every SYNC is."""
        st = self.state[m.name]
        codec, cyclic = self._codecs[m.name][1][n]
        vals = codec.decode(pdo.data)
        sw = vals.get(drive_profile.STATUSWORD)
        if sw is not None:
            st.statusword = node.tpdo_values[0x6041] = sw
            st.cia402 = cia402.state_of(sw)
            st.stamp = time.monotonic()
            now = time.time()
            st.frame_time = pdo.timestamp or now
            st.frame_lag = now - st.frame_time
            st.tpdo1_frames += 1
        sc, prof = m.scaling, m.profile
        if drive_profile.POSITION in vals:
            st.position = sc.position_to_si(vals[drive_profile.POSITION])
        if prof.velocity in vals:
            v = vals[prof.velocity]
            st.velocity = sc.rpm_to_si(v) if prof.velocity == 0x6044 else sc.velocity_to_si(v)
        if drive_profile.TORQUE in vals:
            st.torque = sc.torque_to_si(vals[drive_profile.TORQUE])
        if prof.temperature in vals:
            st.temperature_c = vals[prof.temperature] * prof.temperature_scale_c
        if drive_profile.ERROR_CODE in vals:
            st.error_code = vals[drive_profile.ERROR_CODE]
        if cyclic:
            i, k = self._index[m.name], self.syncs
            at = self._tpdo_at[i]
            at[n] = k
            if all(at[c] == k for c in self._need[i]):
                self._fed_at[i] = k
                if min(self._fed_at) == k:   # the last module of this SYNC: the read step may go on
                    self._all_fed.set()
        if sw is None or st.fault:
            return
        if st.cia402 == cia402.FAULT:
            st.warning = ""   # the EMCY that came first is now the fault's
            self._set_fault(m, st.error_code, f"{m.name} reports FAULT (statusword 0x{st.statusword:04X})"
                            + _last_emcy(st))
        elif m.name in self._enabled and st.cia402 not in (cia402.ENABLED, "UNKNOWN"):
            # a drive that stopped by itself (its own quick stop or disable reaction): the joint is limp
            self._enabled.discard(m.name)
            self._set_fault(m, st.error_code, f"{m.name} left OPERATION ENABLED by itself (now {st.cia402}, "
                            f"statusword 0x{st.statusword:04X})" + _last_emcy(st))

    def _on_heartbeat(self, m: ModuleConfig, nmt_state: int):
        st = self.state[m.name]
        st.heartbeat_stamp = time.monotonic()
        st.nmt = canopen.nmt.NMT_STATES.get(nmt_state, f"0x{nmt_state:02X}")
        if nmt_state != 0 and m.name in self._inherited:
            # reset by an earlier driver, its boot-up sent while no driver listened: a heartbeat of
            # any state says it has booted (a drive this driver reset waits for its own boot-up: a
            # heartbeat from before the reset may still be on its way)
            self._inherited.discard(m.name)
            self._booting.discard(m.name)
            self._booted[m.name].set()
        if nmt_state == 0:
            self._inherited.discard(m.name)
            self._booting.discard(m.name)
            if self._booted[m.name].is_set() and m.name in self._codecs:
                # a boot-up nobody asked for (power glitch, watchdog reset): the module lost its
                # configuration and is no longer operational
                self._rebooted.add(m.name)
                self._set_fault(m, 0, f"{m.name} rebooted (boot-up frame): configuration lost; "
                                      "~/recover re-initialises it")
            self._booted[m.name].set()

    def _on_emcy(self, m: ModuleConfig, err):
        """CiA 301: an EMCY reports an error; whether the drive faulted is what its statusword says
        (the next TPDO, ``_on_tpdo``). An EMCY of a drive that is not in FAULT is a warning (WARN on
        /diagnostics, torque goes on) until the drive's error reset, EMCY 0x0000."""
        st = self.state[m.name]
        if err.code == 0:
            if err.register == 0:   # CiA 301: the register of an error reset still holds the errors left
                if st.warning:
                    log.warning("%s: error reset (EMCY 0x0000): %s cleared", m.name, st.warning)
                st.warning = ""
            return
        st.error_code = err.code
        st.last_emcy = emcy.describe(err.code, err.register, err.get_desc())
        if st.cia402 == cia402.FAULT:
            if not st.fault:
                self._set_fault(m, err.code, f"EMCY from {m.name}: {st.last_emcy}")
            return
        st.warning = f"EMCY {st.last_emcy}"
        log.warning("%s: %s; the drive is %s: a warning until its error reset or a FAULT statusword",
                    m.name, st.warning, st.cia402)

    def _on_malformed(self, can_id: int, data: bytes, expected: int):
        node_id = can_id & 0x7F
        for m in self.cfg.modules:
            if m.node_id == node_id:
                if not self.state[m.name].fault:
                    self._set_fault(m, 0, f"malformed frame from {m.name}: COB-ID 0x{can_id:03X} with "
                                    f"{len(data)} bytes, expected {expected} ({data.hex()}); frame dropped")
                return

    def _on_bus_off(self, b: int):
        """The host's CAN controller reports bus-off (can_errors): it sends nothing until restarted,
        so no command reaches the modules of that bus -- all of them fault now, not at the timeouts."""
        channel = self.cfg.channels[b]
        for m in (m for m in self.cfg.modules if m.bus == b):
            if not self.state[m.name].fault:
                self._set_fault(m, 0, f"bus-off on {channel} (the host's CAN controller stopped sending): "
                                      f"no command reaches {m.name}; ~/recover once the bus is back")

    def _set_fault(self, m: ModuleConfig | None, code: int, text: str):
        with self._lock:
            if m is not None:
                self._enabled.discard(m.name)   # not enabled by the host any more: recover() re-enables
                self.state[m.name].fault = text
                old = self._cmd[m.name]
                self._cmd[m.name] = _Cmd(old.position, 0.0, old.valid_until)
            self._faults.append({"module": m.name if m else "", "code": code, "text": text,
                                 "time": time.monotonic()})
        log.error(text)

    # ------------------------------------------------------------------ commands
    def _node(self, name: str) -> BaseNode402:
        for entry, m, node in self._nodes():
            if m.name == name:
                return node
        raise KeyError(name)

    def set_command(self, name: str, position: float = 0.0, torque: float = 0.0,
                    valid_for: float = math.inf) -> None:
        """Motor-side command of one module: position target (rad, used in CSP) and torque (N m, CST
        feed), applied for the SYNCs of the next ``valid_for`` s (then zero torque at every SYNC until
        the next command: the motors never keep an old torque). Raises ValueError for an unknown name or a
        non-finite value; nothing is sent then."""
        self.check_command(name, position, torque)
        # in SYNC periods, not seconds: the modules live on SYNCs (and so does the emulator's plant)
        self._cmd[name] = _Cmd(position, torque, self.syncs + valid_for / self.cfg.sync_period_s)

    def check_command(self, name: str, position: float, torque: float) -> None:
        """ValueError (one line) unless ``set_command`` can take this command: a known module, finite
        values, a position its RPDO1 can carry (0x607A, INTEGER32 increments). The torque is
        saturated to the module's max_torque_Nm when sent."""
        if name not in self._cmd:
            raise ValueError(f"unknown module {name!r}; known: {sorted(self._cmd)}")
        if not (math.isfinite(position) and math.isfinite(torque)):
            raise ValueError(f"{name}: non-finite command (position {position}, torque {torque}) rejected")
        self.cfg.module(name).scaling.position_to_device(position)   # raises beyond the object's range

    def _walk(self, names, target: str, timeout: float):
        errors = []
        for name in names:
            node = self._node(name)
            node.TIMEOUT_SWITCH_STATE_FINAL = timeout
            # canopen waits 0.2 s for the TPDO answering each controlword step, 0.4 s per step:
            # a busy host (the one-CPU HIL guest) misses that; the walk's own timeout bounds it all
            node.TIMEOUT_CHECK_TPDO = node.TIMEOUT_SWITCH_STATE_SINGLE = max(0.4, timeout / 2)
            try:
                node.state = target
            except (RuntimeError, ValueError) as exc:
                errors.append(f"{name}: cannot reach {target} from {self.state[name].cia402}: {exc}")
        if errors:
            raise DriverError("; ".join(errors))

    def enable(self, timeout: float = 1.0):
        """Walk every module without a fault to OPERATION ENABLED (holding its current position),
        each once its modes of operation display (0x6061, by SDO) confirms the mode set at boot;
        DriverError naming the modules that did not confirm it (the others are walked), and
        DriverError if a halt() came meanwhile (it wins: the modules stay quick-stopped)."""
        with self._lock:
            halts, self._halted = self._halts, False
        names = [n for n, s in self.state.items() if not s.fault]
        refused = []
        for n in list(names):
            why = self._mode_refusal(n)
            if why:
                refused.append(why)
                names.remove(n)
        for n in names:
            self._cmd[n] = _Cmd(self.state[n].position, 0.0, self._cmd[n].valid_until)
        try:
            self._walk(names, cia402.ENABLED, timeout)
        except DriverError as exc:
            refused.append(str(exc))
        finally:
            with self._lock:
                halted = self._halts != halts
                if not halted:
                    self._enabled |= {n for n in names if self.state[n].cia402 == cia402.ENABLED}
        if halted:
            raise DriverError("a halt (quick stop) came during the enable: every module stays quick-stopped; "
                              "enable again to resume")
        if refused:
            raise DriverError("; ".join(refused))

    def _mode_refusal(self, name: str) -> str:
        """Why ``name`` must not be enabled in its mode ("" = 0x6061 reads the mode of 0x6060)."""
        want = cia402.MODES[self.cfg.mode]
        try:
            got = self._node(name).sdo[0x6061].raw
        except canopen.SdoAbortedError as exc:
            return f"not enabled: {refused(self.cfg.module(name), self._node(name), self._trail[name], exc)}"
        except canopen.SdoCommunicationError as exc:
            return f"{name}: not enabled: no answer reading 0x6061 (modes of operation display): {exc}"
        if got != want:
            shown = {v: k for k, v in cia402.MODES.items()}.get(got, "not a mode the suite drives")
            return (f"{name}: not enabled: modes of operation display 0x6061 reads {got} ({shown}), 0x6060 was set "
                    f"to {want} ({self.cfg.mode}): the drive did not take the mode")
        return ""

    def disable(self, timeout: float = 1.0):
        """Disable operation, then shutdown (CiA 402 READY TO SWITCH ON: no torque, the power stage
        off) every enabled module; the modules stay configured and NMT operational (inactive: their
        states are still read)."""
        self._enabled.clear()
        self._halted = False   # READY TO SWITCH ON holds no torque either
        self._walk([n for n, s in self.state.items() if s.cia402 in (cia402.ENABLED, cia402.QUICK_STOP,
                                                                       cia402.SWITCHED_ON)],
                   cia402.READY, timeout)

    def halt(self):
        """Quick stop every module (zero torque in the module), latched: an enable walk running
        meanwhile cannot undo it (its enable() raises); the next enable, disable, recover or stop
        releases it."""
        with self._lock:
            self._halts += 1
            self._halted = True
            self._enabled.clear()
            for name, node in ((m.name, n) for _, m, n in self._nodes()):
                node.rpdo[1][0x6040].raw = State402.CW_QUICK_STOP

    def recover(self, timeout: float = 1.5):
        """Fault reset and re-enable every faulted module, and every module after a halt(); a
        module that rebooted is configured again by SDO and started first. Positions are kept
        (no homing). -> the modules that were faulted."""
        # decide on fresh statuswords: after a host stall (a frozen driver, SIGSTOP) the cached one
        # can still say OPERATION ENABLED for a module that went to FAULT meanwhile -- and "fresh"
        # by the frame's receive time, not by when it was processed: a thawed driver works through
        # frames queued before its freeze for a while (found: recover decided on those, 2 of 6 runs)
        asked = time.time()
        was_halted, self._halted = self._halted, False   # the fault reset below goes in RPDO1
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not all(
                s.frame_time > asked for n, s in self.state.items() if n not in self._rebooted):
            time.sleep(self.cfg.sync_period_s)
        # a module whose boot failed stays out until the next init (it may lack its configuration)
        faulted = [n for n, s in self.state.items() if (s.fault or s.cia402 == cia402.FAULT)
                   and not s.boot.startswith("failed")]
        log.warning("recover: %s", ", ".join(f"{n} {self.state[n].cia402} ({self.state[n].fault or 'no fault'}, "
                                             f"TPDO1 {time.monotonic() - self.state[n].stamp:.3f} s old)"
                                             for n in faulted) or "nothing to recover")
        for name in sorted(self._rebooted):
            m, node = self.cfg.module(name), self._node(name)
            self._configure(m, node, after="after its reboot ")
            self.state[name].stamp = 0.0
            node.nmt.state = "OPERATIONAL"
            # the statusword cached from before the reboot still says OPERATION ENABLED: the CiA 402
            # walk below must start from a TPDO1 of the restarted module
            deadline = time.monotonic() + timeout
            while not self.state[name].stamp and time.monotonic() < deadline:
                time.sleep(self.cfg.sync_period_s)
            if not self.state[name].stamp:
                raise DriverError(f"{name}: no TPDO1 within {timeout} s after its reconfiguration")
            self._rebooted.discard(name)
        for name in faulted:
            st = self.state[name]
            if st.cia402 == cia402.FAULT:
                self._fault_reset(name, timeout)
                log.warning("recover: %s fault reset -> %s", name, self.state[name].cia402)
            st.fault = ""
            st.last_emcy = st.warning = ""
        if faulted or was_halted:
            self.enable(timeout)
        return faulted

    def _fault_reset(self, name: str, timeout: float) -> bool:
        """CiA 402 fault reset of one module (the rising edge of controlword bit 7, through RPDO1,
        so the cycle must run); True once its statusword leaves FAULT within ``timeout`` s."""
        node = self._node(name)
        node.rpdo[1][0x6040].raw = 0x0000
        time.sleep(3 * self.cfg.sync_period_s)
        node.rpdo[1][0x6040].raw = 0x0080
        deadline = time.monotonic() + timeout
        while self.state[name].cia402 == cia402.FAULT and time.monotonic() < deadline:
            time.sleep(self.cfg.sync_period_s)
        node.rpdo[1][0x6040].raw = 0x0000
        return self.state[name].cia402 != cia402.FAULT

    def stop_modules(self, timeout: float = STOP_TIMEOUT_S) -> dict:
        """The orderly stop (while the cycle still runs: the controlwords go in RPDO1): disable
        operation on every enabled module, then shutdown, each step waited for up to ``timeout`` s,
        then NMT pre-operational (no more PDOs) for each module whose statusword confirmed the stop
        (a quick-stopped one gets disable voltage: quick stop active may hold power). Modules that
        answer no more (feedback stale) or did not confirm stay operational: their watchdogs stop
        them when the host goes silent. -> per module the state it reached."""
        self._enabled.clear()
        self._halted = False   # every step below holds no torque
        running = self._thread is not None
        live = [n for n in self.names if running and self.state[n].stamp
                and time.monotonic() - self.state[n].stamp < self.cfg.feedback_timeout_s]
        stopped = (cia402.READY, cia402.SWITCH_ON_DISABLED, cia402.FAULT)
        quick = [n for n in live if self.state[n].cia402 == cia402.QUICK_STOP]
        # each step waited for: the next one's controlword would replace it before a SYNC sent it
        # (found: quick-stopped modules stayed QUICK STOP ACTIVE and NMT operational after the stop)
        steps = ((State402.CW_DISABLE_VOLTAGE, quick, lambda s: s != cia402.QUICK_STOP),   # transition 12
                 (State402.CW_SWITCH_ON, live, lambda s: s in (cia402.SWITCHED_ON, *stopped)),
                 (State402.CW_SHUTDOWN, live, lambda s: s in stopped))
        for cw, who, done in steps:
            for n in who:
                if not done(self.state[n].cia402):
                    self._node(n).rpdo[1][0x6040].raw = cw
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not all(done(self.state[n].cia402) for n in who):
                time.sleep(self.cfg.sync_period_s)
        reached = {n: self.state[n].cia402 for n in live}
        for n, state in reached.items():
            if state in stopped:
                self._node(n).nmt.state = "PRE-OPERATIONAL"
        if live:
            log.info("stop: %s; NMT pre-operational", ", ".join(f"{n} {s}" for n, s in reached.items()))
        return reached

    # ------------------------------------------------------------------ status
    def commands_expired(self) -> bool:
        """True once every module's last command is past its validity (no command yet: False)."""
        return all(self.syncs > c.valid_until for c in list(self._cmd.values()))

    def faults(self) -> list[dict]:
        with self._lock:
            return list(self._faults)

    def cycle_samples(self, last: int = 1000) -> dict:
        """The raw figures of the last ``last`` cycles, for ``cycle_timing_of`` in the caller's
        process: SYNC send times (monotonic s), SYNC -> last RPDO1 and the phases (s), numpy arrays
        oldest first, and the totals. No statistics here: called through the cycle process's
        proxy, its worker holds the GIL for what it computes, and the cycle thread waits for it (the
        percentiles computed here took 0.9-4.8 ms of a worker's CPU per /diagnostics, 24 ms at
        worst, twice a second in a 500 Hz walk)."""
        return {"sync_times": self.sync_times.last(last), "sync_to_rpdo": self.write_delays.last(last),
                **{k: w.last(last) for k, w in self.phases.items()},
                "missed": self.schedule.skipped if self.schedule else 0, "overruns": self.overruns,
                "feedback_late": self.feedback_late,
                "late_starts": dict(self.schedule.late_starts if self.schedule else dict.fromkeys(SKIP_CAUSES, 0))}

    def cycle_timing(self, last: int = 1000) -> dict:
        """``cycle_timing_of`` the last ``last`` cycles (in this process)."""
        return cycle_timing_of(self.cycle_samples(last))

    def status(self) -> DriverStatus:
        """What /diagnostics reports, at once: composed, one request to the cycle process instead of
        a score (each cost its worker 0.1-0.2 ms of CPU in a walk, under the cycle thread's GIL), and
        figures of one moment rather than of twenty."""
        state = {n: replace(st) for n, st in self.state.items()}
        return DriverStatus(state, self.syncs, self.expired_cycles, self.update_errors, self.cycle_errors,
                            self.commands_expired(), self.bus_stats(), self.cycle_samples())

    def module_faults(self) -> tuple[str, ...]:
        """Each module's driver fault ("" none), in ``names`` order."""
        return tuple(self.state[n].fault for n in self.names)

    def bus_stats(self) -> list[dict]:
        out = []
        for entry, tr in zip(self.buses, self.traffic):
            r = entry.network.meter.rates()
            r.update({"channel": str(entry.network.bus.channel_info), "budget_load": tr.load(self.cfg.bitrate),
                      "malformed_frames": entry.network.malformed_frames,
                      "padded_frames": entry.network.padded_frames,
                      "foreign_frames": entry.network.foreign_frames,
                      "callback_errors": entry.network.callback_errors,
                      "error_frames": entry.network.errors.count, "last_error_frame": entry.network.errors.last,
                      "bus_off": entry.network.errors.bus_off, "send_errors": self.bus_errors,
                      "receive_errors": entry.network.receive.errors, "last_receive_error": entry.network.receive.last})
            out.append(r)
        return out

    def close(self, stop_log: bool = True, orderly: bool = True):
        """The orderly stop (``stop_modules``), then stop SYNC, RPDOs and the host heartbeat (the
        modules' own watchdogs stop the motors of any module the stop did not reach). ``stop_log``
        False leaves the CAN log open (its owner hands it to the next driver); ``orderly`` False
        goes silent at once, as a host that dies (what the modules' watchdogs are tested with)."""
        if orderly:
            try:
                self.stop_modules()
            except (can.CanError, OSError, RuntimeError) as exc:   # a bus down: the watchdogs stop the motors
                log.warning("orderly stop incomplete: %s", exc)
        self.stop_cycle()
        for entry in self.buses:
            if entry.heartbeat_task is not None:
                entry.heartbeat_task.stop()
                entry.heartbeat_task = None
            if self.can_log is not None and not stop_log:
                entry.network.notifier.remove_listener(self.can_log)   # Notifier.stop() stops its listeners
            entry.network.notifier.stop(1.0)
            if self._own_buses:
                entry.network.bus.shutdown()
        if self.can_log is not None and stop_log:
            self.can_log.stop()
