"""The graph as the exo computer runs it: the parameter files' own real-time watchdogs (the
realtime graph profile) walking on the composed control cycle. Its own module: the walk graph tests'
module-wide graph holds rclpy's default context while they run."""
import os
import time

import numpy as np

from exo_common import contract
from rig import JOINTS, TRACKING_RMS_DEG, tracking_rms_deg, walking_graph


def test_the_realtime_profile_walks(tmp_path):
    """The graph as the exo computer runs it: the parameter files as they are (the realtime graph
    profile: 500 Hz, feedback 0.1 s, module RPDO watchdog 0.05 s, reference horizon 0.1 s, ...), on
    the composed control cycle, walking 20 s after the ramp-in without a fault and within the
    walk's tracking bound. (The other graph tests run the simulation profile's stall-tolerant
    watchdogs: this 2-core VM stalls processes for up to ~0.3 s now and then.)"""
    with walking_graph(tmp_path / "logs", 60 + (os.getpid() + 7) % 30, profile="realtime") as (graph, p):
        faults0 = len(p.transitions)
        t0 = time.time()
        while time.time() - t0 < 20.0:
            time.sleep(1.0)
            assert p.controller() == "WALKING", p.diag[contract.CONTROLLER_STATUS].message
        rms = tracking_rms_deg(p, t0)
        assert len(p.transitions) == faults0, p.transitions[faults0:]
        assert np.all(rms < TRACKING_RMS_DEG), dict(zip(JOINTS, rms.round(2)))
        bus = p.diag[contract.driver_bus_status("exo")]
        values = {kv.key: kv.value for kv in bus.values}
    print(f"realtime profile: 20 s walking, tracking RMS {dict(zip(JOINTS, rms.round(2).tolist()))} deg, "
          f"SYNC p99 {values.get('cycle_p99_ms')} ms, cycles skipped {values.get('missed')}")
