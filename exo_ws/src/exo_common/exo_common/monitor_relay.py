"""The per-cycle monitoring topics, published by a process of its own.

A real-time cycle thread (the CAN driver's) fills one record per cycle -- for each topic a stamp
and the position, velocity and effort of its names -- and ``MonitorRelay.publish`` puts it into a
shared-memory ring (exo_common.cycle_ring) and wakes the relay through an eventfd: a copy and a
system call, no lock shared with anything else, no rclpy. The relay process (``main`` below, its
own rclpy context and DDS participant, node ``<owner>_monitor`` in the owner's namespace) takes the
records in order and publishes each block as a sensor_msgs/JointState (header stamp = the block's
stamp, s; the names and units are the owner's: rad, rad/s, N m). So a subscriber that stops, or a
slow DDS write, holds up the relay only; a relay more than the ring behind loses the oldest
records and counts them (``dropped``, reported in the owner's /diagnostics).

The relay ends when its owner asks (SIGTERM, after the ring is drained) or when the owner is gone
(its parent process changed: a killed control process leaves no relay behind).
"""
from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np

from . import leave_realtime
from .cycle_ring import CycleRing
from .polling import poll_until

PARENT_CHECK_S = 0.2   # the relay looks at its parent this often when no record comes


@dataclass
class Block:
    """One topic's part of the record: views into it, filled by the cycle thread."""
    stamp: np.ndarray      # 1 element: s since the epoch (the header stamp)
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def fill(self, stamp: float, position, velocity, effort) -> None:
        self.stamp[0] = stamp
        self.position[:] = position
        self.velocity[:] = velocity
        self.effort[:] = effort


def _width(blocks) -> int:
    """Floats in a record of the (topic, names) blocks: per block a stamp, then 3 x len(names)."""
    return sum(1 + 3 * len(names) for _, names in blocks)


def blocks_of(record: np.ndarray, blocks) -> list[Block]:
    """``record``'s parts (views), one Block per (topic, names) block, in order."""
    out, a = [], 0
    for _, names in blocks:
        n = len(names)
        out.append(Block(record[a:a + 1], record[a + 1:a + 1 + n], record[a + 1 + n:a + 1 + 2 * n],
                         record[a + 1 + 2 * n:a + 1 + 3 * n]))
        a += 1 + 3 * n
    return out


class MonitorRelay:
    """The owner's side (no rclpy): ``blocks`` = [(resolved topic name, names)], ``slots`` records
    of ring. ``start()`` spawns the relay; ``blocks_views`` are the cycle thread's to fill;
    ``publish()`` hands the record over."""

    def __init__(self, node_name: str, namespace: str, blocks, slots: int, domain_id: int | None = None,
                 batch_s: float = 0.0, qos_depth: int = 100):
        """``domain_id``: the owner's ROS domain (its context's ``get_domain_id()``); None = the
        environment's. ``batch_s``: after each wake-up the relay waits this long (s) before the
        next, taking the records of that time at once -- fewer wake-ups and context switches for
        topics that are monitored and recorded; 0 = each record as soon as it is written (a
        controller of its own closes its loop over them)."""
        self.spec = {"node": node_name, "namespace": namespace, "qos_depth": int(qos_depth), "domain_id": domain_id,
                     "batch_s": float(batch_s),
                     "blocks": [[topic, list(names)] for topic, names in blocks], "slots": int(slots)}
        width = _width(self.spec["blocks"])
        self.ring = CycleRing(width, slots)
        self.record = np.zeros(width)
        self.blocks_views = blocks_of(self.record, self.spec["blocks"])
        self._efd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        self._ready_r, self._ready_w = os.pipe2(os.O_CLOEXEC | os.O_NONBLOCK)   # the relay's "up"
        self._up = False
        self.proc: subprocess.Popen | None = None

    def start(self):
        """Spawn the relay (the same Python, this process's environment: discovery range, RMW;
        its output goes where this process's does)."""
        cmd = [sys.executable, "-m", "exo_common.monitor_relay", json.dumps(self.spec),
               str(self.ring.fd), str(self._efd), str(os.getpid()), str(self._ready_w)]
        self.proc = subprocess.Popen(cmd, pass_fds=(self.ring.fd, self._efd, self._ready_w))
        os.close(self._ready_w)
        return self

    @property
    def up(self) -> bool:
        """The relay has made its publishers (its imports and DDS participant are done: starting
        them costs seconds of CPU and file reads, in the one-CPU guest enough to stall a cycle)."""
        if not self._up:
            try:
                self._up = bool(os.read(self._ready_r, 1))
            except BlockingIOError:
                pass
        return self._up

    def publish(self) -> None:
        """In the cycle thread: the record as it is now, to the relay."""
        self.ring.put(self.record)
        try:
            os.eventfd_write(self._efd, 1)
        except BlockingIOError:   # the counter is full: the relay is awake anyway
            pass

    @property
    def dropped(self) -> int:
        return self.ring.dropped

    @property
    def behind(self) -> int:
        """Records written that the relay has not taken yet."""
        return self.ring.written - self.ring.read

    @property
    def alive(self) -> bool:
        return self.proc is not None and leave_realtime.exit_status(self.proc) is None

    def close(self, drain_s: float = 1.0):
        """Let the relay publish what is in the ring (up to ``drain_s``), then stop it."""
        if self.proc is not None:
            poll_until(lambda: self.behind == 0 or not self.alive, drain_s, step_s=0.01)
            leave_realtime.reap(self.proc, 3.0, terminate=True)
            self.proc = None
        os.close(self._efd)
        os.close(self._ready_r)
        self.ring.close()


# ---------------------------------------------------------------------------------------- the relay

def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    # the owner's pid from the owner: one that died before this line ran is noticed as well
    spec, ring_fd, efd, owner, ready = json.loads(argv[0]), int(argv[1]), int(argv[2]), int(argv[3]), int(argv[4])
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))   # Ctrl-C of the group: the owner says when
    try:   # not the owner's SCHED_FIFO (inherited through the spawn): monitoring yields to the cycle
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from .ros_io import stamp_msg

    ring = CycleRing(_width(spec["blocks"]), spec["slots"], fd=ring_fd)
    rclpy.init(args=[], domain_id=spec["domain_id"], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(spec["node"], namespace=spec["namespace"], start_parameter_services=False,
                             enable_rosout=False)
    qos = QoSProfile(depth=spec["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
    # one message object per topic, filled anew for each record
    outs = [(node.create_publisher(JointState, topic, qos), JointState(name=names)) for topic, names in spec["blocks"]]
    os.write(ready, b"1")
    os.close(ready)

    def relay():
        for rec in ring.take():
            for (pub, msg), b in zip(outs, blocks_of(rec, spec["blocks"])):
                msg.header.stamp = stamp_msg(float(b.stamp[0]))
                msg.position, msg.velocity, msg.effort = b.position.tolist(), b.velocity.tolist(), b.effort.tolist()
                pub.publish(msg)

    poller = select.poll()
    poller.register(efd, select.POLLIN)
    try:
        while not stop and os.getppid() == owner:
            if poller.poll(PARENT_CHECK_S * 1000):
                try:
                    os.eventfd_read(efd)
                except BlockingIOError:
                    pass
            relay()
            if spec["batch_s"] > 0:
                time.sleep(spec["batch_s"])
        relay()   # what came since the last wake-up
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
