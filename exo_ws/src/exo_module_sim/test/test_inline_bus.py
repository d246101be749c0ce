"""The demo's in-process bus (exo_module_sim.inline_bus): the driver's end of it, whose Notifier
looks every POLL_S while the driver's cycle takes the frames itself, and blocks as python-can's
virtual bus does otherwise."""
import threading
import time

import can

from exo_module_sim.inline_bus import DriverVirtualBus, FastVirtualBus


def pair(name):
    return FastVirtualBus(channel=name), DriverVirtualBus(channel=name)


def test_while_the_cycle_reads_a_frame_waits_at_most_a_poll_and_a_backlog_none():
    tx, rx = pair("poll-test")
    try:
        rx.cycle_reads = True
        # the Notifier's call, waiting when an EMCY comes: it has the frame within a poll or so
        sent = []
        threading.Timer(0.3, lambda: (sent.append(time.monotonic()), tx.send(
            can.Message(arbitration_id=0x081, data=[0x10, 0x82, 0x11], is_extended_id=False)))).start()
        msg = rx.recv(timeout=5.0)
        late = time.monotonic() - sent[0]
        assert msg.arbitration_id == 0x081 and late < DriverVirtualBus.POLL_S + 0.1, late
        for k in range(50):
            tx.send(can.Message(arbitration_id=0x80 + k % 8, data=[k], is_extended_id=False))
        t0 = time.monotonic()
        got = [rx.recv(timeout=1.0) for _ in range(50)]
        backlog_s = time.monotonic() - t0
        assert [m.data[0] for m in got] == list(range(50))
        # one by one with a pause each would take 50 polls; the backlog goes without pauses
        assert backlog_s < 0.05, backlog_s
        assert rx.recv(timeout=0.0) is None          # the cycle's own non-blocking look: unchanged
        # the mechanism (BusABC's interface method): one look after a pause, not a wait on the queue
        t0 = time.monotonic()
        assert rx._recv_internal(timeout=1.0) == (None, False)
        assert time.monotonic() - t0 < DriverVirtualBus.POLL_S + 0.1
        rx.cycle_reads = False
        t0 = time.monotonic()
        assert rx._recv_internal(timeout=0.3) == (None, False)
        assert time.monotonic() - t0 >= 0.29
    finally:
        tx.shutdown()
        rx.shutdown()


def test_without_the_cycle_a_receive_blocks_until_the_frame_and_no_longer():
    tx, rx = pair("block-test")
    try:
        assert not rx.cycle_reads
        threading.Timer(0.3, lambda: tx.send(can.Message(arbitration_id=0x581, data=[0x43],
                                                          is_extended_id=False))).start()
        t0 = time.monotonic()
        msg = rx.recv(timeout=5.0)                   # an SDO answer of the set-up: as python-can's
        waited = time.monotonic() - t0
        assert msg is not None and msg.arbitration_id == 0x581
        assert 0.25 < waited < 2.0, waited
    finally:
        tx.shutdown()
        rx.shutdown()
