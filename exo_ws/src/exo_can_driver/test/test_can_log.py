"""The driver's CAN log: every frame of both directions, in a file python-can (and can-utils'
canplayer, for .log) reads back, with epoch timestamps in time order (monotonic in file order)."""
import logging
import random
import signal
import struct
import subprocess
import sys
import threading
import time

import can
import pytest

from exo_can_driver.can_log import CanLog
from exo_common.polling import poll_until


def run_and_read(rig, tmp_path, suffix):
    drv, emu = rig
    t0 = time.time()
    drv.init()
    drv.enable()
    drv.set_command("left_hip_motor", torque=5.0)
    time.sleep(0.5)
    # stops the log too (the fixture's second close is a no-op for it); at once, without the orderly
    # stop (whose NMT pre-operational leaves SYNCs unanswered: the pairing below counts from the end)
    drv.close(orderly=False)
    return drv, t0, time.time(), list(can.LogReader(tmp_path / f"bus{suffix}"))


@pytest.mark.parametrize("suffix", [pytest.param(s, marks=pytest.mark.can_log(s)) for s in (".log", ".asc")])
def test_can_log_holds_both_directions(rig, tmp_path, suffix):
    drv, t0, t1, frames = run_and_read(rig, tmp_path, suffix)
    cfg = drv.cfg
    assert len(frames) == drv.can_log.frames > 0
    by_id = {}
    for f in frames:
        by_id.setdefault(f.arbitration_id, []).append(f)
    node1 = cfg.module("left_hip_motor").node_id
    # host -> modules: NMT, SYNC, RPDO1 and the host heartbeat; modules -> host: boot-up/heartbeat, TPDO1
    for cob in (0x000, 0x080, 0x200 + node1, 0x700 + cfg.host_node_id, 0x180 + node1, 0x700 + node1):
        assert cob in by_id, f"no frame 0x{cob:03X} in the log"
    assert len(by_id[0x080]) == drv.syncs, "a SYNC sent but not logged (or logged twice)"
    # every SYNC answered, but for the answers still in flight when the log closed (more on a busy machine)
    missing = drv.syncs - len(by_id[0x180 + node1])
    assert 0 <= missing <= max(3, 0.05 * drv.syncs), f"{missing} TPDO1 answers to {drv.syncs} SYNCs missing"
    stamps = [f.timestamp for f in frames]
    assert all(a <= b for a, b in zip(stamps, stamps[1:])), "the log is not in time order"
    if suffix == ".log":    # candump format keeps the absolute time: it lines up with the bag's
        assert t0 <= by_id[0x000][0].timestamp and stamps[-1] <= t1   # the first NMT command: after t0
        assert {f.channel for f in frames} == set(cfg.channels)
    # every TPDO1 after the SYNC it answers (the SYNC stamped when handed to the bus, the answer
    # when the module put it on the bus)
    syncs = [f.timestamp for f in by_id[0x080]]
    answers = [f.timestamp for f in by_id[0x180 + node1]]
    assert all(s <= a for s, a in zip(syncs[-len(answers):], answers))


