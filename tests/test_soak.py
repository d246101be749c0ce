"""Soak: the full graph (model, control process with the emulated modules, recorder) walking at
the test rate for --soak-minutes (2 in the normal test command; the long soak:
``.venv/bin/python -m pytest tests/test_soak.py --soak-minutes 60 -s``), counting skipped cycles,
memory growth of every process and faults from /diagnostics, and from the driver's CAN log
(tests/can_wire.py, independent of the driver): SYNC periodicity and the modules' TPDO1 answers
lost. Printed as a table; a row in docs/faults.md."""
import os
import time
from pathlib import Path

import can_wire
from exo_common import contract
from rig import MOTORS, RATE_HZ, walking_graph

SETTLE_S = 5.0
DEFAULT_MINUTES = 2.0   # in ./scripts/test; --soak-minutes for the long one
# bounds (this 2-core VM stalls whole processes for up to ~0.3 s now and then, measured)
MAX_GROWTH_MB = 20.0        # resident memory growth of a process over the soak, after settling
MAX_GROWTH_MB_PER_MIN = 2.0  # ... and its rate, for the long soak (from LONG_SOAK_MIN on; over the
LONG_SOAK_MIN = 10.0         # short one the recorder's warm-up dominates: 4.1 MB in 2 min once, 9.7 in 60)
MAX_MISSED_CYCLES = 0.05     # bus cycles skipped (a stall: late cycles are skipped, never made up) per cycle
# on the CAN log: no SYNC period under 80 % of nominal ever (CiA 301 sync monitoring; issue 12),
# and the share of periods over 150 % (a stall of the VM) bounded; every SYNC answered by every module
MAX_OVER_150 = 0.01


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for {pid}")


def snapshot(graph, p) -> dict:
    ctl = {k: int(p.value(contract.CONTROLLER_STATUS, k)) for k in ("cycles",)}   # updates, in the bus cycle
    model = {k: int(p.value(contract.MODEL_STATUS, k)) for k in ("cycles", "missed")}
    bus = {k: int(p.value(contract.driver_bus_status("exo"), k)) for k in ("syncs", "missed", "overruns")}
    tpdo1 = {m: int(p.value(contract.driver_status(m), "tpdo1_frames")) for m in MOTORS}
    rss = {n: rss_mb(proc.pid) for n, (proc, _) in graph.procs.items()}
    return {"t": time.monotonic(), "wall": time.time(), "controller": ctl, "model": model, "bus": bus, "tpdo1": tpdo1, "rss": rss,
            "faults": len(p.transitions), "state": p.controller()}


def test_soak(tmp_path, request, fault_record):
    minutes = request.config.getoption("--soak-minutes") or DEFAULT_MINUTES
    can_log = tmp_path / "can.log"
    with walking_graph(tmp_path / "logs", 10 + os.getpid() % 20, record_to=tmp_path / "bag",
                       can_log=can_log) as (graph, p):
        time.sleep(SETTLE_S)
        a = snapshot(graph, p)
        states = set()
        end = time.monotonic() + minutes * 60
        while time.monotonic() < end:
            time.sleep(5.0)
            states.add(p.controller())
            for name, (proc, _) in graph.procs.items():
                assert proc.poll() is None, f"{name} died during the soak (exit {proc.returncode})"
        b = snapshot(graph, p)
        p.stop_recording()   # the probe's own buffers are not part of the graph
    span_min = (b["t"] - a["t"]) / 60
    syncs = b["bus"]["syncs"] - a["bus"]["syncs"]
    cycles = b["controller"]["cycles"] - a["controller"]["cycles"]
    missed = {k: b[k]["missed"] - a[k]["missed"] for k in ("model", "bus")}
    late = b["bus"]["overruns"] - a["bus"]["overruns"]
    growth = {n: b["rss"][n] - a["rss"][n] for n in a["rss"]}
    wire = wire_figures(can_log, (a["wall"], b["wall"]))
    print(f"\nsoak {span_min:.1f} min at {RATE_HZ:.0f} Hz: {syncs} SYNCs ({syncs / (span_min * 60):.0f}/s), "
          f"{cycles} control cycles")
    print(f"  cycles skipped: {missed}; bus cycle overruns (write after the next deadline): {late}")
    print(f"  on the CAN log ({wire['log_MB']:.0f} MB): SYNC period p50/p99/max {wire['p50_ms']:.2f}/"
          f"{wire['p99_ms']:.2f}/{wire['max_ms']:.1f} ms, under 80 % {wire['under_80']}, over 150 % "
          f"{wire['over_150']} ({wire['over_150_frac']:.3%}); cycles {wire['cycles']}, in order "
          f"{wire['fraction']:.2%}, without every module's TPDO1 {wire['missing_tpdo1']}")
    print("  memory (RSS MB, start -> end): " + ", ".join(f"{n} {a['rss'][n]:.0f} -> {b['rss'][n]:.0f}"
                                                           for n in a["rss"]))
    print(f"  controller states seen: {sorted(states)}; fault transitions: {b['faults'] - a['faults']}")
    assert states == {"WALKING"}, states
    assert b["faults"] == a["faults"], p.transitions[a["faults"]:]
    assert wire["under_80"] == 0 and wire["over_150_frac"] <= MAX_OVER_150, wire
    assert wire["missing_tpdo1"] == 0, wire
    assert all(v <= MAX_MISSED_CYCLES * cycles for v in missed.values()), missed
    for n, g in growth.items():
        assert g < MAX_GROWTH_MB, (n, f"{g:.1f} MB in {span_min:.1f} min")
        if span_min >= LONG_SOAK_MIN:
            assert g / span_min < MAX_GROWTH_MB_PER_MIN, (n, f"{g:.1f} MB in {span_min:.1f} min")
    fault_record("soak", f"{span_min:.0f} min walking at {RATE_HZ:.0f} Hz, full graph with recorder",
                 f"--soak-minutes {minutes:g}", "WALKING throughout, no fault, every SYNC answered "
                 f"by every module, no SYNC period under 80 %, over 150 % <= {MAX_OVER_150:.0%}, memory growth "
                 f"< {MAX_GROWTH_MB:g} MB per process", syncs=syncs, tpdo1_lost=wire["missing_tpdo1"],
                 sync_p99_ms=f"{wire['p99_ms']:.2f}", sync_max_ms=f"{wire['max_ms']:.1f}",
                 over_150=f"{wire['over_150_frac']:.3%}", cycles_skipped="/".join(str(v) for v in missed.values()),
                 late_cycles=late, max_growth_MB=f"{max(growth.values()):.1f}")


def wire_figures(log, span) -> dict:
    """SYNC periods and the cycles' TPDO1 answers over ``span`` (s since the epoch) of the driver's
    CAN log; only SYNC, TPDO1 and RPDO1 are held (an hour's log is ~8 M frames)."""
    frames = can_wire.read_log(log, keep=lambda f: not (f.error or f.extended)
                               and can_wire.classify(f.can_id)[0] in ("SYNC", "TPDO1", "RPDO1"))
    nodes = can_wire.channel_nodes(frames, can_wire.load_config())
    (chan, sync), = can_wire.sync_periods(frames, 1.0 / RATE_HZ, span).items()
    order = can_wire.cycle_order(frames, nodes, span)[chan]
    return {**sync, **order, "log_MB": log.stat().st_size / 1e6}

