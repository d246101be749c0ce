"""The driver's CAN log: every frame of both directions, in a file python-can (and can-utils'
canplayer, for .log) reads back, with epoch timestamps in the order the frames went by."""
import time

import can
import pytest


def run_and_read(rig, tmp_path, suffix):
    drv, emu = rig
    t0 = time.time()
    drv.init()
    drv.enable()
    drv.set_command("left_hip_motor", torque=5.0)
    time.sleep(0.5)
    drv.close()      # stops the log too (the fixture's second close is a no-op for it)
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
    if suffix == ".log":    # candump format keeps the absolute time: it lines up with the bag's
        stamps = [f.timestamp for f in frames]
        assert t0 <= by_id[0x000][0].timestamp and stamps[-1] <= t1   # the first NMT command: after t0
        # lines are in the order the frames were handled; a received frame carries its capture time,
        # so it can sort before a frame the host sent just before it was handled (ms, or a VM stall)
        assert max(a - b for a, b in zip(stamps, stamps[1:])) < 0.3
        assert {f.channel for f in frames} == set(cfg.channels)
