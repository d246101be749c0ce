"""benchmarks/control_cycle.py refuses to measure beside what would spoil its figures: a process
outside its own tree with a SCHED_FIFO thread (the earlier run's control process stuck at FIFO in
the kernel took both CPUs for 20 minutes, exo_common.leave_realtime) or a graph process of an
earlier run; its own children are its business."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import control_cycle  # noqa: E402


def test_a_fifo_process_outside_the_benchmark_is_found_and_its_own_child_is_not():
    refused = subprocess.run(["chrt", "-f", "1", "true"], capture_output=True, text=True)
    if refused.returncode:   # what the guard looks for cannot be made without the privilege
        pytest.fail(f"chrt -f refused ({refused.stderr.strip()}): run the tests as root, with CAP_SYS_NICE "
                    "or with an rtprio limit (ulimit -r)")
    own = subprocess.Popen(["chrt", "-f", "1", "sleep", "5"])
    # outside: its own session, its parent gone (reparented as the stuck control process was)
    out = subprocess.run(["sh", "-c", "setsid chrt -f 1 sleep 5 > /dev/null 2>&1 & echo $!"],
                         capture_output=True, text=True).stdout.strip()
    stray = int(out)
    try:
        time.sleep(0.3)
        found = control_cycle.stray_processes(os.getpid())
        assert any(line.startswith(f"pid {stray} sleep") and "SCHED_FIFO" in line for line in found), found
        assert not any(line.startswith(f"pid {own.pid} ") for line in found), found
    finally:
        own.kill()
        own.wait()
        os.kill(stray, 9)
    time.sleep(0.2)
    assert not any(line.startswith(f"pid {stray} ") for line in control_cycle.stray_processes(os.getpid()))
