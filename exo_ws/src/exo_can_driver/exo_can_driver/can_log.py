"""A standard CAN log of every frame the driver sends and receives (rclpy-free).

The format follows the file name, as python-can's ``can.Logger`` chooses it: ``.log`` is candump's
``-l`` format (replay with can-utils' ``canplayer -I FILE`` or python-can's ``can.LogReader``),
``.asc`` Vector ASC (with Rx/Tx). Timestamps are seconds since the epoch (CLOCK_REALTIME), the clock
of the bag's receive times, so the two line up. A received frame carries its receive time at the
host as the interface gives it (python-can's ``msg.timestamp``: on SocketCAN the kernel's receive
time, on python-can's virtual bus the instant it was put on the bus); a sent frame the time it was
handed to the bus (taken just before the send call).

The file is written by a process of its own (``main`` below), as the monitoring topics are
published (exo_common.monitor_relay): python-can's writer takes ~10 us a frame, ~13 frames a cycle
per bus, and in the cycle's process that was ~160-200 us of CPU per cycle and a thread holding the
GIL the cycle thread waits for. Here a frame is handed over as one record in a shared-memory ring
(exo_common.cycle_ring; a lock among the threads that hand frames over: the Notifier's receive
thread per bus, the SYNC cycle's sends, the heartbeat task) and the writer takes them every
``WRITE_S``. The writer ends when asked (``stop``: after it wrote everything handed over) or when
its owner is gone (after the same): a killed driver loses no frame it handed over.

The lines are in timestamp order (monotonic in file order, what ``canplayer`` and ``can.LogReader``
need to replay it). A received frame reaches the log later than its timestamp (the receive
thread's latency: ~1 ms here, more in a stall). So the writer keeps frames in a heap ordered by
timestamp and writes a frame once it is older than ``reorder_s`` (0.25 s: above the ~170 ms process
stalls measured on this VM), so that a frame that arrives late still sorts in. One that arrives
later than that -- older than a frame already written -- is written with the time of the last
written line (the log must stay monotonic) and counted: ``late_frames``, and by how much its time
was raised at most, ``max_late_s``. A writer more than the ring (~3 s of two busy buses) behind
loses the oldest frames and counts them: ``dropped``.
"""
from __future__ import annotations

import heapq
import itertools
import json
import logging
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
from exo_common import leave_realtime
from exo_common.cycle_ring import CycleRing

log = logging.getLogger(__name__)

WRITE_S = 0.05       # s between the writer's rounds
SLOTS = 1 << 16      # frames the ring holds
# a record: timestamp, CAN id, flags, dlc, data length, channel index, 8 data bytes
WIDTH = 14
REMOTE, ERROR, EXTENDED, RX = 1, 2, 4, 8
_PAD = tuple([0] * (8 - n) for n in range(9))


