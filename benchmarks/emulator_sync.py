"""How fast the emulated modules answer SYNC (a benchmark, not a test).

A 4-module ModuleEmulator on python-can's virtual bus, a host bus in the same process (as in the
simulated walk, where the emulator shares the driver's process and GIL). The modules are started
(NMT) and enabled (CiA 402 walk by RPDO1), then every 1/rate s the host sends SYNC k, waits for the
four TPDO1s of SYNC k and sends the four RPDO1s (controlword 0x0F, a torque) for SYNC k+1, as the
driver's cycle does. Measured per SYNC: the answer time (SYNC handed to the bus -> the 4th TPDO1
received by the host), p50/p99/max; the CPU time of the emulator's SYNC handler and of its whole
receive thread (python-can's Notifier: dispatch, RPDOs and heartbeats included).

The baseline is the emulator and plant of another revision (default ``main``), extracted with
``git archive`` into a temporary directory and imported as a separate package, measured in the
same run on its own virtual channel; the figures are printed with their ratio old / new.
A third rig, the floor, answers each SYNC with four frames from a plain python-can thread.
The three rigs take turns of 250 SYNCs (one at a time in the process), so that the changing load
of this shared machine falls on all of them alike. ``--busy-threads N`` adds N pure-Python threads that spin in this process (the driver's other
threads competing for the GIL: ROS publishing, the executor).

    PYTHONPATH=... python benchmarks/emulator_sync.py [--syncs 5000] [--rate 500] [--base main]
        [--busy-threads N] [--switch-interval-ms MS]

What python-can's virtual bus costs (measured with this machine's python-can 4.6.1): ``send``
deep-copies the frame for every other bus on the channel (``receive_own_messages`` is False by
default, as everywhere here, so the sender's own queue is skipped: one copy per frame with the
driver's and the emulator's bus on a channel -- no redundant copies). The waste is in how:
``Message.__deepcopy__`` runs copy.deepcopy on the channel and the bytearray, 6.7 us per frame,
where constructing the copy directly (``Message(..., data=bytearray(m.data))``) takes 1.3 us;
send + recv through the queue is ~11 us per frame in all. At ~10 frames per cycle per bus that is
~50 us of a 2 ms cycle per bus in deepcopy overhead. A VirtualBus subclass with a direct copy in
``send`` would remove it; it belongs where the buses are made (can_driver_node, the tests).
In one process the GIL decides the rest: a thread woken by a frame waits until the running
thread blocks or CPython's switch interval (5 ms) runs out, so an answer cannot arrive before the
emulator's whole SYNC handler has run (hence the plant made cheap, not only moved after the TPDO1s).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import struct
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from io import BytesIO
from pathlib import Path

import can
import numpy as np

REPO = Path(__file__).resolve().parents[1]
PKG = "exo_ws/src/exo_can_driver/exo_can_driver"
TPDO1 = range(0x181, 0x185)


def base_package(rev: str, into: Path) -> str:
    """The exo_can_driver package of revision ``rev`` as package ``exo_can_driver_base`` in ``into``."""
    tar = subprocess.run(["git", "-C", str(REPO), "archive", rev, PKG], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    (into / PKG).rename(into / "exo_can_driver_base")
    sys.path.insert(0, str(into))
    return "exo_can_driver_base"


def thread_cpu(thread: threading.Thread) -> float:
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def _answer_time(host) -> float | None:
    """SYNC handed to the bus -> the 4th TPDO1 received (s); None: not within 0.1 s."""
    t0 = time.perf_counter()
    host.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
    seen = 0
    while seen < 4:
        m = host.recv(0.1)
        if m is None:
            return None
        if m.arbitration_id in TPDO1:
            seen += 1
    return time.perf_counter() - t0


class EmulatorRig:
    """A ModuleEmulator of package ``pkg`` and a host bus on their own virtual channel."""

    def __init__(self, pkg: str, channel: str):
        config = importlib.import_module(f"{pkg}.config")
        emulator = importlib.import_module(f"{pkg}.emulator")
        self.ebus = can.Bus(interface="virtual", channel=channel)
        self.host = can.Bus(interface="virtual", channel=channel)
        self.emu = emulator.ModuleEmulator(self.ebus, config.load(interface="virtual", channels=[channel]))
        # the SYNC handler's CPU time, by wrapping the subscribed bound method
        self.handler_cpu = 0.0
        subs = self.emu.network.subscribers[0x080]
        inner = subs[0]

        def timed(*a):
            c = time.thread_time()
            inner(*a)
            self.handler_cpu += time.thread_time() - c

        subs[0] = timed
        self.reader = self.emu.network.notifier._readers[0]   # the Notifier's receive thread (python-can 4.x)
        self.host.send(can.Message(arbitration_id=0x000, data=[0x01, 0], is_extended_id=False))  # NMT start all
        time.sleep(0.2)
        while self.host.recv(0.02) is not None:
            pass

    def enable(self):
        """CiA 402 walk by RPDO1 (applied at the SYNC): fault reset, shutdown, switch on, enable
        operation. Right before measuring: the modules' 50 ms command watchdog runs meanwhile."""
        for nid in (1, 2, 3, 4):   # command watchdog 0x2001 off (SDO download, UNSIGNED16 = 0): a
            # stall of this shared VM (100-200 ms seen) would fault the modules and change the workload
            self.host.send(can.Message(arbitration_id=0x600 + nid, data=bytes([0x2B, 0x01, 0x20, 0, 0, 0, 0, 0]),
                                       is_extended_id=False))
        for cw in (0x80, 0x00, 0x06, 0x07, 0x0F):
            self.rpdo(cw)
            _answer_time(self.host)

    def states(self):
        return sorted({s["state"] for s in self.emu.snapshot().values()})

    def rpdo(self, cw, torque_permille=0):
        for nid in (1, 2, 3, 4):
            self.host.send(can.Message(arbitration_id=0x200 + nid, data=struct.pack("<HhI", cw, torque_permille, 0),
                                       is_extended_id=False))

    def cycle(self, k: int) -> float | None:
        """SYNC k, its answers, then the commands for SYNC k+1 (+-2 % rated torque, every 0.5 s)."""
        dt = _answer_time(self.host)
        self.rpdo(0x0F, 20 if (k // 250) % 2 else -20)
        return dt

    def cpu(self):
        return thread_cpu(self.reader), self.handler_cpu

    def close(self):
        self.emu.close()
        self.ebus.shutdown()
        self.host.shutdown()


class EchoRig:
    """The floor: a plain python-can thread that answers each SYNC with four prebuilt 8-byte frames
    (no CANopen, no plant) -- what the virtual bus and the thread wake-ups cost by themselves."""

    def __init__(self, channel: str):
        self.ebus = can.Bus(interface="virtual", channel=channel)
        self.host = can.Bus(interface="virtual", channel=channel)
        self.stop = threading.Event()
        frames = [can.Message(arbitration_id=i, data=bytes(8), is_extended_id=False) for i in TPDO1]
        self.handler_cpu = 0.0

        def run():
            while not self.stop.is_set():
                m = self.ebus.recv(0.1)
                if m is not None and m.arbitration_id == 0x080:
                    c = time.thread_time()
                    for f in frames:
                        self.ebus.send(f)
                    self.handler_cpu += time.thread_time() - c

        self.reader = threading.Thread(target=run, daemon=True)
        self.reader.start()

    def enable(self):
        pass

    def states(self):
        return ["-"]

    def cycle(self, k):
        dt = _answer_time(self.host)
        for nid in (1, 2, 3, 4):
            self.host.send(can.Message(arbitration_id=0x200 + nid, data=bytes(8), is_extended_id=False))
        return dt

    cpu = EmulatorRig.cpu

    def close(self):
        self.stop.set()
        self.reader.join()
        self.ebus.shutdown()
        self.host.shutdown()


def measure(rigs: dict, n: int, rate: float, block: int = 250) -> dict:
    """Every rig ``n`` SYNCs at ``rate``, in turns of ``block`` SYNCs: one rig at a time in the
    process (the others idle, their watchdog thread only), and all under the same load of this
    shared machine, which changes over seconds."""
    period = 1.0 / rate
    answer = {k: np.full(n, np.nan) for k in rigs}
    cpu0 = {}
    for label, rig in rigs.items():
        rig.enable()
        cpu0[label] = rig.cpu()
    for start in range(0, n, block):
        for label, rig in rigs.items():
            t_next = time.perf_counter()
            for i in range(start, min(n, start + block)):
                dt = rig.cycle(i)
                if dt is not None:
                    answer[label][i] = dt
                t_next += period
                while (wait := t_next - time.perf_counter()) > 0:
                    time.sleep(wait)
    out = {}
    for label, rig in rigs.items():
        (r1, h1), (r0, h0) = rig.cpu(), cpu0[label]
        out[label] = dict(answer=answer[label], late=int(np.isnan(answer[label]).sum()),
                          reader_cpu=(r1 - r0) / n, handler_cpu=(h1 - h0) / n, states=rig.states())
    return out


def spin(stop: threading.Event):
    x = 0
    while not stop.is_set():
        for _ in range(1000):
            x += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--syncs", type=int, default=5000)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--base", default="main", help="git revision of the baseline emulator (default main)")
    ap.add_argument("--busy-threads", type=int, default=0)
    ap.add_argument("--switch-interval-ms", type=float, default=None,
                    help="sys.setswitchinterval for this run (CPython's default 5 ms)")
    a = ap.parse_args()
    if a.switch_interval_ms is not None:
        sys.setswitchinterval(a.switch_interval_ms / 1e3)
    # the emulators not yet driven while the others are set up trip their 50 ms command watchdog
    # (EMCY, FAULT); enable() turns it off and resets them right before the measurement
    logging.basicConfig(level=logging.ERROR)
    stop = threading.Event()
    busy = [threading.Thread(target=spin, args=(stop,), daemon=True) for _ in range(a.busy_threads)]
    for t in busy:
        t.start()
    with tempfile.TemporaryDirectory() as tmp:
        base = base_package(a.base, Path(tmp))
        rigs = {f"base ({a.base})": EmulatorRig(base, "bench-sync-base"),
                "new (work tree)": EmulatorRig("exo_can_driver", "bench-sync-new"),
                "floor (echo)": EchoRig("bench-sync-echo")}
        try:
            res = measure(rigs, a.syncs, a.rate)
        finally:
            for r in rigs.values():
                r.close()
    stop.set()
    print(f"{a.syncs} SYNCs at {a.rate:.0f} Hz, 4 modules, python-can virtual bus, one process"
          f"{f', {a.busy_threads} busy thread(s)' if a.busy_threads else ''}; sys.getswitchinterval "
          f"{sys.getswitchinterval() * 1e3:.1f} ms")
    rows = {}
    for label, r in res.items():
        v = r["answer"][np.isfinite(r["answer"])]
        rows[label] = (np.percentile(v, 50), np.percentile(v, 99), v.max(), r["handler_cpu"], r["reader_cpu"])
        print(f"{label:18s} SYNC -> 4th TPDO1 p50 {rows[label][0] * 1e6:6.0f} us  p99 {rows[label][1] * 1e6:6.0f} us  "
              f"max {rows[label][2] * 1e6:6.0f} us  | CPU per SYNC: handler {r['handler_cpu'] * 1e6:5.0f} us, "
              f"receive thread {r['reader_cpu'] * 1e6:5.0f} us | no answer within 0.1 s: {r['late']} | "
              f"states at the end {r['states']}")
    b, new, floor = rows.values()
    names = ("p50", "p99", "max", "handler CPU", "receive-thread CPU")
    print("ratio base / new    " + "  ".join(f"{name} {x / y:5.2f}" for name, x, y in zip(names, b, new)))
    print("ratio new / floor   " + "  ".join(f"{name} {x / y:5.2f}" for name, x, y in zip(names, new, floor)))
    print(f"period {1e6 / a.rate:.0f} us: new p99 is {new[1] * a.rate * 100:.0f} % of it")

if __name__ == "__main__":
    main()
