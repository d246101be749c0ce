"""Protocol core without a bus: frame budget, unit scaling, CiA 402 transitions, the leg plant."""
import math

import numpy as np
import pytest

from exo_can_driver import cia402, config
from exo_can_driver.bus_load import CyclicTraffic, frame_bits
from exo_can_driver.driver import check_rate
from exo_can_driver.plant import LegPlant, ModuleDrive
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
    with pytest.raises(ValueError, match="separate buses"):
        check_rate(config.load(sync_period_s=0.001))
    two = config.load(sync_period_s=0.001, channels=["can0", "can1"])
    two = two.__class__(**{**two.__dict__, "modules": tuple(
        m.__class__(**{**m.__dict__, "bus": 0 if m.leg == "left" else 1}) for m in two.modules)})
    assert all(t.load(1e6) < 0.7 for t in check_rate(two))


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


def test_plant_matches_the_generic_chain_dynamics():
    """The plant's scalar two-rod dynamics against exo_model's PlanarChain in matrix form."""
    pl = LegPlant(ModuleDrive(), ModuleDrive())
    ch = pl.chain
    J = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    for q, qd, tau in (((0.3, -0.6), (1.0, -2.0), (5.0, -3.0)), ((-0.2, -1.2), (-0.5, 0.7), (0.0, 10.0))):
        q, qd = np.array(q), np.array(qd)
        theta = np.array([np.pi - q[0], np.pi - q[0] - q[1]])
        ratio = float(pl.linkage.ratio(q[1]))
        M = J.T @ ch.mass_matrix(theta) @ J + np.diag([pl.hip.reflected_inertia, pl.knee.reflected_inertia / ratio**2])
        bias = J.T @ ch.generalized_forces(theta, J @ qd, np.zeros(2))
        alpha_d = qd[1] / ratio
        fric = [pl.hip.viscous * qd[0] + pl.hip.coulomb * np.tanh(qd[0] / 0.01),
                pl.knee.viscous * alpha_d + pl.knee.coulomb * np.tanh(alpha_d / 0.01)]
        rhs = np.array([tau[0] - fric[0], (tau[1] - fric[1]) / ratio]) - bias
        assert pl.accel(q, qd, tau) == pytest.approx(np.linalg.solve(M, rhs), rel=1e-4)


def test_plant_hangs_still_and_stops_at_the_knee_limit():
    pl = LegPlant(ModuleDrive(), ModuleDrive(max_torque_Nm=150))
    for _ in range(200):
        pl.step(0.002, 0.0, 0.0)
    assert np.abs(pl.q).max() < 1e-9              # hanging straight down is an equilibrium
    for _ in range(1500):
        pl.step(0.002, 0.0, -60.0)                # drive the knee into flexion
    assert -np.deg2rad(92) < pl.q[1] < -np.deg2rad(88)   # held by the -90 deg hard stop
