"""Soak: the full graph (model, controller, driver with the emulated modules, recorder) walking at
the test rate for --soak-minutes (2 in the normal test command; the long soak:
``.venv/bin/python -m pytest tests/test_soak.py --soak-minutes 30 -s``), counting lost and late cycles, CAN frames lost,
memory growth of every process and faults. Printed as a table; a row in docs/faults.md."""
import os
import time
from pathlib import Path

from exo_common import contract
from rig import MOTORS, RATE_HZ, walking_graph

SETTLE_S = 5.0
# bounds (this 2-core VM stalls whole processes for up to ~0.3 s now and then, measured)
MAX_GROWTH_MB = 20.0        # resident memory growth of a process over the soak, after settling
MAX_GROWTH_MB_PER_MIN = 2.0  # ... and its rate, for the long soak
MAX_LOST_FRAMES = 0.001      # TPDO1 frames missing per SYNC sent
MAX_MISSED_CYCLES = 0.05     # control cycles skipped (catch-up after a stall) per cycle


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
    return {"t": time.monotonic(), "controller": ctl, "model": model, "bus": bus, "tpdo1": tpdo1, "rss": rss,
            "faults": len(p.transitions), "state": p.controller()}


def test_soak(tmp_path, request, fault_record):
    minutes = request.config.getoption("--soak-minutes")
    with walking_graph(tmp_path / "logs", 10 + os.getpid() % 20, record_to=tmp_path / "bag") as (graph, p):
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
    lost = {m: syncs - (b["tpdo1"][m] - a["tpdo1"][m]) for m in MOTORS}
    cycles = b["controller"]["cycles"] - a["controller"]["cycles"]
    missed = {k: b[k]["missed"] - a[k]["missed"] for k in ("model", "bus")}
    late = b["bus"]["overruns"] - a["bus"]["overruns"]
    growth = {n: b["rss"][n] - a["rss"][n] for n in a["rss"]}
    print(f"\nsoak {span_min:.1f} min at {RATE_HZ:.0f} Hz: {syncs} SYNCs ({syncs / (span_min * 60):.0f}/s), "
          f"{cycles} control cycles")
    print(f"  cycles skipped: {missed}; bus cycle overruns (write after the next deadline): {late}")
    print(f"  TPDO1 frames lost per module: {lost}")
    print("  memory (RSS MB, start -> end): " + ", ".join(f"{n} {a['rss'][n]:.0f} -> {b['rss'][n]:.0f}"
                                                           for n in a["rss"]))
    print(f"  controller states seen: {sorted(states)}; fault transitions: {b['faults'] - a['faults']}")
    assert states == {"WALKING"}, states
    assert b["faults"] == a["faults"], p.transitions[a["faults"]:]
    assert all(v <= MAX_LOST_FRAMES * syncs for v in lost.values()), lost
    assert all(v <= MAX_MISSED_CYCLES * cycles for v in missed.values()), missed
    for n, g in growth.items():
        assert g < MAX_GROWTH_MB and g / span_min < MAX_GROWTH_MB_PER_MIN, (n, f"{g:.1f} MB in {span_min:.1f} min")
    fault_record("soak", f"{span_min:.0f} min walking at {RATE_HZ:.0f} Hz, full graph with recorder",
                 f"--soak-minutes {minutes:g}", "WALKING throughout, no fault, no frame lost beyond "
                 f"{MAX_LOST_FRAMES:.1%}, memory growth < {MAX_GROWTH_MB:g} MB per process",
                 syncs=syncs, frames_lost=max(lost.values()), cycles_skipped="/".join(str(v) for v in missed.values()),
                 late_cycles=late, max_growth_MB=f"{max(growth.values()):.1f}")

