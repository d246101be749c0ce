"""canopen Network with the two things a safety-relevant stack needs on top: every frame counted
(bus load from the frames actually sent and received), and a receive path that survives bad input.

canopen dispatches received frames to subscribers inside python-can's Notifier thread; an exception
there (a PDO shorter than its mapping cannot be decoded) would stop the thread and with it all
reception. ``notify`` therefore checks registered frame lengths first (a wrong length is counted
and reported through ``on_malformed``, never decoded) and contains any other callback error.
"""
from __future__ import annotations

import logging

import canopen

from .bus_load import BusLoadMeter

log = logging.getLogger(__name__)


class GuardedNetwork(canopen.Network):
    def __init__(self, bus, bitrate: float, on_malformed=None):
        super().__init__(bus)
        self.meter = BusLoadMeter(bitrate)
        self.listeners.append(self.meter)
        self.expected_length: dict[int, int] = {}   # COB-ID -> data length in bytes
        self.on_malformed = on_malformed            # callback(can_id, data)
        self.malformed_frames = 0
        self.callback_errors = 0

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        super().send_message(can_id, data, remote)
        self.meter.count_sent(len(data))

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        want = self.expected_length.get(can_id)
        if want is not None and len(data) != want:
            self.malformed_frames += 1
            if self.on_malformed is not None:
                self.on_malformed(can_id, bytes(data))
            return
        try:
            super().notify(can_id, data, timestamp)
        except Exception:  # noqa: BLE001 - keep receiving whatever one handler did
            self.callback_errors += 1
            log.exception("error handling CAN frame 0x%03X %s", can_id, bytes(data).hex())
