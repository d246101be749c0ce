"""Control core without ROS: joint map, control law, limits, safety states."""
import numpy as np
import pytest

from exo_control import params as control_params
from exo_control.control_law import ControlLaw, soft_start_scale
from exo_control.joint_map import JointMap
from exo_control.limits import Limits
from exo_control.safety import DISABLED, ESTOP, FAULT, STANDING, WALKING, Inputs, SafetyStateMachine
from exo_model import params as model_params
from exo_model.knee_linkage import KneeLinkage

MP, CP = model_params.load(), control_params.load()
JOINTS = MP["joints"]
KNEES = [i for i, j in enumerate(JOINTS) if j.endswith("knee")]
HIPS = [i for i, j in enumerate(JOINTS) if j.endswith("hip")]
EXACT = KneeLinkage.default()


@pytest.fixture
def law():
    jm = JointMap(JOINTS)
    return ControlLaw(jm, Limits.from_parameters(MP, CP), CP["kp_Nm_per_rad"], CP["kd_Nms_per_rad"])


def test_joint_map_matches_the_closed_form_linkage_and_conserves_power():
    jm = JointMap(JOINTS)
    q = np.array([0.2, -0.9, -0.1, -0.3])
    qd, tau = np.array([1.0, -2.0, 0.5, 3.0]), np.array([10.0, -40.0, 5.0, 25.0])
    mpos, mvel, mtau = jm.to_motor(q, qd, tau)
    assert mpos[KNEES] == pytest.approx(EXACT.motor_angle(q[KNEES]), abs=1e-6)
    assert mtau[KNEES] == pytest.approx(EXACT.motor_torque(q[KNEES], tau[KNEES]), rel=1e-5)
    assert mpos[HIPS] == pytest.approx(q[HIPS]) and mtau[HIPS] == pytest.approx(tau[HIPS])
    assert mtau * mvel == pytest.approx(tau * qd, rel=1e-9)      # the linkage passes power unchanged
    back = jm.to_joint(mpos, mvel, mtau)
    for a, b in zip(back, (q, qd, tau)):
        assert a == pytest.approx(b, abs=1e-6)


def test_pd_signs_and_feed_forward(law):
    q = np.zeros(4) - [0, 0.2, 0, 0.2]
    tau_ff = np.array([5.0, 3.0, -2.0, 1.0])
    cmd = law.compute(q, np.zeros(4), tau_ff, q, np.zeros(4))
    j = law.map.to_joint(cmd.position, cmd.velocity, cmd.torque)[2]
    assert j == pytest.approx(tau_ff, rel=1e-6)                       # no error: feed-forward only
    q_low = q - 0.05
    cmd = law.compute(q, np.zeros(4), np.zeros(4), q_low, np.zeros(4))
    assert np.all(law.map.to_joint(cmd.position, cmd.velocity, cmd.torque)[2] > 0)  # pushes towards the reference
    cmd = law.compute(q, np.zeros(4), np.zeros(4), q, np.full(4, 0.5))
    assert np.all(law.map.to_joint(cmd.position, cmd.velocity, cmd.torque)[2] < 0)  # damps motion


def test_knee_torque_is_mapped_at_the_measured_angle(law):
    q_ref = np.array([0.0, -0.3, 0.0, -0.3])
    q = np.array([0.0, -1.0, 0.0, -1.0])
    cmd = law.compute(q_ref, np.zeros(4), np.zeros(4), q, np.zeros(4))
    tau_joint = law.kp * (q_ref - q)
    assert cmd.torque[KNEES] == pytest.approx(EXACT.motor_torque(q[KNEES], tau_joint[KNEES]), rel=1e-5)
    assert cmd.position[KNEES] == pytest.approx(EXACT.motor_angle(q_ref[KNEES]), abs=1e-6)


def test_reference_is_clipped_to_the_assist_range_and_torque_to_its_limit(law):
    q_ref = np.deg2rad([40.0, -80.0, -30.0, 5.0])   # all outside Table 1 assist ranges
    cmd = law.compute(q_ref, np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4))
    clipped = np.deg2rad([30.0, -68.0, -21.0, 0.0])
    assert cmd.position[HIPS] == pytest.approx(clipped[HIPS])
    assert cmd.position[KNEES] == pytest.approx(EXACT.motor_angle(clipped[KNEES]), abs=1e-6)
    big = law.compute(np.zeros(4), np.zeros(4), np.full(4, 1e4), np.zeros(4), np.zeros(4))
    assert np.all(big.torque_clipped) and big.torque == pytest.approx(CP["torque_limit_Nm"])


