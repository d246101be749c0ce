"""CAN bus-load accounting: frame lengths, the cyclic budget, and a meter of the frames actually seen.

Frame length (classical CAN, 11-bit id, n data bytes), worst case including bit stuffing
(Davis et al., "Controller Area Network (CAN) schedulability analysis", 2007):
    bits(n) = 8 n + 47 + floor((34 + 8 n - 1) / 4)
47 = SOF, id, RTR, IDE, r0, DLC, CRC, delimiters, ACK, EOF and the 3-bit intermission. An 8-byte
frame is 135 bits, so a 1 Mbit/s bus carries at most ~7,400 such frames/s (~8,900 without
stuffing). The budget is conservative on purpose: it must hold for any payload.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import can


def frame_bits(n_bytes: int, worst_case_stuffing: bool = True) -> int:
    if not 0 <= n_bytes <= 8:
        raise ValueError("a classical CAN frame carries 0..8 data bytes")
    stuff = (34 + 8 * n_bytes - 1) // 4 if worst_case_stuffing else 0
    return 8 * n_bytes + 47 + stuff


_BITS = tuple(frame_bits(n) for n in range(9))   # worst-case bits of a frame by its data length


@dataclass(frozen=True)
class CyclicTraffic:
    """Frames of one bus per second for a control rate (Hz): per SYNC cycle one SYNC (0 bytes),
    one RPDO1 and one TPDO1 (8 bytes each) per module; every ``tpdo2_divider``-th cycle one TPDO2
    (6 bytes: torque, temperature, error code) per module; heartbeats (1 byte) of the host and of every module."""

    rate_hz: float
    modules: int
    tpdo2_divider: int = 10
    host_heartbeat_s: float = 0.02
    module_heartbeat_s: float = 0.05

    def bits_per_second(self) -> float:
        cyc = frame_bits(0) + self.modules * 2 * frame_bits(8)
        slow = self.modules * frame_bits(6) / self.tpdo2_divider
        hb = frame_bits(1) * (1 / self.host_heartbeat_s + self.modules / self.module_heartbeat_s)
        return self.rate_hz * (cyc + slow) + hb

    def frames_per_second(self) -> float:
        return (self.rate_hz * (1 + 2 * self.modules + self.modules / self.tpdo2_divider)
                + 1 / self.host_heartbeat_s + self.modules / self.module_heartbeat_s)

    def load(self, bitrate: float) -> float:
        """Fraction of the bus (0..1) these frames occupy."""
        return self.bits_per_second() / bitrate


class BusLoadMeter(can.Listener):
    """Counts frames seen on a bus (a python-can Listener) and frames sent (``count_sent``) in 10 ms
    bins over a sliding window; ``rates()`` gives frames/s, bits/s and load from what went by."""

    BIN_S = 0.01

    def __init__(self, bitrate: float, window_s: float = 1.0):
        self.bitrate = float(bitrate)
        self.nbins = max(1, int(round(window_s / self.BIN_S)))
        self.window_s = self.nbins * self.BIN_S
        self._frames = [0] * self.nbins
        self._bits = [0] * self.nbins
        self._bin = int(time.monotonic() / self.BIN_S)
        self._lock = threading.Lock()

    def _advance(self, now_bin: int):
        for b in range(self._bin + 1, min(now_bin, self._bin + self.nbins) + 1):
            self._frames[b % self.nbins] = self._bits[b % self.nbins] = 0
        self._bin = max(self._bin, now_bin)

    def _add(self, bits: int):
        b = int(time.monotonic() / self.BIN_S)
        i = b % self.nbins
        with self._lock:
            if b != self._bin:
                self._advance(b)
            self._frames[i] += 1
            self._bits[i] += bits

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame:   # the controller's report, not traffic (can_errors.ErrorFrames)
            return
        self._add(_BITS[min(len(msg.data), 8)])

    def count_sent(self, n_bytes: int) -> None:
        self._add(_BITS[n_bytes] if 0 <= n_bytes <= 8 else frame_bits(n_bytes))   # the latter raises

    def rates(self) -> dict:
        """Over the last full window (the current, partial bin excluded)."""
        with self._lock:
            self._advance(int(time.monotonic() / self.BIN_S))
            cur = self._bin % self.nbins
            frames = sum(self._frames) - self._frames[cur]
            bits = sum(self._bits) - self._bits[cur]
        span = self.window_s - self.BIN_S
        return {"frames_per_s": frames / span, "bits_per_s": bits / span, "load": bits / span / self.bitrate}
