"""A ring of fixed-width records in shared memory, from one real-time thread to another process
(rclpy-free).

Why a process and not a thread: CPython's GIL is a lock shared with every thread of a process,
rclpy's publish holds it while Fast DDS serializes and writes (and blocks, for a reader that
stopped), and a cycle thread waking at its deadline waits for it. A publisher in a process of its
own shares nothing with the cycle but this memory (exo_common.monitor_relay).

The memory is an anonymous memfd (no name to clean up; the reader gets the file descriptor through
``subprocess.Popen(pass_fds=...)``). Layout, all little-endian machine words:

    header   write_seq u64 | dropped u64 | read_seq u64 | width u64 | slots u64 | (pad to 64 B)
    slot i   seq u64 | crc u32 | pad u32 | width x f64

``put`` (the writer, one thread) writes record k into slot k % slots: seq 0 (being written), the
values, their CRC-32 (seeded with k), then seq k and the header's write_seq. It never waits: a
reader more than ``slots - 1`` records behind loses the oldest ones, which it counts (``dropped``,
written by the reader into the header, where the writer side reads it). ``take`` (the reader)
copies each record and keeps it only when seq and CRC match, so a record the writer overwrote
during the copy is counted as dropped, never delivered torn -- whatever the CPU's store order.
"""
from __future__ import annotations

import mmap
import os
import struct
import zlib

import numpy as np

HEADER_BYTES = 64
_SLOT_HEAD = 16   # seq u64, crc u32, pad u32
_U64, _U32 = struct.Struct("=Q"), struct.Struct("=I")   # native order: numpy's views read them


class CycleRing:
    def __init__(self, width: int, slots: int, fd: int | None = None):
        """Writer side: ``fd`` None makes the memory (``self.fd`` to hand to the reader). Reader
        side: ``fd`` from the writer; ``width`` and ``slots`` must be the writer's (checked)."""
        if width < 1 or slots < 3:
            raise ValueError(f"cycle ring: width {width} >= 1 and slots {slots} >= 3 needed")
        self.width, self.slots = int(width), int(slots)
        self.slot_bytes = _SLOT_HEAD + 8 * self.width
        size = HEADER_BYTES + self.slots * self.slot_bytes
        self.owner = fd is None
        if self.owner:
            fd = os.memfd_create("exo-cycle-ring", os.MFD_CLOEXEC)
            os.ftruncate(fd, size)
        elif os.fstat(fd).st_size != size:
            with mmap.mmap(fd, HEADER_BYTES) as mm:
                hdr = np.frombuffer(mm, dtype=np.uint64, count=5).tolist()
            raise ValueError(f"cycle ring: the writer's is {hdr[3]} wide x {hdr[4]} slots, not {width} x {slots}")
        self.fd = fd
        self._mm = mmap.mmap(fd, size)
        buf = np.frombuffer(self._mm, dtype=np.uint8)
        self._hdr = buf[:HEADER_BYTES].view(np.uint64)
        if self.owner:
            self._hdr[3], self._hdr[4] = self.width, self.slots
        body = buf[HEADER_BYTES:].reshape(self.slots, self.slot_bytes)
        self._seq = [row[0:8].view(np.uint64) for row in body]
        self._crc = [row[8:12].view(np.uint32) for row in body]
        self._data = [row[_SLOT_HEAD:].view(np.float64) for row in body]
        self._values = struct.Struct(f"={self.width}d")
        self._buf = memoryview(self._mm)
        self._k = int(self._hdr[0])        # writer: the last record written
        self._next = int(self._hdr[2]) + 1 if not self.owner else 1   # reader: the next record to read
        self._dropped = int(self._hdr[1])

    # ------------------------------------------------------------------ writer (one thread)
    def put(self, record) -> int:
        """Write ``record`` (``width`` floats); returns its sequence number (1, 2, ...). No lock,
        no allocation beyond the CRC's integer, no system call."""
        k = self._k + 1
        i = k % self.slots
        self._seq[i][0] = 0
        data = self._data[i]
        data[:] = record
        self._crc[i][0] = zlib.crc32(data, k & 0xFFFFFFFF)
        self._seq[i][0] = k
        self._hdr[0] = k
        self._k = k
        return k

    def put_values(self, *values) -> int:
        """``put`` of a record given as ``width`` numbers, packed straight into the slot: the same
        order of writes, half the time of ``put`` for a short record built as a list (1.6 against
        3.3 us for the CAN log's 14 numbers)."""
        k = self._k + 1
        off = HEADER_BYTES + (k % self.slots) * self.slot_bytes
        mm = self._mm
        _U64.pack_into(mm, off, 0)
        self._values.pack_into(mm, off + _SLOT_HEAD, *values)
        _U32.pack_into(mm, off + 8, zlib.crc32(self._buf[off + _SLOT_HEAD:off + self.slot_bytes], k & 0xFFFFFFFF))
        _U64.pack_into(mm, off, k)
        _U64.pack_into(mm, 0, k)
        self._k = k
        return k

    @property
    def written(self) -> int:
        return int(self._hdr[0])

    @property
    def dropped(self) -> int:
        """Records the reader lost (it was more than ``slots - 1`` behind), as it counted them."""
        return int(self._hdr[1])

    @property
    def read(self) -> int:
        """The last record the reader took (or lost)."""
        return int(self._hdr[2])

    # ------------------------------------------------------------------ reader (one thread)
    def take(self) -> list[np.ndarray]:
        """The records written since the last take, oldest first (copies)."""
        w = int(self._hdr[0])
        out = []
        oldest = w - (self.slots - 2)   # the slot of w + 1 - slots may be the one being written now
        if self._next < oldest:
            self._dropped += oldest - self._next
            self._next = oldest
        while self._next <= w:
            k = self._next
            i = k % self.slots
            for _ in range(2):   # a second look: values not yet visible where the seq already is
                seq = int(self._seq[i][0])
                data = self._data[i].copy()
                crc = int(self._crc[i][0])
                whole = seq == k and int(self._seq[i][0]) == k and crc == zlib.crc32(data, k & 0xFFFFFFFF)
                if whole:
                    break
            if whole:
                out.append(data)
            elif int(self._hdr[0]) + 1 >= k + self.slots or seq == k:
                self._dropped += 1   # overwritten under the copy (the writer is a lap ahead), or corrupt
            else:
                break   # announced, not yet visible here: the next take has it
            self._next = k + 1
        self._hdr[1] = self._dropped
        self._hdr[2] = self._next - 1
        return out

    def close(self):
        self._hdr = self._seq = self._crc = self._data = None
        self._buf.release()
        try:
            self._mm.close()
        except BufferError:   # a view of the caller's still exists: the mapping goes with it
            pass
        if self.owner:
            os.close(self.fd)
