"""The graph as the exo computer runs it: the parameter files' own real-time watchdogs (the
realtime graph profile) walking on the composed control cycle. Its own module: the walk graph tests'
module-wide graph holds rclpy's default context while they run."""
import os
import time

import numpy as np

from exo_common import contract
from machine_stall import MachineStalls
from rig import JOINTS, TRACKING_RMS_DEG, tracking_rms_deg, walking_graph

WALK_S = 20.0
ATTEMPTS = 3
# A freeze of the whole machine this long (the stall monitor's, at SCHED_FIFO 99) is more than the
# profile's watchdogs are meant to ride through: the modules' RPDO watchdog is 0.05 s. The exo
# computer does not freeze; this VM does now and then (graph.yaml: 100-270 ms), and then faulting
# is the right reaction.
MACHINE_STALL_S = 0.05


def _walk(tmp_path, stalls: MachineStalls):
    """One walk; (None, tracking RMS deg, bus diagnostics) or (why it failed, stalls of the machine
    around the failure, the largest gap s of the references as this test's probe received them)."""
    with walking_graph(tmp_path / "logs", 60 + (os.getpid() + 7) % 30, profile="realtime") as (graph, p):
        faults0 = len(p.transitions)
        t0 = last_ok = time.time()
        while time.time() - t0 < WALK_S:
            time.sleep(1.0)
            state, new = p.controller(), p.transitions[faults0:]
            if state != "WALKING" or new:
                now = time.time()
                # the diagnostics that said WALKING last are up to a period (0.5 s) old
                window = (last_ok - 1.0, now)
                ref_t = [t for t, _ in p.raw["ref"] if window[0] <= t <= now]
                gap = float(max(np.diff(ref_t))) if len(ref_t) > 1 else now - window[0]
                why = f"controller {p.diag[contract.CONTROLLER_STATUS].message}; new errors {new}"
                return why, stalls.stalls(*window), gap
            last_ok = time.time()
        rms = tracking_rms_deg(p, t0)
        bus = p.diag[contract.driver_bus_status("exo")]
        return None, rms, {kv.key: kv.value for kv in bus.values}


def test_the_realtime_profile_walks(tmp_path):
    """The graph as the exo computer runs it: the parameter files as they are (the realtime graph
    profile: 500 Hz, feedback 0.1 s, module RPDO watchdog 0.05 s, reference horizon 0.4 s, ...), on
    the composed control cycle, walking 20 s after the ramp-in without a fault and within the
    walk's tracking bound. (The other graph tests run the simulation profile's stall-tolerant
    watchdogs.) A walk that faulted while this machine froze for MACHINE_STALL_S or more, measured
    by a process of its own at the top real-time priority, is walked again (at most ATTEMPTS in
    all); a fault without such a freeze fails the test."""
    with MachineStalls() as stalls:
        assert stalls.measured, f"the machine stall monitor got {stalls.policy}: run the tests as root"
        for attempt in range(1, ATTEMPTS + 1):
            why, a, b = _walk(tmp_path / f"walk{attempt}", stalls)
            if why is None:
                break
            frozen = [(s, g) for s, g in a if g >= MACHINE_STALL_S]
            report = (f"walk {attempt}: {why}; the machine froze "
                      f"{', '.join(f'{g * 1e3:.0f} ms at {s:.3f}' for s, g in a) or 'never over 30 ms'} "
                      f"around it; references reached this test's probe with a gap of {b * 1e3:.0f} ms at most")
            print(report)
            assert frozen, report + f" (no freeze of {MACHINE_STALL_S * 1e3:.0f} ms: a fault of the graph)"
        else:
            raise AssertionError(f"{ATTEMPTS} walks faulted, each during a freeze of the machine")
    rms, values = a, b
    assert np.all(rms < TRACKING_RMS_DEG), dict(zip(JOINTS, rms.round(2)))
    print(f"realtime profile: {WALK_S:.0f} s walking (walk {attempt}), tracking RMS "
          f"{dict(zip(JOINTS, rms.round(2).tolist()))} deg, SYNC p99 {values.get('cycle_p99_ms')} ms, "
          f"cycles skipped {values.get('missed')}")
