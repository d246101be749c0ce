"""Fuzzed references (trajectory_msgs/JointTrajectory, as /exo/reference reaches the controller)
through the controller's own path (trajectory.chunk_from_msg, then the cycle's Controller.update)
while it stands enabled (Hypothesis, bounded): random and repeated joint names, 0-12 points with
lists of random lengths, NaN, inf and huge values, time_from_start unsorted, negative or repeated,
random header stamps.

Properties, for every message: it is taken whole or refused with a one-line reason (the reference
in use stays on a refusal); after it, every cycle's commands are finite, within each module's
torque limit and encodable in the module's RPDO1 (units.Scaling of can_driver.yaml), the state is
one of the safety states, and FAULT/ESTOP/DISABLED mean zero torque. ``EXO_FUZZ_EXAMPLES`` sets the
number of messages (default 60)."""
import copy
import os
import threading
import time

import numpy as np
from builtin_interfaces.msg import Duration, Time
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_can_driver import config as driver_config
from exo_common import contract
from exo_control import params as control_params
from exo_control.controller import Controller
from exo_control.safety import ACTIVE, DISABLED, ESTOP, FAULT, STANDING, WALKING
from exo_control.trajectory import Chunk, chunk_from_msg
from exo_model import params as model_params

EXAMPLES = int(os.environ.get("EXO_FUZZ_EXAMPLES", "60"))
JOINTS = list(contract.JOINTS)
T0 = 1000.0
MODULES = {m.name: m for m in driver_config.load().modules}

number = st.one_of(st.floats(-3.0, 3.0), st.floats(-1e308, 1e308), st.floats(allow_nan=True, allow_infinity=True))


def values(n):
    return st.one_of(st.lists(number, min_size=n, max_size=n), st.lists(number, max_size=6), st.just([]))


def point(n):
    return st.builds(lambda p, v, a, e, s, ns: JointTrajectoryPoint(positions=p, velocities=v, accelerations=a,
                                                                    effort=e, time_from_start=Duration(sec=s, nanosec=ns)),
                     st.lists(number, min_size=n, max_size=n) | values(n), values(n), values(n), values(n),
                     st.one_of(st.integers(0, 1), st.integers(-2**31, 2**31 - 1)),
                     st.one_of(st.integers(0, 999_999_999), st.integers(0, 2**32 - 1)))


names = st.one_of(st.permutations(JOINTS), st.lists(st.sampled_from([*JOINTS, "left_ankle", ""]), max_size=6))
stamps = st.one_of(st.just(Time()), st.builds(Time, sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 999_999_999)),
                   st.just(Time(sec=int(T0), nanosec=0)))
anything = names.flatmap(lambda n: st.builds(
    lambda pts, stamp: JointTrajectory(header=Header(stamp=stamp), joint_names=list(n), points=pts),
    st.lists(point(len(n)), max_size=12), stamps))


def _formed(order, rows, vel, dt_ns, stamp):
    """A chunk as the model node sends it (4 joints, increasing times) with fuzzed numbers."""
    pts, t = [], 0
    for i, row in enumerate(rows):
        t += dt_ns
        pts.append(JointTrajectoryPoint(positions=row, velocities=vel[i] if vel else [],
                                        time_from_start=Duration(sec=t // 10**9, nanosec=t % 10**9)))
    return JointTrajectory(header=Header(stamp=stamp), joint_names=list(order), points=pts)


small = st.floats(-3.0, 3.0)
row = st.one_of(st.lists(small, min_size=4, max_size=4), st.lists(small, min_size=4, max_size=4),
                st.lists(number, min_size=4, max_size=4))
formed = st.integers(1, 12).flatmap(lambda n: st.builds(
    _formed, st.permutations(JOINTS), st.lists(row, min_size=n, max_size=n),
    st.one_of(st.just([]), st.lists(row, min_size=n, max_size=n)),
    st.one_of(st.just(10_000_000), st.integers(1, 10**9)), stamps))
messages = st.one_of(anything, formed, formed)


_TEMPLATE = []


def standing_core():
    """A copy of one controller, enabled through its request queue (as a ROS thread asks and the
    cycle drains it) and standing on a 5 s chunk at zero."""
    if not _TEMPLATE:
        core = Controller(JOINTS, model_params.load(), control_params.load())
        t = np.linspace(0.0, 5.0, 6)
        pos = np.zeros((6, 4))
        core.reference = Chunk(tuple(JOINTS), T0, t, pos, pos, pos, pos)
        step(core, T0 + 0.001)
        answer = []
        asker = threading.Thread(target=lambda: answer.append(core.enable(True)))
        asker.start()
        k = 0
        while not answer:
            k += 1
            step(core, T0 + 0.001 + 1e-5 * k)
            time.sleep(1e-4)
        asker.join()
        assert answer[0][0] and core.state == STANDING, answer
        _TEMPLATE.append(core)
    return copy.deepcopy(_TEMPLATE[0])


def step(core, t, motor_pos=None):
    pos = np.zeros(4) if motor_pos is None else motor_pos
    return core.update(t, t, pos, np.zeros(4), np.zeros(4), t - 0.001, "")


def test_fuzzed_references_are_taken_or_refused_and_never_reach_a_module_unchecked():
    count = {"taken": 0, "refused": 0}
    hold = float(control_params.load()["reference_timeout_s"])

    @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
    @given(messages)
    def one(msg):
        core = standing_core()
        kept = core.reference
        now = T0 + 0.01
        try:
            core.reference = chunk_from_msg(msg, JOINTS, hold, now)
            count["taken"] += 1
        except ValueError as exc:
            assert "\n" not in str(exc) and str(exc)
            assert core.reference is kept
            count["refused"] += 1
        position = np.zeros(4)
        for k in range(5):
            out = step(core, now + 0.002 * k, position)
            assert core.state in (DISABLED, STANDING, WALKING, FAULT, ESTOP)
            assert np.all(np.isfinite(out.torque)) and np.all(np.isfinite(out.position)), (out.torque, out.position)
            assert np.all(np.abs(out.torque) <= core.limits.torque_limit), out.torque
            if core.state not in ACTIVE:
                assert np.all(out.torque == 0.0), (core.state, out.torque)
            for i, motor in enumerate(core.motors):
                MODULES[motor].scaling.position_to_device(float(out.position[i]))   # raises if not encodable
                MODULES[motor].scaling.torque_to_device(float(out.torque[i]))
            position = out.position.copy()   # the modules follow

    one()
    print(f"fuzz: {EXAMPLES} references: {count['taken']} taken, {count['refused']} refused")
    assert count["taken"] and count["refused"]
