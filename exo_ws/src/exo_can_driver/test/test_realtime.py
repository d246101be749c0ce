"""The cycle process's real-time set-up (realtime.py) as the bus cycle meets it."""
import json
import subprocess
import sys
import threading
import time

import pytest

from exo_can_driver import realtime

# In a process of its own: mlockall would lock the whole test process's memory.
PROBE = r"""
import json, threading
import numpy as np
from exo_can_driver import realtime

def status_mb():   # mapped (VmSize) and locked (VmLck) memory, MB
    v = {l.split(":")[0]: int(l.split()[1]) / 1024.0 for l in open("/proc/self/status") if l.startswith(("VmSize", "VmLck"))}
    return v["VmSize"], v["VmLck"]

report = realtime.apply_to_process(realtime.Settings(mlockall=True))
grew = []

def cycle_thread():   # the cycle's first BLAS call, as the controller's trajectory sample makes it
    before = status_mb()
    np.dot(np.ones((4, 8)), np.ones((8, 4)), out=np.empty((4, 4)))
    grew.extend(b - a for a, b in zip(before, status_mb()))

t = threading.Thread(target=cycle_thread)
t.start()
t.join()
print(json.dumps({"mlockall": report["mlockall"], "mapped_mb": grew[0], "locked_mb": grew[1]}))
"""


def test_the_first_blas_call_after_mlockall_maps_nothing_new():
    """Under mlockall(MCL_FUTURE) OpenBLAS's work buffer, mapped at the process's first BLAS call,
    is faulted in and locked at that call: 45-86 ms without SYNC at the walk's first reference
    chunk before the set-up made that call itself."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    # the buffer is mapped whether or not mlockall was permitted (root here; refused elsewhere)
    assert r["mapped_mb"] < 4.0, f"the cycle thread's first np.dot mapped {r['mapped_mb']:.0f} MB (mlockall {r['mlockall']})"
    assert r["locked_mb"] < 4.0, f"the cycle thread's first np.dot locked {r['locked_mb']:.0f} MB more memory"


GC_PROBE = r"""
import gc, json, weakref
from exo_can_driver import realtime

class Node:
    pass

def cyclic():
    a, b = Node(), Node()
    a.peer, b.peer = b, a
    return a

s = realtime.Settings(gc="freeze")
old = cyclic()
gone = weakref.ref(old)
realtime.apply_to_thread(s)   # the first driver's cycle thread: ``old`` is alive, frozen with the rest
frozen = gc.get_freeze_count()
del old                       # the first driver released: garbage, but frozen
realtime.apply_to_thread(s)   # the next driver's cycle thread
print(json.dumps({"frozen": frozen, "collected": gone() is None}))
"""


def test_gc_freeze_at_each_cycle_start_lets_go_of_what_an_earlier_driver_left():
    """realtime.gc freeze: the start-up objects are frozen before the first SYNC, and a driver
    made again (a configure after a cleanup) does not keep the earlier one's garbage frozen."""
    out = subprocess.run([sys.executable, "-c", GC_PROBE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["frozen"] > 1000, "gc.freeze froze nothing at the cycle thread's start"
    assert r["collected"], "the earlier driver's garbage stayed in the frozen generation (a leak per configure)"


def _other_thread_stamps(sleep):
    """time.monotonic() stamps a busy second thread took while this thread ran ``sleep()``."""
    stamps, stop = [], threading.Event()

    def busy():
        while not stop.is_set():
            stamps.append(time.monotonic())
    t = threading.Thread(target=busy)
    t.start()
    time.sleep(0.02)
    try:
        sleep()
    finally:
        stop.set()
        t.join()
    return stamps


def test_sleep_until_holds_the_gil_for_its_last_part_only():
    """realtime.gil_hold: the cycle thread has the GIL back hold_s before its deadline, so another
    Python thread of the process runs during the sleep's first part and not in its last."""
    marks = {}

    def sleep():
        marks["deadline"] = d = time.monotonic() + 0.1
        realtime.sleep_until(d, hold_s=0.05)
        marks["woke"] = time.monotonic()
    stamps = _other_thread_stamps(sleep)
    d = marks["deadline"]
    assert d <= marks["woke"] < d + 0.01
    assert any(d - 0.1 < s < d - 0.055 for s in stamps), "the other thread did not run in the sleep's first part"
    # the GIL is asked for at d - 0.05 and taken from the busy thread within its switch interval
    # (CPython's 5 ms here): from d - 0.03 on (15 ms to spare for a loaded machine) it is this thread's
    held = [s for s in stamps if d - 0.03 < s < d - 0.002]
    assert not held, f"the other thread ran {len(held)} times while the GIL was to be held"

    def plain():   # hold 0: time.sleep, the GIL released throughout
        marks["deadline"] = d = time.monotonic() + 0.05
        realtime.sleep_until(d)
        marks["woke"] = time.monotonic()
    stamps = _other_thread_stamps(plain)
    d = marks["deadline"]
    assert marks["woke"] >= d and any(d - 0.02 < s < d - 0.002 for s in stamps)


QOS_PROBE = r"""
import json, os, sys
from exo_can_driver import realtime

def open_qos():   # this process's open files on the CPU latency QoS device
    fds = os.listdir("/proc/self/fd")
    return sum(os.path.realpath(f"/proc/self/fd/{fd}") == realtime.CPU_LATENCY_QOS for fd in fds)

off = realtime.apply_to_process(realtime.Settings())["cpu_latency"]
files_off = open_qos()
on = realtime.apply_to_process(realtime.Settings(cpu_latency_us=int(sys.argv[1])))["cpu_latency"]
again = realtime.hold_cpu_latency(int(sys.argv[1]))   # the driver node composed with the cycle
with open(realtime.CPU_LATENCY_QOS, "rb") as f:   # the request in force: the least of all held
    in_force = int.from_bytes(f.read(4), sys.byteorder, signed=True)
print(json.dumps({"off": off, "files_off": files_off, "on": on, "again": again, "files_on": open_qos(),
                  "in_force": in_force}))
"""


def test_cpu_latency_request_is_held_once_while_the_process_lives():
    """realtime.cpu_latency_us: the process holds one request on /dev/cpu_dma_latency (the kernel
    keeps it as long as the file is open, and ends it with the process); -1 holds none."""
    out = subprocess.run([sys.executable, "-c", QOS_PROBE, "3"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["off"] == "off" and r["files_off"] == 0
    assert not r["on"].startswith("refused"), (
        f"{r['on']}: the test (as the driver on the exo computer) needs write access to "
        f"{realtime.CPU_LATENCY_QOS} (root, or a udev rule giving its group write)")
    assert r["on"] == r["again"] == "held 3 us", r
    assert r["files_on"] == 1, f"{r['files_on']} requests held: one per call instead of one per process"
    assert r["in_force"] <= 3, f"the kernel's CPU latency bound is {r['in_force']} us with a request of 3 us held"


def test_cpu_latency_setting_bounds():
    assert realtime.Settings.from_parameters({}).cpu_latency_us == -1
    assert realtime.Settings.from_parameters({"cpu_latency_us": 0}).cpu_latency_us == 0
    with pytest.raises(ValueError, match="cpu_latency_us must be -1"):
        realtime.Settings.from_parameters({"cpu_latency_us": -2})
