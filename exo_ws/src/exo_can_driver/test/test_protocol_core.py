"""Protocol core without a bus: frame budget, unit scaling, CiA 402 transitions."""
import math

import pytest

from exo_can_driver import cia402, config
from exo_can_driver.bus_load import CyclicTraffic, frame_bits
from exo_can_driver.config import check_rate
from exo_can_driver.units import Scaling


def test_frame_bits_worst_case():
    assert frame_bits(8) == 135 and frame_bits(0) == 55
    assert frame_bits(8, worst_case_stuffing=False) == 111
    with pytest.raises(ValueError):
        frame_bits(9)


def test_budget_500hz_one_bus_and_1khz_two_buses():
    one_bus = CyclicTraffic(500, 4)
    assert one_bus.load(1e6) <= 0.70
    # frames/s by hand: SYNC + 4 RPDO + 4 TPDO1 per cycle, TPDO2 every 10th, heartbeats
    assert one_bus.frames_per_second() == pytest.approx(500 * 9 + 500 * 4 / 10 + 50 + 80)
    assert CyclicTraffic(1000, 4).load(1e6) > 1.0
    assert CyclicTraffic(1000, 2).load(1e6) <= 0.70


def test_driver_refuses_a_rate_the_bus_cannot_carry():
    with pytest.raises(ValueError, match="separate buses"):   # refused when the file is read
        config.load(sync_period_s=0.001)
    p = config.raw()
    p.update(sync_period_s=0.001, channels=["can0", "can1"])
    p["modules"] = {**p["modules"], "bus": [0 if n.startswith("left") else 1 for n in p["modules"]["names"]]}
    assert all(t.load(1e6) < 0.7 for t in check_rate(config.from_dict(p)))


def test_scaling_round_trips_and_rejects_bad_values():
    sc = Scaling(16384, 100.0, 60.0)
    assert sc.position_to_si(sc.position_to_device(0.5)) == pytest.approx(0.5, abs=1 / sc.counts_per_rad)
    assert sc.torque_to_device(30.0) == 500           # per mille of rated
    assert sc.torque_to_si(-1000) == -60.0
    assert sc.counts_per_rad == pytest.approx(16384 * 100 / (2 * math.pi))
    with pytest.raises(ValueError, match="not finite"):
        sc.torque_to_device(float("nan"))
    with pytest.raises(ValueError, match="range"):
        sc.torque_to_device(1e6)


def test_cia402_walk_fault_reset_and_quick_stop():
    s = cia402.SWITCH_ON_DISABLED
    for cw, want in ((0x06, cia402.READY), (0x07, cia402.SWITCHED_ON), (0x0F, cia402.ENABLED),
                     (0x02, cia402.QUICK_STOP), (0x0F, cia402.ENABLED), (0x00, cia402.SWITCH_ON_DISABLED)):
        s = cia402.next_state(s, cw, 0)
        assert s == want
    assert cia402.next_state(cia402.FAULT, 0x80, 0x80) == cia402.FAULT          # no edge
    assert cia402.next_state(cia402.FAULT, 0x80, 0x00) == cia402.SWITCH_ON_DISABLED
    assert cia402.next_state(cia402.SWITCH_ON_DISABLED, 0x0F, 0) == cia402.SWITCH_ON_DISABLED
    for state in (cia402.SWITCH_ON_DISABLED, cia402.READY, cia402.SWITCHED_ON, cia402.ENABLED,
                  cia402.QUICK_STOP, cia402.FAULT, cia402.FAULT_REACTION, cia402.NOT_READY):
        assert cia402.state_of(cia402.statusword(state)) == state
