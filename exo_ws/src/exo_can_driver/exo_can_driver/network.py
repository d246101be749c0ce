"""canopen Network with the two things a safety-relevant stack needs on top: every frame counted
(bus load from the frames actually sent and received), and a receive path that survives bad input.

canopen dispatches received frames to subscribers inside python-can's Notifier thread; an exception
there (a PDO shorter than its mapping cannot be decoded) would stop the thread and with it all
reception. ``notify`` therefore checks registered frame lengths first (a wrong length is counted
and reported through ``on_malformed``, never decoded) and contains any other callback error; frames
that are not CANopen's (extended ids, RTR) are counted and dropped before canopen sees them.
"""
from __future__ import annotations

import logging
import struct
import threading
import time

import can
import can.broadcastmanager
import canopen
from can.interfaces.socketcan import SocketcanBus

from .bus_load import BusLoadMeter
from .can_errors import ErrorFrames

log = logging.getLogger(__name__)


class _CanopenFrames(canopen.network.MessageListener):
    """canopen's dispatch for CANopen's own frames only: 11-bit data frames. canopen passes a frame
    on by its number alone, so an extended (29-bit) frame 0x00000181 of another device on the bus
    was taken as node 1's TPDO1, and 0x00000201 drove module 1 as its RPDO1 (found by fuzzing,
    exo_can_driver/test/test_fuzz_frames.py). Extended and remote (RTR) frames are counted in
    ``network.foreign_frames`` and go no further; error frames are ErrorFrames' (canopen drops them)."""

    def on_message_received(self, msg):
        if not msg.is_error_frame and (msg.is_extended_id or msg.is_remote_frame):
            self.network.foreign_frames += 1
            return
        super().on_message_received(msg)


def cia301_length(can_id: int) -> int | None:
    """The data length CiA 301 fixes for a COB-ID's service (None: not fixed here): NMT 2, SDO 8,
    heartbeat 1. A frame of another length is malformed: canopen's handlers unpack without looking
    (an empty NMT or heartbeat frame raised in both the driver and the modules: found by fuzzing)."""
    if can_id == 0x000:
        return 2
    function, node = can_id & 0x780, can_id & 0x7F
    if node and function in (0x580, 0x600):
        return 8
    if node and function == 0x700:
        return 1
    return None


class GuardedNetwork(canopen.Network):
    def __init__(self, bus, bitrate: float, on_malformed=None, frame_log=None, channel: str = "",
                 on_bus_off=None, meter: bool = True):
        """``meter`` False: no bus load figures (``self.meter`` None), for a node that reports none
        (the emulated modules: in the demo they take every frame in the driver's cycle thread)."""
        super().__init__(bus)
        self.listeners[0] = _CanopenFrames(self)     # canopen's MessageListener, for 11-bit data frames
        self.foreign_frames = 0
        self.meter = BusLoadMeter(bitrate) if meter else None
        if self.meter is not None:
            self.listeners.append(self.meter)
        self.errors = ErrorFrames(on_bus_off)       # the controller's error frames (canopen ignores them)
        self.listeners.append(self.errors)
        self.receive = _ReceiveErrors()             # keeps python-can's Notifier receiving after an error
        self.listeners.append(self.receive)
        self.periodic_lock = threading.Lock()       # the cyclic tasks' sends, one at a time
        self.periodic_send_errors = 0
        self.frame_log = frame_log                  # a can_log.CanLog: every frame sent and received
        self.channel_name = channel                 # as the log names the frames this host sends
        if frame_log is not None:
            self.listeners.append(frame_log)
        self.expected_length: dict[int, int] = {}   # COB-ID -> data length in bytes (exactly)
        # COB-ID -> a PDO's mapped length: shorter is malformed; longer is taken (CiA 301: the
        # receiver uses the mapped bytes), cut to the mapped bytes and counted in padded_frames
        self.pdo_length: dict[int, int] = {}
        self.on_malformed = on_malformed            # callback(can_id, data, expected length)
        self.malformed_frames = 0
        self.padded_frames = 0
        self.callback_errors = 0

    def subscribe(self, can_id: int, callback) -> None:
        want = cia301_length(can_id)
        if want is not None:
            self.expected_length.setdefault(can_id, want)
        super().subscribe(can_id, callback)

    def check(self) -> None:
        """canopen raises the receive thread's last exception on every later send (it assumes the
        thread died): with _ReceiveErrors handling it the thread goes on, so one bus error made every
        send fail forever after the interface was back (found by tests/hil/test_faults_hil.py)."""
        if self.notifier is not None and self.notifier.exception is not None:
            self.notifier.exception = None   # counted in self.receive; reception continues

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """canopen's send (its documented override point), with the one frame object handed to the
        CAN log as well: a frame each cycle per module, so no second copy for the log."""
        if not self.bus:
            raise RuntimeError("Not connected to CAN bus")
        # the log's time of a sent frame: when it was handed to the bus (the answer to it, received
        # by another thread, can be stamped before this send call has returned)
        msg = can.Message(timestamp=time.time() if self.frame_log is not None else 0.0, arbitration_id=can_id,
                          is_extended_id=can_id > 0x7FF, is_remote_frame=remote, data=data, is_rx=False,
                          channel=self.channel_name)
        with self.send_lock:
            self.bus.send(msg)
        self.check()
        if self.meter is not None:
            self.meter.count_sent(len(msg.data))
        if self.frame_log is not None:
            self.frame_log.sent_message(msg)

    def send_periodic(self, can_id: int, data: bytes, period: float, remote: bool = False):
        """canopen's periodic frame (the heartbeats); returns the task (``stop``, ``update``).

        On SocketCAN the kernel's broadcast manager sends it, as canopen does by default: no
        Python thread per frame, and this network's own socket receives it like any other frame
        of the host (the CAN log and the bus meter see it as received). Elsewhere (python-can's
        virtual bus) python-can sends from a thread anyway: that task gets a callback on each frame
        (counted and logged as sent) and an error handler that keeps it going -- python-can's own
        task stops for good at the first failed send."""
        if isinstance(self.bus, SocketcanBus):
            return super().send_periodic(can_id, data, period, remote)
        return _SeenPeriodicTask(self, can_id, data, period, self.bus, remote)

    def periodic_send_failed(self, exc: Exception) -> bool:
        """A periodic frame could not be sent (bus down): counted; the task keeps trying."""
        self.periodic_send_errors += 1
        return True

    def periodic_frame(self, msg: can.Message) -> None:
        if self.meter is not None:
            self.meter.count_sent(len(msg.data))
        if self.frame_log is not None:
            self.frame_log.sent(self.channel_name, msg.arbitration_id, bytes(msg.data), msg.is_remote_frame)

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        want = self.expected_length.get(can_id)
        mapped = self.pdo_length.get(can_id)
        if mapped is not None and len(data) > mapped:
            self.padded_frames += 1
            data = data[:mapped]
        elif (want is not None and len(data) != want) or (mapped is not None and len(data) < mapped):
            self.malformed_frames += 1
            if self.on_malformed is not None:
                self.on_malformed(can_id, bytes(data), want if mapped is None else mapped)
            return
        # canopen's notify without its NodeScanner: the nodes here are configured, never discovered,
        # and it looked at every frame (in the demo twice a frame, in the driver's cycle thread)
        callbacks = self.subscribers.get(can_id)
        if not callbacks:
            return
        try:
            for callback in callbacks:
                callback(can_id, data, timestamp)
        except Exception:  # noqa: BLE001 - keep receiving whatever one handler did
            self.callback_errors += 1
            log.exception("error handling CAN frame 0x%03X %s", can_id, bytes(data).hex())


