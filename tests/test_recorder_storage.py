"""The recorder's storage failing mid-walk: the disk full (a size-limited tmpfs under the bag).
The recorder reports ERROR, the walk goes on, what was lost is counted, and the bag up to the
failure is readable after `exo-bag recover`; a row in docs/faults.md."""
import os
import shutil
import signal
import subprocess
import time

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from exo_common import contract
from rig import BIN, walking_graph, wait

SMALL_FS = "2m"   # the tmpfs under the bag: full within seconds of the walk (the recorder writes ~1.4 MB/s)


def mounted_small_fs(path):
    if os.geteuid() != 0:
        pytest.fail("this test mounts a size-limited tmpfs: run the suite as root (as the vcan HIL tests need)")
    path.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SMALL_FS}", "tmpfs", str(path)], check=True)


def test_disk_full_mid_walk(tmp_path, fault_record):
    small = tmp_path / "small"
    mounted_small_fs(small)
    try:
        with walking_graph(tmp_path / "logs", 120 + os.getpid() % 20, record_to=small / "bag") as (graph, p):
            rec = contract.RECORDER_STATUS
            t0 = time.time()
            wait(lambda: p.diag[rec].level == b"\x02", 60, "the recorder's ERROR")
            t_error = time.time() - t0
            message = p.diag[rec].message
            assert "No space left on device" in message, message
            time.sleep(3.0)
            assert p.controller() == "WALKING", p.diag[contract.CONTROLLER_STATUS].message   # the walk goes on
            proc = graph.procs["recorder"][0]
            proc.send_signal(signal.SIGINT)
            assert proc.wait(30) == 1   # messages lost: its exit status says so
        log = (tmp_path / "logs" / "recorder.log").read_text()
        assert "ERROR: messages lost" in log and "exo-bag recover" in log, log[-2000:]
        copy = tmp_path / "bag"
        shutil.copytree(small / "bag", copy)   # recovered where there is room
    finally:
        subprocess.run(["umount", "-l", str(small)], check=False)
    r = subprocess.run([str(BIN / "exo-bag"), "recover", str(copy)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    readable = 0
    for f in sorted(copy.glob("bag_*.mcap")):
        with open(f, "rb") as fh:
            readable += sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    lost_lines = [ln for ln in log.splitlines() if " received " in ln and " written " in ln]
    received = sum(int(ln.split("received")[1].split()[0]) for ln in lost_lines)
    written = sum(int(ln.split("written")[1].split()[0]) for ln in lost_lines)
    assert 0 < written <= readable < received, (written, readable, received)
    fault_record("recorder", "disk full mid-walk (2 MB tmpfs under the bag)", "bag on a size-limited tmpfs",
                 "recorder ERROR 'No space left on device', walk goes on, recorder exit 1 with the loss; "
                 "exo-bag recover reads the bag up to the failure",
                 error_after_s=f"{t_error:.1f}", received=received, on_disk=written, recovered=readable)


def test_bag_folder_removed_mid_walk(tmp_path, fault_record):
    bag = tmp_path / "bag"
    with walking_graph(tmp_path / "logs", 120 + os.getpid() % 20, record_to=bag) as (graph, p):
        rec = contract.RECORDER_STATUS
        time.sleep(1.0)
        shutil.rmtree(bag)
        t0 = time.time()
        wait(lambda: p.diag[rec].level == b"\x02", 10, "the recorder's ERROR")
        t_error = time.time() - t0
        assert "was removed while recording" in p.diag[rec].message, p.diag[rec].message
        time.sleep(2.0)
        assert p.controller() == "WALKING", p.diag[contract.CONTROLLER_STATUS].message
        proc = graph.procs["recorder"][0]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 1
    log = (tmp_path / "logs" / "recorder.log").read_text()
    assert "ERROR: messages lost" in log and "written       0" in log, log[-2000:]
    fault_record("recorder", "bag folder removed mid-walk", "rm -r BAG while recording",
                 "recorder ERROR naming the folder within a diagnostics period, walk goes on, recorder exit 1 "
                 "with every message counted lost", error_after_s=f"{t_error:.1f}")
