"""A standard CAN log of every frame the driver sends and receives (rclpy-free).

The format follows the file name, as python-can's ``can.Logger`` chooses it: ``.log`` is candump's
``-l`` format (replay with can-utils' ``canplayer -I FILE`` or python-can's ``can.LogReader``),
``.asc`` Vector ASC (with Rx/Tx). Timestamps are seconds since the epoch (CLOCK_REALTIME), the clock
of the bag's receive times, so the two line up. A received frame carries its receive time at the
host as the interface gives it (python-can's ``msg.timestamp``: on SocketCAN the kernel's receive
time, on python-can's virtual bus the instant it was put on the bus); a sent frame the time it was
handed to the bus (taken just before the send call).

The lines are in timestamp order (monotonic in file order, what ``canplayer`` and ``can.LogReader``
need to replay it). Frames come from several threads (the Notifier's receive thread per bus, the
SYNC cycle's sends, the heartbeat task), and a received frame reaches the log later than its
timestamp (the receive thread's latency: ~1 ms here, more in a stall). So frames are only queued
where they are handed over (a deque append: no lock, no formatting in the cycle's thread); one
writer thread keeps them in a heap ordered by timestamp and writes a frame once it is older than
``reorder_s`` (0.25 s: above the ~170 ms process stalls measured on this VM), so that a frame that
arrives late still sorts in. One that arrives later than that -- older than a frame already
written -- is written with the time of the last written line (the log must stay monotonic) and
counted: ``late_frames``, and by how much its time was raised at most, ``max_late_s``.
"""
from __future__ import annotations

import collections
import copy
import heapq
import itertools
import math
import threading
import time
from pathlib import Path

import can


# frames formatted per GIL hold: python-can's writer takes ~10 us a frame, and a write of the whole
# window at once (~250 frames at 500 Hz) held the GIL for ms while the bus cycle waited for it
YIELD_EVERY = 16


class CanLog(can.Listener):
    REORDER_S = 0.25   # s a frame waits to be written: a received frame this late still sorts in
    WRITE_S = 0.05     # s between the writer's rounds

    def __init__(self, path: str | Path, reorder_s: float = REORDER_S):
        if not reorder_s >= 0.0:
            raise ValueError(f"reorder_s must be >= 0 s, got {reorder_s}")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.reorder_s = reorder_s
        self._writer = can.Logger(path)
        self._queue = collections.deque()   # frames handed over, any thread (append is atomic)
        self._heap = []                     # (timestamp, seq, msg): the writer's reorder window
        self._seq = itertools.count()       # ties keep their hand-over order
        self._last = -math.inf              # timestamp of the last line written (s)
        self._lock = threading.Lock()       # the file and the heap: writer thread, flush, stop
        self.frames = 0                     # frames written
        self.late_frames = 0                # frames written with a raised timestamp (see above)
        self.max_late_s = 0.0
        self._closed = False
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="can-log", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ hand-over (any thread)
    def on_message_received(self, msg: can.Message) -> None:
        """A frame received (python-can's Notifier): logged with its ``timestamp``."""
        if not self._closed:
            self._queue.append(msg)

    def sent(self, channel: str, can_id: int, data: bytes, remote: bool = False,
             timestamp: float | None = None) -> None:
        """A frame this host put on ``channel``, handed to the bus at ``timestamp`` (s since the
        epoch, time.time(); None: now)."""
        self.sent_message(can.Message(timestamp=time.time() if timestamp is None else timestamp,
                                      arbitration_id=can_id, data=data, is_extended_id=False,
                                      is_remote_frame=remote, is_rx=False, channel=channel))

    def sent_message(self, msg: can.Message) -> None:
        """A frame this host sent, as it was handed to the bus (``msg.timestamp``: then, s since the
        epoch; ``is_rx`` False, ``channel`` the bus's name in the log); not changed afterwards."""
        if not self._closed:
            self._queue.append(msg)

    # ------------------------------------------------------------------ writing (one writer at a time)
    def _run(self):
        while not self._done.wait(self.WRITE_S):
            self._write_until(time.time() - self.reorder_s)

    def _write_until(self, upto: float) -> None:
        """Write, in timestamp order, every frame handed over with a timestamp <= ``upto``."""
        with self._lock:
            if self._writer is None:
                return
            q, heap, seq = self._queue, self._heap, self._seq
            while q:
                m = q.popleft()
                heapq.heappush(heap, (m.timestamp, next(seq), m))
            n = 0
            while heap and heap[0][0] <= upto:
                n += 1
                if n % YIELD_EVERY == 0:
                    time.sleep(0)   # let a waiting thread (the bus cycle) have the GIL between batches
                ts, _, m = heapq.heappop(heap)
                if ts < self._last:   # arrived after the window: keep the file monotonic, count it
                    self.late_frames += 1
                    self.max_late_s = max(self.max_late_s, self._last - ts)
                    m = copy.copy(m)  # the received object is the Notifier's, shared with listeners
                    m.timestamp = self._last
                self._last = m.timestamp
                self._writer.on_message_received(m)
                self.frames += 1

    def flush(self) -> None:
        """Write what is older than the reorder window and push it to the file (called
        periodically: a killed driver loses at most that and the window)."""
        self._write_until(time.time() - self.reorder_s)
        with self._lock:
            if self._writer is not None:
                self._writer.file.flush()

    def stop(self) -> None:
        """Write everything handed over until now, in order, and close the file."""
        self._closed = True
        self._done.set()
        if self._thread is not threading.current_thread():
            self._thread.join()
        self._write_until(math.inf)
        with self._lock:
            if self._writer is not None:
                self._writer.stop()
                self._writer = None
