"""What real CiA 402 drives do that our module does not (issue 18), one test per case: the driver
against emulated drives with the variation (exo_module_sim.emulator.OPTIONS, the warning fault, the
cia402_servo profile) on python-can's virtual bus. tests/hil/test_drives_hil.py runs the same
cases over vcan0 with the emulator as its own process."""
import math
import time

import can
import pytest

from exo_can_driver import cia402, driver
from exo_common.polling import poll_until
from exo_module_sim import emulator
from exo_module_sim.emulator import Fault

ALL = ("left_hip_motor", "left_knee_motor", "right_hip_motor", "right_knee_motor")


def wait_for(pred, timeout=2.0):
    return poll_until(pred, timeout, step_s=0.01)


def walks(drv, emu, module="left_hip_motor", torque=12.0):
    """Enabled, a torque command reaches the module's output, no new fault."""
    before = len(drv.faults())
    drv.enable()
    assert all(s.cia402 == cia402.ENABLED for s in drv.state.values())
    drv.set_command(module, torque=torque)
    assert wait_for(lambda: emu.snapshot()[module]["torque_Nm"] > 0.9 * torque), emu.snapshot()[module]
    assert len(drv.faults()) == before, drv.faults()


def every_feedback_in(drv, over_s: float = 0.5) -> bool:
    """Over ``over_s`` of steady cycling: at most 10 % of the module-cycles missed the read window
    (this VM's stalls; a TPDO the read did not wait for would miss it in every cycle)."""
    late, syncs = drv.feedback_late, drv.syncs
    time.sleep(over_s)
    return drv.feedback_late - late <= 0.1 * 4 * (drv.syncs - syncs) and drv.syncs - syncs > 10


@pytest.mark.drive_options({"left_hip_motor": ["slow_boot"]})
def test_slow_boot_is_waited_for_and_not_reset_again(rig):
    drv, emu = rig
    with pytest.raises(driver.DriverError, match=r"left_hip_motor: failed: no boot-up within 1.0 s after NMT reset"):
        drv.init(boot_timeout=1.0)
    report = drv.init()   # the retry waits on for the drive still booting: no second reset
    assert report == {n: cia402.SWITCH_ON_DISABLED for n in ALL}
    assert emu.modules[1].resets == 1 and emu.modules[2].resets == 2
    walks(drv, emu)


@pytest.mark.drive_options({"left_hip_motor": ["slow_boot"]})
def test_a_slow_boot_seen_by_the_next_driver_only_by_its_heartbeat(rig):
    """As the node's autostart retries: a new driver after a failed init; the boot-up came while no
    driver listened, so the drive's heartbeat says it booted -- still no second reset."""
    drv, emu = rig
    with pytest.raises(driver.DriverError):
        drv.init(boot_timeout=1.0)
    booting = drv.booting()
    assert booting == {"left_hip_motor"}
    drv.close(orderly=False)
    time.sleep(2.0)   # the boot-up goes by (2.5 s after the reset, 1.0 s of it in the init)
    bus = can.Bus(interface="virtual", channel=drv.cfg.channels[0])
    try:
        again = driver.CanDriver(drv.cfg, buses=[bus])
        try:
            assert again.init(booting=booting) == {n: cia402.SWITCH_ON_DISABLED for n in ALL}
            assert emu.modules[1].resets == 1
            walks(again, emu)
        finally:
            again.close()
    finally:
        bus.shutdown()


@pytest.mark.drive_options({"right_knee_motor": ["power_up_fault"]})
def test_a_drive_powered_up_in_fault_gets_one_fault_reset(rig):
    drv, emu = rig
    assert drv.init() == {n: cia402.SWITCH_ON_DISABLED for n in ALL}
    assert drv.state["right_knee_motor"].fault == ""
    assert "0x3210 DC link over-voltage" in drv.faults()[0]["text"]   # what the fault reset cleared
    walks(drv, emu, "right_knee_motor", -10.0)