class CanLog(can.Listener):
    REORDER_S = 0.25   # s a frame waits to be written: a received frame this late still sorts in

    def __init__(self, path: str | Path, reorder_s: float = REORDER_S):
        if not reorder_s >= 0.0:
            raise ValueError(f"reorder_s must be >= 0 s, got {reorder_s}")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.reorder_s = reorder_s
        self._ring = CycleRing(WIDTH, SLOTS)
        self._lock = threading.Lock()       # the ring's writer side and the channel names: any thread
        self._channels: dict = {None: -1}   # channel name -> index in the records
        self._handed = 0
        self._closed = False
        self.late_frames = 0                # known once stopped (the writer's report)
        self.max_late_s = 0.0
        self._written = None                # frames written, from the writer's report
        self._dropped = 0
        self.failure = ""                   # why stop() found no writer to finish the file ("" = it did)
        self._flushes = itertools.count(1)
        cmd = [sys.executable, "-m", "exo_can_driver.can_log", str(path), repr(float(reorder_s)),
               str(self._ring.fd), str(os.getpid())]
        self._proc = subprocess.Popen(cmd, pass_fds=(self._ring.fd,), stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, text=True, bufsize=1)

    # ------------------------------------------------------------------ hand-over (any thread)
    def on_message_received(self, msg: can.Message) -> None:
        """A frame received (python-can's Notifier): logged with its ``timestamp``."""
        self._put(msg.timestamp, msg.arbitration_id, msg.is_remote_frame, msg.is_error_frame,
                  msg.is_extended_id, msg.is_rx, msg.dlc, msg.data, msg.channel)

    def sent(self, channel: str, can_id: int, data: bytes, remote: bool = False,
             timestamp: float | None = None) -> None:
        """A frame this host put on ``channel``, handed to the bus at ``timestamp`` (s since the
        epoch, time.time(); None: now)."""
        self._put(time.time() if timestamp is None else timestamp, can_id, remote, False, False, False,
                  len(data), data, channel)

    def sent_message(self, msg: can.Message) -> None:
        """A frame this host sent, as it was handed to the bus (``msg.timestamp``: then, s since the
        epoch; ``is_rx`` False; ``channel`` the bus's name in the log): logged as it is."""
        self.on_message_received(msg)

    def _put(self, ts, can_id, remote, error, extended, rx, dlc, data, channel) -> None:
        flags = (REMOTE if remote else 0) | (ERROR if error else 0) | (EXTENDED if extended else 0) | (RX if rx else 0)
        n = min(len(data), 8)
        with self._lock:
            if self._closed:
                return
            ch = self._channels.get(channel)
            if ch is None:
                ch = self._channels[channel] = len(self._channels) - 1
                self._say({"channel": [ch, str(channel)]})   # before the first record that uses it
            self._ring.put_values(ts, can_id, flags, dlc, n, ch, *data[:n], *_PAD[n])
            self._handed += 1

    def _say(self, what: dict) -> None:
        try:
            self._proc.stdin.write(json.dumps(what) + "\n")
            self._proc.stdin.flush()
        except (BrokenPipeError, ValueError, OSError):   # the writer is gone: stop() says so
            pass

    # ------------------------------------------------------------------ the writer's side
    @property
    def frames(self) -> int:
        """Frames in the file: once stopped, as the writer counted them; before, those handed over
        (written within ``reorder_s`` + ``WRITE_S``) less those the writer lost."""
        if self._written is not None:
            return self._written
        return self._handed - self._ring.dropped

    @property
    def dropped(self) -> int:
        return self._dropped if self._written is not None else self._ring.dropped

    def flush(self, timeout: float = 5.0) -> None:
        """Write what is older than the reorder window and push it to the file, now; returns when
        that is done (the writer also does it every ``WRITE_S`` by itself)."""
        with self._lock:
            if self._closed:
                return
            k = next(self._flushes)
            self._say({"flush": k})
        self._answer(lambda a: a.get("flushed") == k, timeout)

    def _answer(self, done, timeout: float):
        end = time.monotonic() + timeout
        out = self._proc.stdout
        while time.monotonic() < end:
            if not select.select([out], [], [], max(0.0, end - time.monotonic()))[0]:
                break
            line = out.readline()
            if not line:
                break
            a = json.loads(line)
            if done(a):
                return a
        raise RuntimeError(f"the CAN log's writer for {self.path} did not answer "
                           f"(exit code {leave_realtime.exit_status(self._proc)}): the log may end early")

    def stop(self) -> None:
        """Write everything handed over until now, in order, and close the file."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        try:
            self._proc.stdin.close()   # end of input: the writer writes all and reports
        except (BrokenPipeError, OSError):
            pass
        try:
            report = self._answer(lambda a: "stats" in a, 30.0)["stats"]
            self._written, self._dropped = report["frames"], report["dropped"]
            self.late_frames, self.max_late_s = report["late_frames"], report["max_late_s"]
        except RuntimeError as exc:
            # the writer gone (killed): the file ends where it stopped. One line, and the caller's
            # close goes on (the driver stops the cycle, its buses and the relay all the same)
            self.failure = str(exc)
            self._dropped = self._ring.dropped
            self._written = self._handed - self._dropped   # handed over: how many reached the file is unknown
            log.error("%s", exc)
        finally:
            leave_realtime.reap(self._proc, 5.0)
            self._proc.stdout.close()
            self._ring.close()


# ---------------------------------------------------------------------------------------- the writer

class _Writer:
    """The reorder window in front of python-can's writer (one thread: the writer process's)."""

    def __init__(self, path: str):
        self.file = can.Logger(path)
        self.heap: list = []                # (timestamp, seq, message)
        self.seq = itertools.count()        # ties keep their hand-over order
        self.last = -math.inf               # timestamp of the last line written (s)
        self.frames = self.late_frames = 0
        self.max_late_s = 0.0

    def add(self, msg: can.Message) -> None:
        heapq.heappush(self.heap, (msg.timestamp, next(self.seq), msg))

    def write_until(self, upto: float) -> None:
        """Write, in timestamp order, every frame with a timestamp <= ``upto``."""
        heap = self.heap
        while heap and heap[0][0] <= upto:
            ts, _, m = heapq.heappop(heap)
            if ts < self.last:   # arrived after the window: keep the file monotonic, count it
                self.late_frames += 1
                self.max_late_s = max(self.max_late_s, self.last - ts)
                m.timestamp = self.last
            self.last = m.timestamp
            self.file.on_message_received(m)
            self.frames += 1


def _message(rec, names: dict) -> can.Message:
    ts, can_id, flags, dlc, n, ch = rec[:6].tolist()
    flags, n = int(flags), int(n)
    return can.Message(timestamp=ts, arbitration_id=int(can_id), is_extended_id=bool(flags & EXTENDED),
                       is_remote_frame=bool(flags & REMOTE), is_error_frame=bool(flags & ERROR),
                       is_rx=bool(flags & RX), dlc=int(dlc), data=bytes(rec[6:6 + n].astype(int).tolist()),
                       channel=names.get(int(ch)), check=False)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    path, reorder_s, ring_fd, owner = argv[0], float(argv[1]), int(argv[2]), int(argv[3])
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C of the group: the owner says when
    try:   # not the owner's SCHED_FIFO (inherited through the spawn): the log yields to the cycle
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass
    ring = CycleRing(WIDTH, SLOTS, fd=ring_fd)
    writer = _Writer(path)
    names: dict = {-1: None}
    pending, ended = b"", False
    stdin = sys.stdin.fileno()

    def answer(what):
        sys.stdout.write(json.dumps(what) + "\n")
        sys.stdout.flush()

    while True:
        if select.select([stdin], [], [], WRITE_S if not ended else 0)[0] and not ended:
            chunk = os.read(stdin, 65536)
            ended = not chunk
            pending += chunk
        *lines, pending = pending.split(b"\n")
        flushes = []
        for line in lines:
            say = json.loads(line)
            if "channel" in say:
                names[say["channel"][0]] = say["channel"][1]
            elif "flush" in say:
                flushes.append(say["flush"])
        for rec in ring.take():
            writer.add(_message(rec, names))
        done = ended or stop or os.getppid() != owner
        writer.write_until(math.inf if done else time.time() - reorder_s)
        writer.file.file.flush()
        for k in flushes:
            answer({"flushed": k})
        if done:
            break
    writer.file.stop()
    answer({"stats": {"frames": writer.frames, "late_frames": writer.late_frames,
                      "max_late_s": writer.max_late_s, "dropped": ring.dropped}})


if __name__ == "__main__":
    main()
