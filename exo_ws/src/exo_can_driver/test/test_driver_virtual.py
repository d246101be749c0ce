"""Driver against emulated modules on python-can's virtual bus."""
import math
import time

import can
import canopen
import pytest

from exo_can_driver import cia402, driver
from exo_common.polling import poll_until
from exo_module_sim.emulator import Fault


def wait_for(pred, timeout=2.0):
    return poll_until(pred, timeout, step_s=0.01)


def enabled(drv, emu):
    drv.init()
    drv.enable()
    assert all(s.cia402 == cia402.ENABLED for s in drv.state.values())
    assert all(v["state"] == cia402.ENABLED for v in emu.snapshot().values())


def test_boot_to_operation_enabled(rig):
    drv, emu = rig
    enabled(drv, emu)
    # the driver's NMT state of a module is its heartbeat's (every module_heartbeat_s)
    assert wait_for(lambda: all(s.nmt == "OPERATIONAL" for s in drv.state.values()))
    assert wait_for(lambda: all(not math.isnan(s.temperature_c) for s in drv.state.values()))


def test_torque_moves_the_joint_and_bus_load_is_measured(rig):
    drv, emu = rig
    enabled(drv, emu)
    drv.set_command("left_hip_motor", torque=20.0)
    assert wait_for(lambda: drv.state["left_hip_motor"].position > 0.3, 2.0)
    assert drv.state["left_hip_motor"].torque == pytest.approx(20.0, abs=1.0)
    assert drv.state["right_hip_motor"].position == pytest.approx(0.0, abs=0.01)
    time.sleep(1.0)
    stats = drv.bus_stats()[0]
    assert 0.3 < stats["load"] < stats["budget_load"] * 1.1
    assert not drv.faults()


def test_bad_commands_are_rejected_and_nothing_is_sent(rig):
    drv, _ = rig
    with pytest.raises(ValueError, match="non-finite"):
        drv.set_command("left_knee_motor", torque=float("nan"))
    with pytest.raises(ValueError, match="unknown module"):
        drv.set_command("left_ankle_motor", torque=1.0)
    assert drv._cmd["left_knee_motor"].torque == 0.0


@pytest.mark.faults([Fault("right_knee_motor", "overcurrent", 0.3)])
def test_emcy_fault_then_recover_without_rehoming(rig):
    drv, emu = rig
    enabled(drv, emu)
    drv.set_command("right_knee_motor", torque=-10.0)
    assert wait_for(lambda: drv.state["right_knee_motor"].fault, 2.0)
    st = drv.state["right_knee_motor"]
    assert "0x2310" in st.fault and st.error_code == 0x2310
    assert wait_for(lambda: emu.snapshot()["right_knee_motor"]["torque_Nm"] == pytest.approx(0.0, abs=0.05))
    before = st.position
    assert abs(before) > 0.1  # the knee had moved away from zero under the command
    drv.set_command("right_knee_motor", torque=0.0)
    assert drv.recover() == ["right_knee_motor"]
    assert drv.state["right_knee_motor"].cia402 == cia402.ENABLED and not drv.state["right_knee_motor"].fault
    # no homing: the reported position is still the plant's (which only drifted under gravity while
    # unpowered), not a reset to zero
    assert wait_for(lambda: abs(drv.state["right_knee_motor"].position
                                - emu.snapshot()["right_knee_motor"]["angle_rad"]) < 0.01)
    assert abs(drv.state["right_knee_motor"].position - before) < 0.3


def test_a_halt_during_the_enable_walk_wins(rig, monkeypatch):
    """An emergency stop (halt) while enable walks the modules, as ~/enable and /exo/estop called
    at once: the modules walked after it must not be enabled, none is taken for having left
    OPERATION ENABLED by itself (found: a fuzzed burst faulted all four, and no service call got
    the graph walking again), and enable says the halt won."""
    drv, emu = rig
    drv.init()
    drv.set_command("left_hip_motor", torque=15.0)
    walk = drv._walk

    def walk_with_a_halt_midway(names, target, timeout):
        walk(names[:2], target, timeout)
        drv.halt()
        walk(names[2:], target, timeout)
    monkeypatch.setattr(drv, "_walk", walk_with_a_halt_midway)
    with pytest.raises(driver.DriverError, match="halt .* came during the enable"):
        drv.enable(timeout=0.3)
    # the first two quick-stopped, the others never left SWITCH ON DISABLED
    assert wait_for(lambda: [v["state"] for v in emu.snapshot().values()]
                    == [cia402.QUICK_STOP] * 2 + [cia402.SWITCH_ON_DISABLED] * 2), emu.snapshot()
    time.sleep(0.2)
    assert all(v["torque_Nm"] == 0.0 for v in emu.snapshot().values())
    assert not drv.faults()
    monkeypatch.undo()
    drv.enable()   # asked again: the latch is released
    assert all(s.cia402 == cia402.ENABLED for s in drv.state.values()) and not drv.faults()
    assert wait_for(lambda: emu.snapshot()["left_hip_motor"]["torque_Nm"] == 0.0)   # the command went with the halt