@pytest.mark.drive_options({"right_knee_motor": ["stuck_fault"]})
def test_a_fault_that_stays_enables_no_module(rig):
    drv, emu = rig
    with pytest.raises(driver.DriverError) as exc:
        drv.init()
    text = str(exc.value)
    assert "right_knee_motor: failed: in FAULT at boot" in text and "0x3210" in text, text
    assert "left_hip_motor SWITCH ON DISABLED" in text and "no module enabled" in text, text
    assert all(v["state"] != cia402.ENABLED for v in emu.snapshot().values())


@pytest.mark.drive_options({"right_knee_motor": ["stuck_fault"]})
@pytest.mark.profiles("exo_module", partial_start="true")
def test_a_partial_start_where_the_profile_allows_it(rig):
    drv, emu = rig
    report = drv.init()
    assert report["right_knee_motor"].startswith("failed: in FAULT at boot")
    drv.enable()
    assert [n for n in ALL if drv.state[n].cia402 == cia402.ENABLED] == list(ALL[:3])
    assert emu.snapshot()["right_knee_motor"]["state"] == cia402.FAULT
    drv.set_command("left_hip_motor", torque=12.0)   # the three walk; the cycle waits for no TPDO of the fourth
    assert wait_for(lambda: emu.snapshot()["left_hip_motor"]["torque_Nm"] > 10.0)
    late = drv.feedback_late
    time.sleep(0.5)
    assert drv.feedback_late - late < 0.1 * 0.5 / drv.cfg.sync_period_s * 3, drv.cycle_timing()


@pytest.mark.faults([Fault("left_hip_motor", "warning", 0.2)])
def test_a_warning_emcy_warns_and_torque_goes_on(rig):
    drv, emu = rig
    drv.init()
    walks(drv, emu)
    st = drv.state["left_hip_motor"]
    assert wait_for(lambda: st.warning)
    assert st.warning.startswith("EMCY 0xFF01 device-specific warning (error register 0x80: manufacturer specific)")
    assert not st.fault and st.cia402 == cia402.ENABLED and emu.snapshot()["left_hip_motor"]["torque_Nm"] > 10.0
    assert wait_for(lambda: not st.warning, 2.0)   # the drive's error reset, EMCY 0x0000
    assert not drv.faults()


@pytest.mark.drive_options({n: ["padded_tpdo"] for n in ALL})
def test_padded_pdos_use_the_mapped_bytes_and_short_ones_are_malformed(rig):
    drv, emu = rig
    drv.init()
    walks(drv, emu)
    assert wait_for(lambda: drv.bus_stats()[0]["padded_frames"] > 100)
    assert drv.bus_stats()[0]["malformed_frames"] == 0
    assert 20.0 < drv.state["left_hip_motor"].temperature_c < 80.0   # TPDO2 decoded from its 6 mapped bytes
    emu.network.send_message(0x280 + 4, bytes(5))   # a TPDO2 shorter than its 6-byte map
    assert wait_for(lambda: drv.state["right_knee_motor"].fault)
    assert "COB-ID 0x284 with 5 bytes, expected 6" in drv.state["right_knee_motor"].fault


@pytest.mark.drive_options({n: ["fixed_mapping"] for n in ALL})
def test_a_drive_that_refuses_remapping_runs_on_its_fixed_mapping(rig):
    drv, emu = rig
    drv.init()
    notes = drv.setup_notes["left_hip_motor"]
    assert any("0x1600:0" in n and "0x06040043" in n and "the drive's own RPDO1 mapping" in n for n in notes), notes
    walks(drv, emu)
    assert every_feedback_in(drv)


