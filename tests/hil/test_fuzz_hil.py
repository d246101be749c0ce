"""Fuzzed CAN frames on a real vcan0 (Hypothesis, bounded; the frames of exo_module_sim.frame_fuzz,
as the virtual-bus fuzzer sends them) from a third socket into the CAN driver node and the module
emulator, each its own process, while the driver cycles and commands the modules.

Properties, for every batch: neither process dies or raises in a receive path (callback_errors
on their /diagnostics), every extended and RTR frame is counted foreign by both (and goes no
further), the driver keeps sending SYNC; over the whole run the kernel's timestamps of SYNC show no
period under 80 % of nominal (but for SYNCs queued behind an injected batch). Frames with the suite's COB-IDs may fault modules (an EMCY, an NMT
stop): after the run one disable, init and enable bring every module back. ``EXO_FUZZ_EXAMPLES`` / 6 batches
(default 10)."""
import os
import threading
import time

import can
from hypothesis import HealthCheck, given, settings

from exo_common import contract
from exo_module_sim.frame_fuzz import foreign, frames, message
from graph import ALL, BUS, RATE_HZ, boot, drv_state, holding

BATCHES = max(5, int(os.environ.get("EXO_FUZZ_EXAMPLES", "60")) // 6)
EMU_BUS = contract.EMULATOR_BUS_STATUS


def count(g, status: str, key: str) -> int:
    return int(g.diag_value(status, key) or 0)


def test_fuzzed_frames_over_vcan(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    syncs, stop = [], threading.Event()

    def watch():   # the kernel's receive times of SYNC, on a socket of its own
        with can.Bus(interface="socketcan", channel="vcan0",
                     can_filters=[{"can_id": 0x080, "can_mask": 0x7FF, "extended": False}]) as rx:
            while not stop.is_set():
                m = rx.recv(0.1)
                if m is not None and m.arbitration_id == 0x080 and not m.is_extended_id:
                    syncs.append(m.timestamp)
    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    sent = {"batches": 0, "frames": 0, "foreign": 0}
    bursts = []   # (first, last) send time of each injected batch, s since the epoch
    try:
        with can.Bus(interface="socketcan", channel="vcan0") as injector, holding(g, {"left_hip_motor": 5.0}):
            assert g.wait(lambda: g.diag.get(EMU_BUS) is not None, 10), "no emulator bus status"

            @settings(max_examples=BATCHES, deadline=None, database=None,
                      suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
            @given(frames)
            def batch(fs):
                before = {(s, k): count(g, s, k) for s in (BUS, EMU_BUS) for k in ("foreign_frames", "callback_errors")}
                n_sync = count(g, BUS, "syncs") if g.diag_value(BUS, "syncs") else None
                t_burst = time.time()
                for kind, ident, data in fs:
                    injector.send(message(kind, ident, data))
                bursts.append((t_burst, time.time()))
                want = foreign(fs)
                assert g.wait(lambda: all(count(g, s, "foreign_frames") - before[(s, "foreign_frames")] >= want
                                          for s in (BUS, EMU_BUS)), 5.0), \
                    {s: count(g, s, "foreign_frames") - before[(s, "foreign_frames")] for s in (BUS, EMU_BUS)}
                for s in (BUS, EMU_BUS):
                    assert count(g, s, "foreign_frames") - before[(s, "foreign_frames")] == want, s
                    assert count(g, s, "callback_errors") == before[(s, "callback_errors")], f"{s}: a receive path raised"
                for name, (proc, _) in g.procs.items():
                    assert proc.poll() is None, f"{name} died (exit {proc.returncode})"
                assert n_sync is None or g.wait(lambda: count(g, BUS, "syncs") > n_sync, 3.0), "SYNC stopped"
                sent["batches"] += 1
                sent["frames"] += len(fs)
                sent["foreign"] += want

            batch()
    finally:
        stop.set()
        watcher.join(timeout=2)
    # a SYNC sent while a batch was being injected queues behind it in vcan0's FIFO (on a real bus
    # SYNC's id 0x080 wins arbitration), so its wire time says nothing of the driver's schedule:
    # periods that end within a batch (or one period after it) are left out, the rest judged
    behind = [any(t0 <= b <= t1 + 1.0 / RATE_HZ for t0, t1 in bursts) for b in syncs[1:]]
    all_periods = [b - a for a, b in zip(syncs, syncs[1:])]
    periods = [p for p, q in zip(all_periods, behind) if not q]
    assert len(periods) > 0.5 * len(all_periods), (len(periods), len(all_periods))
    assert min(periods) >= 0.8 / RATE_HZ, (min(periods), RATE_HZ)
    states = {m: drv_state(g, m) for m in ALL}
    for service in ("disable", "init", "enable"):   # after a bus full of strangers' NMT, EMCY and SDO
        r = g.call(service)
        assert r.success, r.message
    assert g.wait(lambda: all(drv_state(g, m) == "OPERATION ENABLED" for m in ALL), 10.0), \
        {m: drv_state(g, m) for m in ALL}
    print(f"fuzz over vcan0: {sent['batches']} batches, {sent['frames']} frames ({sent['foreign']} foreign); "
          f"modules after them: {states}; SYNC periods min {min(periods) * 1e3:.2f} ms over {len(periods)} "
          f"(of {len(all_periods)}; min {min(all_periods) * 1e3:.2f} ms with those behind a batch)")
    fault_record("CAN traffic", "fuzzed frames (random ids, the suite's COB-IDs with random payloads, extended, RTR, "
                 "error frames)", f"{sent['batches']} batches, {sent['frames']} frames from another socket",
                 "no receive path raised in the driver or the modules, every extended/RTR frame counted foreign "
                 "by both, SYNC periodic (none under 80 % but behind an injected batch in vcan0's FIFO); init + enable brings every module back",
                 foreign=sent["foreign"], sync_min_ms=f"{min(periods) * 1e3:.2f}",
                 modules_after="/".join(sorted(set(states.values()))))