def test_recover_after_a_halt_enables_the_modules_again(rig):
    """The composed controller's /exo/enable after an ESTOP recovers the driver: the quick stop
    the halt latched is released and every module walked back to OPERATION ENABLED."""
    drv, emu = rig
    enabled(drv, emu)
    drv.halt()
    assert wait_for(lambda: all(v["state"] == cia402.QUICK_STOP for v in emu.snapshot().values()))
    time.sleep(0.1)   # latched: the cycle keeps sending the quick stop
    assert all(v["state"] == cia402.QUICK_STOP for v in emu.snapshot().values())
    assert drv.recover() == []   # nothing had faulted
    assert all(s.cia402 == cia402.ENABLED for s in drv.state.values()) and not drv.faults()
    assert all(v["state"] == cia402.ENABLED for v in emu.snapshot().values())


def test_the_orderly_stop_takes_quick_stopped_modules_to_switch_on_disabled(rig):
    """CiA 402 transition 12 (disable voltage) for a module in QUICK STOP ACTIVE, which may hold
    power, then NMT pre-operational; the others by disable operation and shutdown."""
    drv, emu = rig
    enabled(drv, emu)
    drv.halt()
    assert wait_for(lambda: all(v["state"] == cia402.QUICK_STOP for v in emu.snapshot().values()))
    reached = drv.stop_modules()
    assert set(reached.values()) == {cia402.SWITCH_ON_DISABLED}, reached
    assert wait_for(lambda: all(v["state"] == cia402.SWITCH_ON_DISABLED and v["nmt"] == "PRE-OPERATIONAL"
                                for v in emu.snapshot().values())), emu.snapshot()


@pytest.mark.parametrize("kind,code", [("heartbeat_stop", 0x8130), ("pdo_silence", 0x8250),
                                       ("overtemperature", 0x4310), ("statusword_fault", 0x5530)])
def test_module_faults_become_driver_faults(rig, kind, code):
    drv, emu = rig
    enabled(drv, emu)
    emu.inject("left_knee_motor", kind)
    assert wait_for(lambda: drv.state["left_knee_motor"].fault, 2.0)
    first = [f for f in drv.faults() if f["module"] == "left_knee_motor"][0]
    assert first["code"] == code, first
    assert not drv.state["left_hip_motor"].fault


def test_malformed_frames_are_dropped_and_reported(rig):
    drv, emu = rig
    enabled(drv, emu)
    emu.inject("right_hip_motor", "bad_frame")
    assert wait_for(lambda: "malformed" in drv.state["right_hip_motor"].fault)
    assert drv.bus_stats()[0]["malformed_frames"] > 0
    t = drv.state["left_hip_motor"].stamp
    assert wait_for(lambda: drv.state["left_hip_motor"].stamp > t)  # reception goes on


def test_host_silence_stops_the_motors(rig):
    drv, emu = rig
    enabled(drv, emu)
    drv.set_command("left_hip_motor", torque=15.0)
    assert wait_for(lambda: emu.snapshot()["left_hip_motor"]["torque_Nm"] > 14.0)
    drv.close(orderly=False)  # as a host that dies: no more SYNC, RPDO or host heartbeat
    t0 = time.monotonic()
    assert wait_for(lambda: all(v["state"] == cia402.FAULT for v in emu.snapshot().values()), 1.5)
    assert time.monotonic() - t0 < 1.0  # within the configured host-heartbeat timeout + margin
    assert wait_for(lambda: all(abs(v["torque_Nm"]) < 0.05 for v in emu.snapshot().values()), 0.2)
    snap = emu.snapshot()
    assert {v["error_code"] for v in snap.values()} <= {0x8130, 0x8250}


def test_bus_error_becomes_a_driver_fault(rig):
    drv, _ = rig
    enabled(drv, _)
    drv.buses[0].network.bus.shutdown()  # the interface goes away under the running cycle
    assert wait_for(lambda: any("bus error" in f["text"] for f in drv.faults()), 2.0)
    assert drv.bus_stats()[0]["send_errors"] > 0


@pytest.mark.rig_config(mode="CSP")
def test_cyclic_synchronous_position_mode(rig):
    """CSP selected by parameter: the module's own position loop takes the joint to the target."""
    drv, emu = rig
    enabled(drv, emu)
    drv.set_command("right_hip_motor", position=0.3)
    assert wait_for(lambda: abs(drv.state["right_hip_motor"].position - 0.3) < 0.05, 3.0)
    assert emu.modules[3].mode == 8  # node 3: the mode the driver wrote by SDO