def worth_reporting(n: int) -> bool:
    """For an error that can repeat at the cycle rate: report the 1st, 10th, 100th and every 1000th."""
    return n in (1, 10, 100) or n % 1000 == 0


class _ReceiveErrors(can.Listener):
    """python-can's Notifier ends its receive thread on a bus error ("An error has caused receiving
    of messages to stop": the interface went down, ip link set vcan0 down) unless a listener handles
    the error. This one does: counts it, keeps the last, and waits a little so that a bus that stays
    down is polled, not spun on -- reception resumes by itself when the interface comes back."""

    RETRY_S = 0.05

    def __init__(self):
        self.errors = 0
        self.last = ""

    def on_message_received(self, msg) -> None:
        pass

    def on_error(self, exc: Exception) -> None:
        self.errors += 1
        self.last = f"{type(exc).__name__}: {exc}"
        if worth_reporting(self.errors):
            log.error("CAN receive error %d: %s (still receiving)", self.errors, self.last)
        time.sleep(self.RETRY_S)


class _SeenPeriodicTask(canopen.network.PeriodicMessageTask):
    """canopen's periodic task (``stop``, ``update``) on python-can's thread-based cyclic task, with
    a callback on each frame sent and an error handler that keeps it going (a heartbeat that never
    came back after a failed send made every module quick-stop)."""

    def __init__(self, network: "GuardedNetwork", *args):
        self._network = network
        super().__init__(*args)

    def _start(self):
        self._task = can.broadcastmanager.ThreadBasedCyclicSendTask(
            self.bus, self._network.periodic_lock, self.msg, self.period,
            on_error=self._network.periodic_send_failed, modifier_callback=self._network.periodic_frame)


class PdoCodec:
    """Pack/unpack one configured PDO map with a single struct, built from canopen's own map
    (indices, offsets, data types). canopen's per-variable ``raw`` access formats a debug message on
    every call; at 4 modules x 500 Hz that was a third of a process's CPU (measured, yappi)."""

    _CODES = {8: "B", 16: "H", 32: "I"}

    def __init__(self, pdo_map):
        fmt, self.indices, offset = "<", [], 0
        for var in pdo_map:
            if var.offset != offset or var.length not in self._CODES:
                raise ValueError(f"{pdo_map.name}: only byte-aligned 8/16/32-bit entries supported")
            code = self._CODES[var.length]
            fmt += code.lower() if var.od.data_type in (0x2, 0x3, 0x4) else code  # signed types
            self.indices.append(var.index)
            offset += var.length
        self.struct = struct.Struct(fmt)
        self.cob_id = pdo_map.cob_id
        self.size = self.struct.size

    def decode(self, data) -> dict:
        return dict(zip(self.indices, self.struct.unpack_from(data)))

    def encode(self, values: dict) -> bytes:
        return self.struct.pack(*(values[i] for i in self.indices))
