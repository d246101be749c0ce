"""Hardware-in-the-loop: the CAN driver node and the module emulator as separate processes over a
real SocketCAN vcan0 interface (natively where the kernel has vcan, else in UML: scripts/test-hil)."""
import collections
import math
import time

import pytest
from graph import ALL, BUS, RATE_HZ, ZERO, boot, drv, drv_state, emu, message



def test_boot_to_operation_enabled(graph_factory):
    g = graph_factory()
    boot(g)
    assert g.wait(lambda: all(drv_state(g, n) == "OPERATION ENABLED" for n in ALL))
    assert g.wait(lambda: all(message(g, emu(n)) == "OPERATION ENABLED" for n in ALL))
    assert all(g.diag_value(drv(n), "nmt") == "OPERATIONAL" for n in ALL)
    # SYNC, a TPDO1 and an RPDO1 per module each cycle (and the slower TPDO2s, heartbeats): at least
    # 80 % of what the cycle puts on the bus, seen by the driver's meter
    assert float(g.diag_value(BUS, "frames_per_s")) > 0.8 * RATE_HZ * (1 + 2 * len(ALL))


def test_closed_loop_torque_commands_move_the_plant(graph_factory):
    """A PD loop in the test, closed over /exo/motor_states -> /exo/motor_commands: the hip rises
    towards the target and settles below it by the gravity sag of a PD without feed-forward. Run
    until the last 1.5 s stay within 0.05 rad, at most 15 s: in the one-CPU guest this loop (100 Hz
    nominal) was starved at times and still rising after 6 s (2 CI runs of one day); a wrong torque
    sign or scale over the CAN path ends at a hard stop or far from the band."""
    g = graph_factory()
    boot(g)
    target, window, cycles = 0.4, collections.deque(), 0   # window: (time, hip position) of the last 1.5 s
    t0 = time.monotonic()
    while time.monotonic() - t0 < 15.0:
        m = g.states[-1]
        i = list(m.name).index("left_hip_motor")
        v = 0.0 if math.isnan(m.velocity[i]) else m.velocity[i]
        g.command({**ZERO, "left_hip_motor": max(-60.0, min(60.0, 40.0 * (target - m.position[i]) - 10.0 * v))})
        now, cycles = time.monotonic(), cycles + 1
        window.append((now, m.position[i]))
        while window[0][0] <= now - 1.5:
            window.popleft()
        last = [p for _, p in window]
        if now - t0 > 3.0 and max(last) - min(last) < 0.05:
            break
        time.sleep(0.01)
    took = f"{now - t0:.1f} s, {cycles / (now - t0):.0f} loop cycles/s"
    assert max(last) - min(last) < 0.05, (took, min(last), max(last))   # settled
    assert 0.1 < sum(last) / len(last) < target, (took, sum(last) / len(last))   # lifted, short by the sag
    assert abs(g.latest("right_hip_motor")) < 0.02
    # the controller stops: the driver zeroes the torque, the leg swings back down
    assert g.wait(lambda: g.diag_value(BUS, "commands_silent") == "True", 3.0)
    assert g.wait(lambda: abs(g.latest("left_hip_motor")) < 0.1, 8.0)


@pytest.mark.parametrize("kind,code,module_faults", [
    ("overcurrent", "0x2310", True), ("overtemperature", "0x4310", True),
    ("statusword_fault", "0x5530", True), ("heartbeat_stop", "heartbeat", False),
    ("pdo_silence", "no TPDO1", False), ("bad_frame", "malformed", False)])
def test_injected_fault_ends_in_the_documented_state(graph_factory, kind, code, module_faults):
    # injected once boot is over: a fault timed after NMT start (it was 3 s) could still come during
    # the enable of a busy one-CPU guest, and the enable itself then failed (CI, bad_frame)
    g = graph_factory()
    boot(g)
    g.inject("right_knee_motor", kind)
    assert g.wait(lambda: g.diag.get(drv("right_knee_motor")) is not None
                  and g.diag[drv("right_knee_motor")].level == b"\x02", 8.0), g.diag.get(drv("right_knee_motor"))
    assert code in message(g, drv("right_knee_motor"))
    if module_faults:  # the module itself is in FAULT and produces no torque
        assert g.wait(lambda: message(g, emu("right_knee_motor")) == "FAULT")
    # the driver commands zero torque to the faulted module; the others carry on
    assert g.wait(lambda: abs(float(g.diag_value(emu("right_knee_motor"), "torque_Nm"))) < 0.05)
    assert drv_state(g, "left_hip_motor") == "OPERATION ENABLED"


def test_recover_after_a_fault_keeps_the_position(graph_factory):
    g = graph_factory()
    boot(g)
    g.inject("left_knee_motor", "overcurrent")
    assert g.wait(lambda: g.diag.get(drv("left_knee_motor")) is not None
                  and g.diag[drv("left_knee_motor")].level == b"\x02", 8.0)
    before = g.latest("left_knee_motor")
    r = g.call("recover")
    assert r.success and "left_knee_motor" in r.message, r.message
    assert g.wait(lambda: drv_state(g, "left_knee_motor") == "OPERATION ENABLED")
    assert g.wait(lambda: message(g, emu("left_knee_motor")) == "OPERATION ENABLED")
    # no re-homing: the position is still the plant's (moved only by gravity while unpowered)
    assert g.wait(lambda: abs(g.latest("left_knee_motor") - float(g.diag_value(emu("left_knee_motor"), "angle_rad"))) < 0.02)
    assert abs(g.latest("left_knee_motor") - before) < 0.3


def test_bad_commands_are_rejected_and_never_sent(graph_factory):
    g = graph_factory()
    boot(g)

    def rejected():
        return int(g.diag_value(BUS, "commands_rejected") or 0)

    for torques, age in (({**ZERO, "left_hip_motor": float("nan")}, 0.0),
                         ({**ZERO, "left_hip_motor": 30.0}, 5.0),        # stale stamp
                         ({"left_ankle_motor": 30.0}, 0.0)):              # unknown name
        before = rejected()
        for _ in range(20):
            g.command(torques, stamp_age=age)
            time.sleep(0.03)
        assert g.wait(lambda: rejected() >= before + 5, 3.0), (torques, age)
        assert abs(float(g.diag_value(emu("left_hip_motor"), "torque_Nm"))) < 0.05
    assert abs(g.latest("left_hip_motor")) < 0.01


def test_driver_refuses_a_rate_the_bus_cannot_carry(graph_factory, tmp_path):
    g = graph_factory(driver_args=["-p", "sync_period_s:=0.001"])
    proc, _ = g.procs["can_driver_node"]
    assert proc.wait(timeout=30) != 0
    log = (tmp_path / "can_driver_node.log").read_text()
    assert "separate buses" in log and "frames/s" in log
