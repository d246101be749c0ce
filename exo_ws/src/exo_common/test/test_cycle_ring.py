"""cycle_ring.CycleRing: records in order across processes; a reader that falls behind loses the
oldest and counts each one; a record changed under the reader's copy is never delivered."""
import subprocess
import sys

import numpy as np
import pytest

from exo_common.cycle_ring import CycleRing


def records(n, width, start=0):
    return [np.arange(width, dtype=float) + 1000 * k for k in range(start, start + n)]


READER = """
import sys
import numpy as np
from exo_common.cycle_ring import CycleRing
reader = CycleRing(5, 64, fd=int(sys.argv[1]))
got = []
while len(got) < 40:
    got += reader.take()
print(" ".join(str(int(r[0])) for r in got), reader.dropped, flush=True)
"""


def test_in_order_through_the_file_descriptor_in_another_process():
    w = CycleRing(5, 64)
    sent = records(40, 5)
    # spawned as the relay is (a fork of a process with rclpy's threads is not safe)
    reader = subprocess.Popen([sys.executable, "-c", READER, str(w.fd)], pass_fds=(w.fd,), stdout=subprocess.PIPE,
                              text=True)
    for rec in sent:
        w.put(rec)
    out, _ = reader.communicate(timeout=30)
    values, dropped = out.split()[:-1], out.split()[-1]
    assert [int(v) for v in values] == [int(r[0]) for r in sent] and dropped == "0"
    assert w.read == 40 and w.dropped == 0


def test_a_reader_behind_loses_the_oldest_and_counts_them():
    w = CycleRing(3, 10)
    r = CycleRing(3, 10, fd=w.fd)
    for rec in records(4, 3):
        w.put(rec)
    assert [x[0] for x in r.take()] == [0, 1000, 2000, 3000]
    for rec in records(25, 3, start=4):
        w.put(rec)   # the writer never waits: 25 records into 10 slots
    got = r.take()
    # the newest slots - 1 = 9 kept (the slot of the oldest may be under the writer's pen)
    assert [x[0] / 1000 for x in got] == list(range(20, 29))
    assert w.dropped == 25 - 9 and w.read == 29 and w.written == 29


def test_a_record_overwritten_under_the_copy_is_dropped_not_delivered():
    w = CycleRing(4, 8)
    r = CycleRing(4, 8, fd=w.fd)
    for rec in records(3, 4):
        w.put(rec)
    w._data[2 % 8][1] = -1.0   # record 2's values change after its CRC (a torn copy looks like this)
    got = r.take()
    assert [x[0] for x in got] == [0, 2000] and r.dropped == 1


def test_a_reader_of_another_layout_is_refused():
    w = CycleRing(4, 8)
    with pytest.raises(ValueError, match="4 wide x 8 slots, not 5 x 8"):
        CycleRing(5, 8, fd=w.fd)


def test_records_given_as_numbers_read_as_those_given_as_arrays():
    """The CAN log writes with put_values (struct), the relay with put (numpy): one layout, one
    CRC -- a reader takes both, in order, with their exact values, and still drops a torn one."""
    w = CycleRing(4, 8)
    r = CycleRing(4, 8, fd=w.fd)
    sent = [[1.798e9 + 0.123456789 * k, 0x181 + k, -2.5 * k, 255] for k in range(6)]
    for k, rec in enumerate(sent):
        (w.put(np.array(rec)) if k % 2 else w.put_values(*rec))
    assert [x.tolist() for x in r.take()] == sent
    w.put_values(1.0, 2.0, 3.0, 4.0)
    w._data[(w.written) % w.slots][2] = 9.0   # a value changed after its CRC: not delivered
    assert r.take() == [] and r.dropped == 1
