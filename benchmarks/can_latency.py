"""CAN round-trip latency and achievable cycle rate with 4 emulated modules (a benchmark, not a test).

For each bus (python-can ``virtual`` in this process; SocketCAN ``vcan0`` with the emulator in a
separate process, when vcan0 exists -- scripts/bench-can provides one through UML otherwise):
- baseline: one 8-byte frame echoed by a plain python-can thread (send -> echo received);
- round trip: RPDO1 (the command) + SYNC sent -> TPDO1 of that module received, p50/p99;
- cycle rate: back-to-back cycles (SYNC + 4 RPDO1, wait for the 4 TPDO1) per second.
Figures are printed with their ratio to the baseline measured in the same run.

    .venv/bin/python benchmarks/can_latency.py [--cycles N]
"""
import argparse
import multiprocessing as mp
import os
import struct
import threading
import time

import can
import numpy as np

from exo_can_driver import config
from exo_module_sim import emulator


def emulate(interface, channel, ready, stop):
    bus = can.Bus(interface=interface, channel=channel)
    emu = emulator.ModuleEmulator(bus, config.load(interface=interface, channels=[channel]))
    ready.set()
    stop.wait()
    emu.close()
    bus.shutdown()


def baseline(interface, channel, n):
    a, b = can.Bus(interface=interface, channel=channel), can.Bus(interface=interface, channel=channel)
    stop = threading.Event()

    def echo():
        while not stop.is_set():
            m = b.recv(0.1)
            if m is not None and m.arbitration_id == 0x7E0:
                b.send(can.Message(arbitration_id=0x7E1, data=m.data, is_extended_id=False))

    th = threading.Thread(target=echo, daemon=True)
    th.start()
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        a.send(can.Message(arbitration_id=0x7E0, data=struct.pack("<Q", i), is_extended_id=False))
        while True:
            m = a.recv(1.0)
            if m is None or m.arbitration_id == 0x7E1:
                break
        out.append(time.perf_counter() - t0)
    stop.set()
    th.join()
    a.shutdown()
    b.shutdown()
    return np.array(out)


def cycles(interface, channel, n, node_ids=(1, 2, 3, 4)):
    bus = can.Bus(interface=interface, channel=channel)
    bus.send(can.Message(arbitration_id=0x000, data=[0x01, 0], is_extended_id=False))  # NMT start all
    time.sleep(0.2)
    while bus.recv(0.05) is not None:  # drain boot-up and heartbeat frames
        pass
    rpdo = struct.pack("<HhI", 0x0000, 0, 0)
    rtt, t_start = [], time.perf_counter()
    for _ in range(n):
        t0 = time.perf_counter()
        for nid in node_ids:
            bus.send(can.Message(arbitration_id=0x200 + nid, data=rpdo, is_extended_id=False))
        bus.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
        seen, first = set(), None
        while len(seen) < len(node_ids):
            m = bus.recv(1.0)
            if m is None:
                raise RuntimeError("no TPDO1 within 1 s: is the emulator running?")
            if 0x181 <= m.arbitration_id <= 0x180 + max(node_ids):
                seen.add(m.arbitration_id)
                if m.arbitration_id == 0x181 and first is None:
                    first = time.perf_counter() - t0
        rtt.append(first)
    rate = n / (time.perf_counter() - t_start)
    bus.shutdown()
    return np.array(rtt), rate


def report(label, base, rtt, rate):
    b50 = np.percentile(base, 50)
    print(f"{label}: baseline echo p50 {b50 * 1e6:7.0f} us p99 {np.percentile(base, 99) * 1e6:7.0f} us")
    for q in (50, 99):
        v = np.percentile(rtt, q)
        print(f"{label}: command -> feedback p{q} {v * 1e6:7.0f} us  ({v / b50:5.1f} x baseline p50)")
    print(f"{label}: achievable cycle rate with 4 modules {rate:7.0f} Hz  "
          f"({rate * b50:5.2f} x the single-frame echo rate; nominal 500 Hz)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=2000)
    n = ap.parse_args().cycles
    ready, stop = threading.Event(), threading.Event()
    th = threading.Thread(target=emulate, args=("virtual", "bench", ready, stop), daemon=True)
    th.start()
    ready.wait()
    base = baseline("virtual", "bench-echo", n)
    rtt, rate = cycles("virtual", "bench", n)
    stop.set()
    th.join()
    report("virtual", base, rtt, rate)
    if os.path.exists("/sys/class/net/vcan0"):
        ready, stop = mp.Event(), mp.Event()
        p = mp.Process(target=emulate, args=("socketcan", "vcan0", ready, stop))
        p.start()
        ready.wait()
        base = baseline("socketcan", "vcan0", n)
        rtt, rate = cycles("socketcan", "vcan0", n)
        stop.set()
        p.join()
        report(f"vcan0 ({os.uname().release})", base, rtt, rate)
    else:
        print("vcan0: not on this kernel; run scripts/bench-can for the vcan figures (UML guest)")


if __name__ == "__main__":
    main()
