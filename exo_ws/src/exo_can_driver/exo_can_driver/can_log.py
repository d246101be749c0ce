"""A standard CAN log of every frame the driver sends and receives (rclpy-free).

The format follows the file name, as python-can's ``can.Logger`` chooses it: ``.log`` is candump's
``-l`` format (replay with can-utils' ``canplayer -I FILE`` or python-can's ``can.LogReader``),
``.asc`` Vector ASC (with Rx/Tx). Timestamps are seconds since the epoch (CLOCK_REALTIME), the clock
of the bag's receive times, so the two line up: on SocketCAN the kernel's receive time, on
python-can's virtual bus the sender's send time; the driver's own frames carry their send time.
Lines are in the order the frames were handled, from two threads (the Notifier's receive thread,
the SYNC cycle's sends; one lock): a received frame handled late can carry an earlier time than the
line before it (by the receive thread's latency, ~1 ms here).
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

import can


class CanLog(can.Listener):
    def __init__(self, path: str | Path):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._writer = can.Logger(path)
        self._lock = threading.Lock()
        self.frames = 0

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            if self._writer is not None:
                self._writer.on_message_received(msg)
                self.frames += 1

    def sent(self, channel: str, can_id: int, data: bytes, remote: bool = False) -> None:
        """A frame this host put on ``channel``."""
        self.on_message_received(can.Message(timestamp=time.time(), arbitration_id=can_id, data=data,
                                             is_extended_id=False, is_remote_frame=remote, is_rx=False,
                                             channel=channel))

    def flush(self) -> None:
        """Push what is buffered to the file (called periodically: a killed driver loses at most that)."""
        with self._lock:
            if self._writer is not None:
                self._writer.file.flush()

    def stop(self) -> None:
        with self._lock:
            if self._writer is not None:
                self._writer.stop()
                self._writer = None
