"""The guest's soak: the main job (exo_bringup.demo) walking on vcan0 for --soak-minutes, with the
module emulator as its own process and the recorder, at the rate of test_walk_hil.py (in the UML
guest its graph profile's 50 Hz; natively the demo's). Only when --soak-minutes is given (its long
run: ``EXO_UML_TIMEOUT=1500 ./scripts/test-hil tests/hil/test_soak_hil.py --soak-minutes 10 -s``);
its record is kept in docs/long-soak.jsonl, a "soak (long)" row of docs/faults.md.

Judged as the native soak where the guest allows it: no fault, the recording complete, and on the
kernel's CAN log (tests/can_wire.py) no SYNC period under 80 % of nominal and every module's TPDO1
in every cycle -- in the guest in all but MAX_MISSING_TPDO1 of them: its one CPU is shared by six
processes, and the emulated modules (test equipment, a process of their own) now and then answer a
SYNC only after the next one or not at all (measured 2026-12-22: 10 of 15,336 cycles); the driver
takes such a cycle as stale feedback, counted, no fault within its feedback timeout. The SYNC
periods over 150 % and the tracking are measured and recorded."""
import os

import can_wire
from exo_bringup import demo
from exo_model.gait import cadence_at

from test_walk_hil import PROBE_NICE, PROFILE, RATE_HZ, UML

SPEED = 0.8
MAX_MISSING_TPDO1 = 0.001 if UML else 0.0   # of the cycles: see the module's docstring


def test_guest_soak(tmp_path, request, fault_record):
    minutes = request.config.getoption("--soak-minutes")
    strides = max(3, round(minutes * 60 / (120.0 / cadence_at(SPEED))))   # a stride is two steps
    if UML:
        os.nice(PROBE_NICE)
    try:
        s = demo.run(strides=strides, speed=SPEED, out=tmp_path, bus="vcan", rate_hz=RATE_HZ, profile=PROFILE)
    finally:
        for f in sorted((tmp_path / "logs").glob("*.log")):
            print(f"---- {f.name} (last 2000 chars)\n{f.read_text()[-2000:]}")
    print(demo.format_table(s))
    frames = can_wire.read_log(tmp_path / "can.log", keep=lambda f: not (f.error or f.extended)
                               and can_wire.classify(f.can_id)[0] in ("SYNC", "TPDO1", "RPDO1"))
    nodes = can_wire.channel_nodes(frames, can_wire.load_config())
    span = can_wire.operational_span(frames, nodes)
    (chan, sync), = can_wire.sync_periods(frames, 1.0 / RATE_HZ, span).items()
    order = can_wire.cycle_order(frames, nodes, span)[chan]
    span_min = (span[1] - span[0]) / 60
    print(f"guest soak {span_min:.1f} min at {RATE_HZ:g} Hz: SYNC p50/p99/max {sync['p50_ms']:.1f}/{sync['p99_ms']:.1f}/"
          f"{sync['max_ms']:.0f} ms, under 80 % {sync['under_80']}, over 150 % {sync['over_150_frac']:.2%}; "
          f"cycles {order['cycles']}, without every TPDO1 {order['missing_tpdo1']}; faults {s['faults']}")
    fault_record("soak", f"{span_min:.0f} min walking on vcan0 at {RATE_HZ:g} Hz "
                 + ("in the UML guest" if UML else "natively"), f"--soak-minutes {minutes:g}",
                 "no fault, recording complete, no SYNC period under 80 %, every SYNC answered by every module"
                 + (f" in all but {MAX_MISSING_TPDO1:.1%} of the cycles" if MAX_MISSING_TPDO1 else ""),
                 syncs=sync["n"] + 1, tpdo1_lost=order["missing_tpdo1"], sync_p99_ms=f"{sync['p99_ms']:.1f}",
                 sync_max_ms=f"{sync['max_ms']:.0f}", over_150=f"{sync['over_150_frac']:.2%}",
                 cycles_skipped=s["cycles_skipped"], tracking_rms_deg_max=f"{max(s['tracking_rms_deg'].values()):.1f}",
                 faults=len(s["faults"]))
    assert s["faults"] == [], s["faults"]
    assert s["recording"]["errors"] == [], s["recording"]["errors"]
    assert sync["under_80"] == 0, sync
    assert order["missing_tpdo1"] <= MAX_MISSING_TPDO1 * order["cycles"], order
