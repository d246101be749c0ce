"""Fuzzed motor commands (sensor_msgs/JointState, as /exo/motor_commands reaches the driver node
alone) into the cycling driver and the emulated modules (Hypothesis, bounded): random and repeated
names, lists of random lengths, NaN, inf and huge values, stamps old, missing and in the future --
through the node's path (commands.from_joint_state, CanDriver.check_command, set_command).

Properties, for every message: it is taken whole or refused whole with a one-line reason (no
module's command changes on a refusal); a taken one is each module's command as given; the cycle
raises nothing, faults no module, and no module ever applies more than its max_torque_Nm.
``EXO_FUZZ_EXAMPLES`` sets the number of messages (default 60)."""
import math
import os
import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState

from exo_can_driver import commands
from exo_common import contract

EXAMPLES = int(os.environ.get("EXO_FUZZ_EXAMPLES", "60"))
STALE_S = 0.05

values = st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-200.0, 200.0)),
                  min_size=0, max_size=6)
names = st.lists(st.one_of(st.sampled_from(contract.MOTORS), st.sampled_from(["left_ankle_motor", "", "x" * 300])),
                 min_size=0, max_size=6)
anything = st.builds(lambda n, p, v, e: JointState(name=n, position=p, velocity=v, effort=e), names, values, values, values)
# well-formed messages, with values anywhere from a valid torque to 1e308 (a position beyond 0x607A's range)
number = st.one_of(st.floats(-200.0, 200.0), st.floats(-1e308, 1e308), st.floats(allow_nan=True, allow_infinity=True))
formed = st.lists(st.sampled_from(contract.MOTORS), unique=True, min_size=1, max_size=4).flatmap(
    lambda n: st.builds(lambda p, v, e: JointState(name=n, position=p, velocity=v, effort=e),
                        st.one_of(st.just([]), st.lists(number, min_size=len(n), max_size=len(n))),
                        st.one_of(st.just([]), st.lists(number, min_size=len(n), max_size=len(n))),
                        st.lists(number, min_size=len(n), max_size=len(n))))
messages = st.one_of(anything, formed, formed)
ages = st.one_of(st.floats(-STALE_S, STALE_S), st.just(math.nan), st.floats(-0.2, 0.2))


def test_fuzzed_commands_are_taken_or_refused_whole(rig):
    drv, emu = rig
    drv.init()
    drv.enable()
    count = {"taken": 0, "refused": 0}
    reasons = set()

    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(messages, ages)
    def one(msg, age):
        before = dict(drv._cmd)
        errors = (drv.cycle_errors, drv.update_errors)
        try:
            cmds = commands.from_joint_state(msg, drv.names, age, STALE_S)
            for name, p, e in cmds:
                drv.check_command(name, p, e)
        except ValueError as exc:
            assert "\n" not in str(exc) and str(exc)
            assert drv._cmd == before, "a refused message changed a command"
            count["refused"] += 1
            reasons.add(str(exc).split(" ")[0])
            return
        for name, p, e in cmds:
            drv.set_command(name, position=p, torque=e, valid_for=STALE_S)
        assert {n: (drv._cmd[n].position, drv._cmd[n].torque) for n, _, _ in cmds} == \
            {n: (p, e) for n, p, e in cmds}
        time.sleep(0.01)   # a few SYNC periods
        for m in drv.cfg.modules:
            assert abs(emu.snapshot()[m.name]["torque_Nm"]) <= m.max_torque_Nm + 1e-9, m.name
        assert (drv.cycle_errors, drv.update_errors) == errors, "the cycle raised"
        assert not drv.faults(), drv.faults()
        for m in drv.cfg.modules:   # back to rest for the next message
            drv.set_command(m.name, position=0.0, torque=0.0)
        count["taken"] += 1

    one()
    print(f"fuzz: {EXAMPLES} motor-command messages: {count['taken']} taken, {count['refused']} refused")
    assert count["taken"] and count["refused"]
