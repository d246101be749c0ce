"""The controller's update of one cycle (exo_control.controller): reference chunk in, motor
commands out, safety states; service requests through the cycle."""
import threading
import time

import numpy as np
import pytest

from exo_common import contract
from exo_control import params as control_params
from exo_control.controller import Controller
from exo_control.trajectory import Chunk
from exo_model import params as model_params

JOINTS = list(contract.JOINTS)


@pytest.fixture
def core():
    cp = control_params.load()
    return Controller(JOINTS, model_params.load(), cp)


def chunk(t0, q, horizon=0.1, n=11):
    """A chunk holding the joints at ``q`` (rad) from t0 for ``horizon`` s."""
    t = np.linspace(0.0, horizon, n)
    pos = np.tile(q, (n, 1))
    return Chunk(tuple(JOINTS), t0, t, pos, np.zeros_like(pos), np.zeros_like(pos), np.zeros_like(pos))


def step(core, t, motor_pos=np.zeros(4), fault=""):
    return core.update(t, t, np.asarray(motor_pos, float), np.zeros(4), np.zeros(4), t - 0.001, fault)


def test_standing_then_pd_towards_the_reference(core):
    q_ref = np.array([0.2, -0.3, 0.1, -0.2])
    core.reference = chunk(100.0, q_ref, horizon=2.0)
    step(core, 100.01)
    assert core.state == "DISABLED" and np.all(core.out.torque == 0)
    ok, msg = core.enable(True)           # no cycle running: decided in this thread on the last inputs
    assert ok, msg
    step(core, 100.02)                    # the soft start counts from here
    out = step(core, 100.02 + core.soft_start_s)
    assert core.state == "STANDING"
    kp = np.asarray(control_params.load()["kp_Nm_per_rad"])
    # hips: motor = joint, torque = kp * error (no feed-forward, no velocity)
    assert out.torque[0] == pytest.approx(kp[0] * 0.2, rel=1e-9)
    assert out.torque[2] == pytest.approx(kp[2] * 0.1, rel=1e-9)
    # knee motor target = the linkage map of the knee reference
    assert out.position[1] == pytest.approx(float(core.map.to_motor(q_ref, np.zeros(4), np.zeros(4))[0][1]))


def test_reference_past_its_end_faults_with_zero_torque(core):
    core.reference = chunk(100.0, np.zeros(4), horizon=0.1)
    step(core, 100.01)
    assert core.enable(True)[0]
    step(core, 100.05)
    assert core.state == "STANDING"
    out = step(core, 100.1001)            # 0.1 ms past the chunk's last point
    assert core.state == "FAULT" and "reference stream stale" in core.sm.reason
    assert np.all(out.torque == 0)


def test_driver_fault_faults_the_controller(core):
    core.reference = chunk(100.0, np.zeros(4))
    step(core, 100.01)
    assert core.enable(True)[0]
    out = step(core, 100.02, fault="right_knee_motor: EMCY 0x2310")
    assert core.state == "FAULT" and "right_knee_motor" in core.sm.reason and np.all(out.torque == 0)


def test_the_status_is_the_controllers_and_hands_each_transition_out_once(core):
    """/diagnostics reads the controller in one status() (composed: one request to the cycle
    process): its figures are the core's, and the transitions asked from the count of the last
    status on are the new ones only -- each is logged once."""
    st = core.status()
    assert (st.state, st.cycles, st.reference_late, st.transitions, st.transition_count) == ("DISABLED", 0, None, [], 0)
    core.reference = chunk(100.0, np.zeros(4), horizon=0.1)
    step(core, 100.01)
    assert core.enable(True)[0]
    first = core.status()
    assert first.state == "STANDING" and first.transitions == [("DISABLED", "STANDING", first.reason)]
    step(core, 100.05)
    step(core, 100.1001, fault="left_knee_motor: EMCY 0x2310")
    st = core.status(first.transition_count)
    assert st.transitions == [("STANDING", "FAULT", core.sm.reason)] and st.transition_count == 2
    assert (st.state, st.reason, st.cycles, st.driver_fault) == ("FAULT", core.sm.reason, 3,
                                                                 "left_knee_motor: EMCY 0x2310")
    assert st.reference_late == pytest.approx(0.0001, abs=1e-9) and st.clipped == core.clipped
    assert core.status(st.transition_count).transitions == []
    core.sm.transitions.append(("x", "y", "z"))   # the live list moves on; the status handed out does not
    assert len(st.transitions) == 1


def test_a_request_runs_in_the_cycle_thread_while_it_cycles(core):
    core.reference = chunk(time.time(), np.zeros(4), horizon=5.0)
    stop, threads = threading.Event(), []

    def cycle():
        while not stop.is_set():
            t = time.time()
            step(core, t)
            threads.append(threading.current_thread().name)
            time.sleep(0.002)

    th = threading.Thread(target=cycle, name="cycle")
    th.start()
    try:
        time.sleep(0.05)
        where = []
        ok, _ = core.request(lambda i: (where.append(threading.current_thread().name), core.sm.enable(True, i))[1])
        assert ok and where == ["cycle"] and core.state == "STANDING"
    finally:
        stop.set()
        th.join()
