"""Fuzzed CAN frames into the cycling driver and the emulated modules (Hypothesis, bounded):
random standard and extended ids with 0-8 bytes, the suite's own COB-IDs (SYNC, EMCY, the PDOs,
SDO, heartbeat, NMT) with random payloads, remote (RTR) and error frames, sent by a third node on
the virtual bus while the driver cycles. Properties, for every batch: no receive path raised (the
networks' callback errors, the cycle's errors), the cycle keeps sending SYNC, every frame of a
known COB-ID and the wrong length is counted malformed, every extended or RTR frame is counted
foreign by both sides and reaches neither's CANopen stack (an extended 0x00000201 drove module 1
as its RPDO1 before). ``EXO_FUZZ_EXAMPLES`` sets the number of batches (default 60; the long run:
``EXO_FUZZ_EXAMPLES=2000 ./scripts/test -k fuzz``)."""
import os
import time

import can
from hypothesis import HealthCheck, given, settings

from exo_common.polling import poll_until
from exo_module_sim.frame_fuzz import foreign, frames, message

EXAMPLES = int(os.environ.get("EXO_FUZZ_EXAMPLES", "60"))
SETTLE_S = 2.0   # s a batch may take to be through on a loaded machine (CI: 1 SYNC in 50 ms once)


def test_fuzzed_frames_are_counted_and_never_break_a_receive_path(rig):
    drv, emu = rig
    drv.init()
    drv.enable()
    net = drv.buses[0].network
    injector = can.Bus(interface="virtual", channel=drv.cfg.channels[0])
    sent = {"batches": 0, "frames": 0}

    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(frames)
    def batch(fs):
        before = (net.malformed_frames, net.foreign_frames, emu.network.foreign_frames, drv.syncs,
                  net.callback_errors, emu.network.callback_errors, drv.cycle_errors, drv.update_errors)
        for kind, ident, data in fs:
            injector.send(message(kind, ident, data))
        # a fixed-length service of another length, or a PDO shorter than its map (a longer one is
        # cut to its mapped bytes, CiA 301, and counted as padded)
        want_malformed = sum(1 for kind, ident, data in fs if kind in ("std", "suite") and (
            (ident in net.expected_length and len(data) != net.expected_length[ident])
            or (ident in net.pdo_length and len(data) < net.pdo_length[ident])))
        want_foreign = foreign(fs)
        time.sleep(0.05)   # ~25 SYNC periods at the file's 500 Hz
        # and on a loaded machine (this test process is no real-time process) until every frame is
        # through and 3 SYNCs went out, within SETTLE_S; the counts are then compared exactly
        poll_until(lambda: drv.syncs - before[3] >= 3 and net.malformed_frames - before[0] >= want_malformed
                   and net.foreign_frames - before[1] >= want_foreign
                   and emu.network.foreign_frames - before[2] >= want_foreign, SETTLE_S, step_s=0.01)
        assert (net.callback_errors, emu.network.callback_errors) == before[4:6], "a receive path raised"
        assert (drv.cycle_errors, drv.update_errors) == before[6:8], "the cycle raised"
        assert net.malformed_frames - before[0] == want_malformed
        assert net.foreign_frames - before[1] == want_foreign
        assert emu.network.foreign_frames - before[2] == want_foreign
        assert drv.syncs - before[3] >= 3, f"the cycle stopped sending SYNC (not 3 in {SETTLE_S} s)"
        sent["batches"] += 1
        sent["frames"] += len(fs)

    try:
        batch()
    finally:
        injector.shutdown()
    print(f"fuzz: {sent['batches']} batches, {sent['frames']} frames into the driver and the modules")
    assert drv._thread is not None and drv._thread.is_alive()