@pytest.mark.profiles("cia402_servo")
def test_a_standard_servo_without_manufacturer_objects(rig):
    """The cia402_servo profile: no 0x2000/0x2001, fixed TPDOs (velocity 0x606C in TPDO2, both on
    every SYNC), host silence by RPDO deadline monitoring and the heartbeat consumer."""
    drv, emu = rig
    drv.init()
    walks(drv, emu)
    st = drv.state["left_hip_motor"]
    assert math.isnan(st.temperature_c)
    assert wait_for(lambda: st.velocity > 0.2)
    assert st.velocity == pytest.approx(emu.snapshot()["left_hip_motor"]["speed_rad_s"], abs=0.3)
    assert every_feedback_in(drv)   # TPDO1 + TPDO2 of every module in (nearly) every cycle's read
    # a host that hangs while its heartbeat goes on: the RPDO deadline (0x1400:5) stops the drive
    drv.stop_cycle()
    assert wait_for(lambda: emu.snapshot()["left_hip_motor"]["state"] == cia402.FAULT, 1.0)
    assert emu.snapshot()["left_hip_motor"]["error_code"] == 0x8250


@pytest.mark.profiles("cia402_servo")
@pytest.mark.drive_options({n: ["readonly_heartbeat_consumer"] for n in ALL})
def test_a_read_only_heartbeat_consumer_is_worked_around(rig):
    drv, emu = rig
    drv.init()
    notes = drv.setup_notes["left_knee_motor"]
    assert any("0x1016:01 (Consumer heartbeat time 1) refused (abort code 0x06010002: Attempt to write a read only "
               "object): protected by RPDO deadline monitoring (0x1400:05)" in n for n in notes), notes
    walks(drv, emu)


@pytest.mark.drive_options({n: ["readonly_heartbeat_consumer"] for n in ALL})
@pytest.mark.profiles("exo_module", host_silence="[heartbeat_consumer]")
def test_a_drive_without_host_silence_protection_is_refused(rig):
    drv, emu = rig
    with pytest.raises(driver.DriverError) as exc:
        drv.init()
    assert ("takes none of its profile's host-silence protections (left_hip_motor (node 1): SDO write of 0x1016:01 "
            "(Consumer heartbeat time 1) refused") in str(exc.value), str(exc.value)
    assert "the motors must stop when the host goes silent" in str(exc.value)


def test_the_orderly_stop_disables_shuts_down_and_leaves_operational(rig):
    drv, emu = rig
    drv.init()
    walks(drv, emu)
    t0 = time.monotonic()
    drv.close()
    took = time.monotonic() - t0
    assert took < 2 * driver.STOP_TIMEOUT_S + 0.5, took
    snap = emu.snapshot()
    assert {v["state"] for v in snap.values()} == {cia402.READY}, snap
    assert {v["nmt"] for v in snap.values()} == {"PRE-OPERATIONAL"}
    assert {v["error_code"] for v in snap.values()} == {0}   # stopped, not tripped by a watchdog


def test_a_drive_that_stops_by_itself_is_a_fault(rig):
    """A drive that disables itself (its own reaction, a safe torque off) leaves the joint limp: a
    fault, not a state to carry on in."""
    drv, emu = rig
    drv.init()
    walks(drv, emu)
    with emu._lock:
        emu.modules[1].state = cia402.SWITCH_ON_DISABLED
    assert wait_for(lambda: drv.state["left_hip_motor"].fault)
    assert drv.state["left_hip_motor"].fault.startswith("left_hip_motor left OPERATION ENABLED by itself "
                                                        "(now SWITCH ON DISABLED")
    assert drv.state["left_knee_motor"].fault == ""


@pytest.mark.drive_options({"left_knee_motor": ["csp_only"]})
def test_a_mode_the_drive_did_not_take_is_refused_before_enable(rig):
    drv, emu = rig
    drv.init()
    with pytest.raises(driver.DriverError, match=r"left_knee_motor: not enabled: modes of operation display 0x6061 "
                                                 r"reads 8 \(CSP\), 0x6060 was set to 10 \(CST\)"):
        drv.enable()
    assert drv.state["left_knee_motor"].cia402 != cia402.ENABLED
    assert emu.snapshot()["left_knee_motor"]["state"] != cia402.ENABLED


def test_unknown_drive_options_are_refused():
    with pytest.raises(ValueError, match="unknown drive option 'fast_boot'"):
        emulator.check_options({"left_hip_motor": ["fast_boot"]})
