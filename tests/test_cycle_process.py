"""The control process's cycle process (exo_common.object_host) killed: the control process must
end with one line that says what happened and what to do, and leave no process of the cycle behind
(the relay ends with its owner). The motors: the emulated modules here die with the cycle process;
on a bus the modules' own watchdogs stop them (tests/hil/test_faults_hil.py, the driver killed)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from exo_common.polling import poll_until

BIN = Path(sys.executable).parent
DOMAIN = 230 + os.getpid() % 3    # the graph tests use 10..100, the relay's 170..199, lifecycle 200..229
ENV = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
       "PYTHONUNBUFFERED": "1"}
CONTROL = [str(BIN / "control_process"), "--ros-args", "-p", "interface:=virtual", "-p", "channels:=[cycle_test]",
           "-p", "emulate_modules:=true", "-p", "autostart:=true", "-p", "realtime.priority:=0",
           "-p", "realtime.process_priority:=0", "-p", "realtime.mlockall:=false"]


def _children(pid: int) -> dict[int, str]:
    """pid -> command line of the processes whose parent is ``pid``."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out[int(d)] = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError, ValueError):
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_killed_cycle_process_ends_the_control_process_with_one_line(tmp_path, fault_record):
    log_path = tmp_path / "control_process.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(CONTROL, env=ENV, stdout=log, stderr=subprocess.STDOUT)
    try:
        assert poll_until(lambda: "modules initialised and enabled" in log_path.read_text(), 60, step_s=0.1), \
            log_path.read_text()[-2000:]
        hosts = [p for p, cmd in _children(proc.pid).items() if "exo_common.object_host" in cmd]
        assert len(hosts) == 1, _children(proc.pid)
        relays = [p for p, cmd in _children(hosts[0]).items() if "exo_common.monitor_relay" in cmd]
        assert len(relays) == 1, _children(hosts[0])
        mark = len(log_path.read_text())
        t0 = time.monotonic()
        os.kill(hosts[0], signal.SIGKILL)
        proc.wait(timeout=15)
        ended_s = time.monotonic() - t0
        after = log_path.read_text()[mark:]
        assert proc.returncode not in (0, None), after
        assert "Traceback" not in after, after
        last = after.strip().splitlines()[-1]
        assert "cycle process" in last and "Start the control process again" in last, after
        assert poll_until(lambda: not _alive(relays[0]), 5), "the monitoring relay outlived its cycle process"
        fault_record("stale stream", "the control process's cycle process killed (SIGKILL)", "kill -KILL (its child)",
                     "control process ends with one line (exit non-zero, no traceback), the relay with it",
                     control_process_ended_s=f"{ended_s:.2f}", exit=proc.returncode)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