@pytest.mark.parametrize("suffix", (".log", ".asc"))
def test_can_log_is_in_time_order_under_concurrent_handover(tmp_path, suffix):
    """Two receive threads hand over frames stamped up to 30 ms in the past (receive latency),
    one thread sends; the file has every frame, in timestamp order, as can.LogReader reads it."""
    log = CanLog(tmp_path / f"c{suffix}")
    n = 3000

    def receive(base_id, seed):
        rng, stamp = random.Random(seed), 0.0
        for i in range(n):   # one bus's frames: received in order, each a random 0-30 ms before now
            stamp = max(stamp, time.time() - rng.uniform(0, 0.03))
            log.on_message_received(can.Message(timestamp=stamp, arbitration_id=base_id,
                                                data=struct.pack("<I", i), is_extended_id=False, channel="can0"))
            if i % 50 == 0:
                time.sleep(0.001)

    def send():
        for i in range(n):
            log.sent("can0", 0x080 + (i % 2), struct.pack("<I", i))
            if i % 50 == 0:
                time.sleep(0.001)

    threads = [threading.Thread(target=receive, args=(0x181, 1)), threading.Thread(target=receive, args=(0x182, 2)),
               threading.Thread(target=send)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    log.stop()
    frames = list(can.LogReader(log.path))
    assert len(frames) == log.frames == 3 * n
    stamps = [f.timestamp for f in frames]
    assert all(a <= b for a, b in zip(stamps, stamps[1:]))
    assert log.late_frames == 0
    for cob in (0x181, 0x182):   # each source complete, and its own order kept
        assert [struct.unpack("<I", f.data)[0] for f in frames if f.arbitration_id == cob] == list(range(n))
    assert sorted(struct.unpack("<I", f.data)[0] for f in frames if f.arbitration_id in (0x080, 0x081)) == list(range(n))


def test_can_log_frame_later_than_its_window_is_written_in_order_and_counted(tmp_path):
    log = CanLog(tmp_path / "late.log", reorder_s=0.0)
    now = time.time()
    log.sent("can0", 0x080, b"", timestamp=now)
    log.flush()                                # written: the window is 0 s
    log.on_message_received(can.Message(timestamp=now - 0.5, arbitration_id=0x181, data=b"\x01",
                                        is_extended_id=False, channel="can0"))
    log.stop()
    frames = list(can.LogReader(log.path))
    assert [f.arbitration_id for f in frames] == [0x080, 0x181]
    assert frames[1].timestamp == frames[0].timestamp
    assert log.late_frames == 1 and log.max_late_s == pytest.approx(0.5)
    with pytest.raises(ValueError, match="reorder_s"):
        CanLog(tmp_path / "x.log", reorder_s=-1.0)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"   # a zombie has ended
    except FileNotFoundError:
        return False


def test_can_log_keeps_every_frame_handed_over_when_its_owner_is_killed(tmp_path):
    """The writer process drains the ring when its owner dies (SIGKILL: no stop(), no flush)."""
    path, n = tmp_path / "killed.log", 5000
    owner = ("import os, signal, sys\n"
             "from exo_can_driver.can_log import CanLog\n"
             "log = CanLog(sys.argv[1])\n"
             f"for i in range({n}):\n"
             "    log.sent('can0', 0x181, i.to_bytes(4, 'little'))\n"
             "print(log._proc.pid, flush=True)\n"
             "os.kill(os.getpid(), signal.SIGKILL)\n")
    run = subprocess.run([sys.executable, "-c", owner, str(path)], capture_output=True, text=True, timeout=60)
    assert run.returncode == -signal.SIGKILL, run.stderr
    writer = int(run.stdout)
    assert poll_until(lambda: not _running(writer), 10.0), "the writer outlived its owner"
    frames = list(can.LogReader(path))
    assert [int.from_bytes(f.data, "little") for f in frames] == list(range(n))


def test_stop_after_the_writer_was_killed_says_so_in_one_line_and_returns(tmp_path, caplog):
    """The writer process killed (a person's kill, the OOM killer): the driver's close still runs to
    its end; stop() logs one error line naming the file and keeps the count of frames handed over."""
    log = CanLog(tmp_path / "orphan.log")
    for i in range(100):
        log.sent("can0", 0x181, i.to_bytes(4, "little"))
    log._proc.kill()
    log._proc.wait()
    with caplog.at_level(logging.ERROR, logger="exo_can_driver.can_log"):
        log.stop()   # no exception
    assert "did not answer" in log.failure and str(tmp_path / "orphan.log") in log.failure
    assert [r.getMessage() for r in caplog.records] == [log.failure]
    assert log.frames == 100 and log.dropped == 0
    log.stop()   # once stopped, again: nothing
