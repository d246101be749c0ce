"""tests/fastdds_shm.py: the shared-memory files of dead Fast DDS processes go, a live one's stay."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import fastdds_shm

HOLD = r"""
import fcntl, sys, time
f = open(sys.argv[1], "ab")
fcntl.flock(f, fcntl.LOCK_SH)   # as a live participant holds its lock file
print("held", flush=True)
time.sleep(60)
"""


def test_only_files_whose_lock_nobody_holds_are_removed(tmp_path):
    live, dead = "fastrtps_0123456789abcdef", "fastrtps_fedcba9876543210"
    for name in (live, live + "_el", dead, dead + "_el", "fastrtps_port7411", "fastrtps_port7411_el",
                 "sem.fastrtps_port7411_mutex", "fastrtps_port7413", "fastrtps_port7413_el",
                 "sem.fastrtps_port7413_mutex", "other_file"):
        (tmp_path / name).write_bytes(b"x")
    holders = [subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / f)], stdout=subprocess.PIPE, text=True)
               for f in (live + "_el", "fastrtps_port7413_el")]
    try:
        for h in holders:
            assert h.stdout.readline().strip() == "held"
        removed = fastdds_shm.clean(tmp_path)
    finally:
        for h in holders:
            h.kill()
            h.wait()
    assert removed == {"segments": 1, "ports": 1, "in_use": 2}
    assert sorted(os.listdir(tmp_path)) == sorted([live, live + "_el", "fastrtps_port7413", "fastrtps_port7413_el",
                                                   "sem.fastrtps_port7413_mutex", "other_file"])


DOMAIN = 160 + os.getpid() % 10   # the graph tests use 10..110, the relay 170..199 (DDS: <= 232)
ENV = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
NODE = r"""
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("shm_probe")
pub = node.create_publisher(String, "shm_probe", 10)
sub = node.create_subscription(String, "shm_probe", lambda m: None, 10)
print("up", flush=True)
rclpy.spin(node)
"""


def _shm_files() -> set:
    return {f for f in os.listdir(fastdds_shm.SHM_DIR) if f.startswith(("fastrtps_", "sem.fastrtps_"))}


def test_a_live_participants_files_stay_and_a_killed_ones_go():
    """Against Fast DDS itself (rmw_fastrtps_cpp): the names and locks the cleaner relies on."""
    before = _shm_files()
    p = subprocess.Popen([sys.executable, "-c", NODE], stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert p.stdout.readline().strip() == "up"
        deadline = time.monotonic() + 10.0
        while not (_shm_files() - before) and time.monotonic() < deadline:
            time.sleep(0.1)
        mine = _shm_files() - before
        assert mine, "the participant made no shared-memory files (Fast DDS's SHM transport off?)"
        fastdds_shm.clean()
        assert mine <= _shm_files(), f"a live participant's files were removed: {sorted(mine - _shm_files())}"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    left = mine & _shm_files()
    assert left, "nothing left behind by a SIGKILLed participant: nothing to test the removal with"
    fastdds_shm.clean()
    assert not (left & _shm_files()), f"left by the killed participant: {sorted(left & _shm_files())}"


def test_the_command_line_prints_what_it_removed(tmp_path):
    (tmp_path / "fastrtps_port7000").write_bytes(b"")
    (tmp_path / "fastrtps_port7000_el").write_bytes(b"")
    out = subprocess.run([sys.executable, str(Path(fastdds_shm.__file__)), str(tmp_path)], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ("Fast DDS shared memory: removed 0 segment(s) and 1 port(s) of dead processes, "
                                  "0 in use")
    assert os.listdir(tmp_path) == []