def test_module_reboot_is_a_fault_and_recover_reconfigures_it(rig):
    drv, emu = rig
    enabled(drv, emu)
    emu.inject("right_knee_motor", "reboot")       # boot-up frame, object dictionary back to defaults
    assert wait_for(lambda: "rebooted" in drv.state["right_knee_motor"].fault, 2.0), drv.state["right_knee_motor"]
    assert emu.snapshot()["right_knee_motor"]["state"] != cia402.ENABLED
    assert drv.state["left_hip_motor"].fault == ""          # the others carry on
    assert drv.recover() == ["right_knee_motor"]
    assert wait_for(lambda: emu.snapshot()["right_knee_motor"]["state"] == cia402.ENABLED, 2.0), (emu.snapshot()["right_knee_motor"], drv.state["right_knee_motor"])
    assert drv.state["right_knee_motor"].fault == ""
    # configured again: its TPDOs come (once per SYNC, not twice: callbacks are not stacked) and
    # a torque command moves it
    drv.set_command("right_knee_motor", torque=-20.0)
    assert wait_for(lambda: drv.state["right_knee_motor"].position < -0.2, 3.0), drv.state["right_knee_motor"]


def test_error_frames_are_reported_and_bus_off_faults_every_module(rig):
    drv, emu = rig
    enabled(drv, emu)
    drv.set_command("left_hip_motor", torque=10.0)
    assert wait_for(lambda: emu.snapshot()["left_hip_motor"]["torque_Nm"] > 9.0)
    with can.Bus(interface="virtual", channel=drv.cfg.channels[0]) as other:
        # error-passive: reported, the walk goes on
        other.send(can.Message(arbitration_id=0x004, is_error_frame=True, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0])))
        assert wait_for(lambda: drv.bus_stats()[0]["error_frames"] == 1)
        assert drv.bus_stats()[0]["last_error_frame"] == "controller (TX error-passive)"
        time.sleep(0.1)
        assert not any(s.fault for s in drv.state.values())
        assert emu.snapshot()["left_hip_motor"]["torque_Nm"] > 9.0
        # bus-off: the host can no longer command anyone -> every module faults, zero torque sent
        other.send(can.Message(arbitration_id=0x040, is_error_frame=True, data=bytes(8)))
        assert wait_for(lambda: all("bus-off" in s.fault for s in drv.state.values()))
        assert wait_for(lambda: abs(emu.snapshot()["left_hip_motor"]["torque_Nm"]) < 0.05)
    assert drv.bus_stats()[0]["bus_off"] == 1
    assert sorted(drv.recover()) == sorted(drv.state)    # the bus is back: recover enables all
    assert all(s.cia402 == cia402.ENABLED and not s.fault for s in drv.state.values())


def test_feedback_processed_late_is_stale(rig):
    """A TPDO1 the interface received long before the driver got to it (a driver lagging behind
    its socket, or thawed after a freeze) is stale feedback, however recently it was processed."""
    drv, emu = rig
    enabled(drv, emu)
    drv.stop_cycle()   # no SYNC: the modules send nothing newer meanwhile
    node = drv._node("left_knee_motor")
    late = time.time() - 2 * drv.cfg.feedback_timeout_s
    drv.buses[0].network.notify(node.tpdo[1].cob_id, bytes(node.tpdo[1].data), late)
    drv._check_timeouts(time.monotonic())
    assert "driver lags" in drv.state["left_knee_motor"].fault
    assert not drv.state["left_hip_motor"].fault


def test_an_sdo_abort_names_the_module_the_object_and_the_code_in_words(rig):
    """One module refuses a write: the init fails with the module, the object (index:sub and its
    EDS name) and the abort code in words, every other module configured and named with its state,
    none enabled."""
    drv, emu = rig
    write = emu._on_write

    def refuse_max_torque(mod, index, subindex, od, data):
        if index == 0x6072 and mod.cfg.name == "left_hip_motor":
            raise canopen.SdoAbortedError(0x06090030)
        return write(mod, index=index, subindex=subindex, od=od, data=data)

    emu._on_write = refuse_max_torque
    with pytest.raises(driver.DriverError) as exc:
        drv.init()
    text = str(exc.value)
    assert ("left_hip_motor: failed: left_hip_motor (node 1): SDO write of 0x6072:00 (Max torque) refused "
            "(abort code 0x06090030: Value range of parameter exceeded)") in text, text
    for name in ("left_knee_motor", "right_hip_motor", "right_knee_motor"):   # configured, started, named
        assert f"{name} SWITCH ON DISABLED" in text, text
        assert drv.state[name].boot == "SWITCH ON DISABLED" and drv.state[name].stamp
    assert drv.state["left_hip_motor"].fault.startswith("left_hip_motor (node 1): SDO write of 0x6072:00")
    assert all(s.cia402 != "OPERATION ENABLED" for s in drv.state.values())   # nothing enabled


def test_a_module_of_another_identity_is_refused_before_anything_is_configured(rig):
    drv, emu = rig
    read = emu._on_read
    emu._on_read = lambda mod, index, subindex, od: (0x4711 if (index, subindex) == (0x1018, 2)
                                                      and mod.cfg.name == "left_hip_motor"
                                                      else read(mod, index=index, subindex=subindex, od=od))
    with pytest.raises(driver.DriverError, match=r"left_hip_motor \(node 1\): identity 0x1018 product code is "
                                                 r"0x00004711, drive profile exo_module says 0x00004558"):
        drv.init()