def test_limit_violations():
    lim = Limits.from_parameters(MP, CP)
    assert lim.violations(np.zeros(4), np.zeros(4)) == []
    v = lim.violations(np.deg2rad([0, -95, 0, 0]), np.zeros(4))
    assert len(v) == 1 and "left_knee" in v[0] and "motion range" in v[0]
    fast = np.array([0, 0, 11.0, 0])
    assert lim.violations(np.zeros(4), fast, now=1.0) == []           # filtered: not yet
    v = lim.violations(np.zeros(4), fast, now=1.0 + CP["speed_filter_s"])
    assert len(v) == 1 and "right_hip_motor" in v[0]
    assert lim.violations(np.zeros(4), np.zeros(4), now=2.0) == []     # back below: filter resets
    assert lim.violations(np.zeros(4), fast, now=2.01) == []


def healthy(now=10.0, **kw):
    base = dict(now=now, reference_late=-0.05, state_stamp=now - 0.01)
    base.update(kw)
    return Inputs(**base)


def test_state_machine_walk_through():
    sm = SafetyStateMachine(0.1)
    ok, msg = sm.enable(True, Inputs(now=1.0, reference_late=None, state_stamp=None))
    assert not ok and "no reference" in msg and sm.state == DISABLED
    assert sm.enable(True, healthy())[0] and sm.state == STANDING and sm.torque_enabled
    assert sm.update(healthy(walking=True)) == WALKING
    assert sm.update(healthy(reference_late=0.01, walking=True)) == FAULT and "stale" in sm.reason
    assert not sm.torque_enabled
    assert not sm.enable(True, healthy())[0]                          # latched: reset first
    assert not sm.reset(healthy(reference_late=0.5))[0]              # still stale: refused
    assert sm.reset(healthy())[0] and sm.state == DISABLED
    assert sm.enable(True, healthy())[0] and sm.estop()[0] and sm.state == ESTOP
    assert sm.update(healthy()) == ESTOP                              # stays until reset
    assert sm.reset(healthy())[0] and sm.state == DISABLED


def test_an_estop_with_a_fault_left_is_left_to_fault():
    """A module faulted during the emergency stop: reset acknowledges the stop and latches the
    fault (recover refuses an ESTOP; an ESTOP kept by reset would be left by nothing)."""
    sm = SafetyStateMachine(0.1)
    assert sm.enable(True, healthy())[0] and sm.estop()[0]
    ok, msg = sm.reset(healthy(driver_fault="left_knee_motor: reports FAULT"))
    assert not ok and sm.state == FAULT and not sm.torque_enabled
    assert "left_knee_motor" in msg and "/exo/recover" in msg and "left_knee_motor" in sm.reason
    assert not sm.reset(healthy(driver_fault="left_knee_motor: reports FAULT"))[0] and sm.state == FAULT
    assert sm.reset(healthy())[0] and sm.state == DISABLED           # the fault cleared (recover)


@pytest.mark.parametrize("bad,text", [(dict(reference_finite=False), "NaN"), (dict(state_finite=False), "NaN"),
                                      (dict(driver_fault="left_knee_motor: EMCY 0x2310"), "driver fault"),
                                      (dict(violations=("left_knee at -95.0 deg",)), "-95"),
                                      (dict(state_stamp=9.0), "motor state stream stale")])
def test_each_fault_input_leads_to_fault(bad, text):
    sm = SafetyStateMachine(0.1)
    sm.enable(True, healthy())
    assert sm.update(healthy(**bad)) == FAULT and text in sm.reason
    assert sm.transitions[-1][:2] == (STANDING, FAULT)


def test_soft_start_is_smooth_and_ends_at_one():
    d = 0.5
    xs = [soft_start_scale(t, d) for t in np.linspace(-0.1, 0.7, 801)]
    assert xs[0] == 0.0 and xs[-1] == 1.0 and soft_start_scale(0.25, d) == pytest.approx(0.5)
    assert all(b >= a for a, b in zip(xs, xs[1:]))                      # monotonic
    # C1: the slope by finite differences is 0 at both ends and at most 1.5 / d in the middle
    h = 1e-6
    slope = [(soft_start_scale(t + h, d) - soft_start_scale(t - h, d)) / (2 * h) for t in (h, 0.25, d - h)]
    assert slope[0] == pytest.approx(0.0, abs=1e-4) and slope[2] == pytest.approx(0.0, abs=1e-4)
    assert slope[1] == pytest.approx(1.5 / d, rel=1e-4)
    assert soft_start_scale(0.0, 0.0) == 1.0
