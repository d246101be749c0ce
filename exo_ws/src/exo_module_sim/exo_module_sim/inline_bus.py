"""The simulated walk's in-process CAN bus: python-can's virtual interface with the emulated
modules' side delivered in the sender's thread (rclpy-free; test equipment of the demo).

On python-can's VirtualBus every frame goes through a queue to a Notifier thread of each other
bus. With the emulated modules in the control process, that put their SYNC answer behind two
thread hand-overs under one GIL (measured: SYNC -> the 4th TPDO1 processed 0.5 ms at p50, several
ms at p99 on this 2-core VM). A wire has no such queue: every node sees a frame when it is sent.
``attach_inline(bus, network)`` makes ``bus`` (the emulator's) take the frames others send on its
channel in the sender's thread, straight into ``network``'s listeners; what the emulator sends goes
to the other buses' queues as usual. On vcan the emulator is a process of its own and none of this
applies.
"""
from __future__ import annotations

import queue
import time

from can import CanOperationError, Message
from can.interfaces.virtual import VirtualBus


class _InlineDelivery:
    """Stands in for a VirtualBus's receive queue: ``put`` (called by the sending bus) hands the
    frame to the listeners at once; ``get`` (the bus's own Notifier) never has one."""

    def __init__(self, listeners):
        self.listeners = listeners

    def put(self, msg, block=True, timeout=None):
        for callback in self.listeners:
            callback(msg)

    def get(self, block=True, timeout=None):
        time.sleep(0.1 if timeout is None else timeout)
        raise queue.Empty


def attach_inline(bus, network) -> None:
    """``bus``: a python-can VirtualBus whose canopen ``network`` is connected (its Notifier made)."""
    inline = _InlineDelivery(network.notifier.listeners)
    i = next(k for k, q in enumerate(bus.channel) if q is bus.queue)
    bus.channel[i] = bus.queue = inline


class FastVirtualBus(VirtualBus):
    """python-can's VirtualBus with a direct copy of each frame instead of ``deepcopy`` (6.7 us ->
    1.3 us a frame, measured by benchmarks/emulator_sync.py's author; ~10 frames a cycle per bus)."""

    stamped_monotonic = None   # when the last frame sent was stamped (monotonic s), see send

    @property
    def delivers_in_send(self) -> bool:
        """Whether a receiver on this channel takes frames in the sender's thread (attach_inline):
        a send then returns after their handling."""
        return any(isinstance(q, _InlineDelivery) for q in self.channel)

    def send(self, msg: Message, timeout=None) -> None:
        """The frame is on the bus when it is stamped (the timestamp every receiver and the CAN
        log see, wall clock), which ``stamped_monotonic`` gives on the monotonic clock: the driver's
        SYNC spacing counts from it (exo_can_driver.driver.sync_on_wire)."""
        self._check_if_open()
        self.stamped_monotonic = time.monotonic()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        data = bytes(msg.data)
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = Message(timestamp=timestamp, arbitration_id=msg.arbitration_id,
                           is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                           is_error_frame=msg.is_error_frame, dlc=msg.dlc, data=data,
                           channel=self.channel_id, is_rx=bus_queue is not self.queue, check=False)
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                raise CanOperationError("Could not send message to one or more recipients") from None


class DriverVirtualBus(FastVirtualBus):
    """The driver's end of an emulated bus. While the driver's bus cycle takes the frames itself
    (its read step, on a queue-based bus; the driver sets ``cycle_reads``), its Notifier's receive
    looks every ``POLL_S`` instead of waking at each frame put in the queue: each wake-up of
    another thread asks for the GIL in the middle of the cycle, which the cycle thread then has to
    give up (measured: 1,400 wake-ups a second at 500 Hz when it woke at each frame; polling every
    2 ms, 500 a second, still 2-5 x the periods over 150 % of polling every 50 ms: 34 and 102
    against 15 and 18 in two alternating pairs of 500 Hz walks). The cycle's read takes every
    frame waiting in the queue before its TPDO1s (EMCY, heartbeats, SDO answers that came since
    its last read), so what it does not wait for is dispatched at the next SYNC, within a period;
    the Notifier is the fallback for a cycle that does not run. Without the cycle (the set-up's
    SDO exchanges) the receive blocks as python-can's does."""

    POLL_S = 0.05
    cycle_reads = False

    def _recv_internal(self, timeout):
        if self.cycle_reads and (timeout is None or timeout > self.POLL_S):
            if self.queue.empty():   # a backlog goes without a pause
                time.sleep(self.POLL_S)
            timeout = 0.0
        return super()._recv_internal(timeout)
