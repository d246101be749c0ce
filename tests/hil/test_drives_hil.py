"""Hardware-in-the-loop: the driver node against drives that behave as real CiA 402 drives do, not
as our module (issue 18) -- the module emulator as its own process with the variation
(``drive_options``, the warning fault, the cia402_servo drive profile) over vcan0. One test per
case; exo_can_driver/test/test_drive_variations.py has the same cases on the virtual bus."""
import signal

import pytest
from graph import ALL, BUS, boot, drv, drv_state, emu, message

from exo_can_driver import config
from exo_common import contract

SERVO = ["-p", "modules.profile:=[" + ",".join(["cia402_servo"] * 4) + "]"]


def options(*pairs):
    return ["-p", "drive_options:=[" + ",".join(f'"{m}:{o}"' for m, o in pairs) + "]"]   # quoted: YAML


def monitor_up(g):
    assert g.wait(lambda: g.diag_value(contract.DRIVER_LIFECYCLE_STATUS, "monitor_up") == "True", 120.0)


def all_enabled(g):
    assert g.wait(lambda: all(drv_state(g, n) == "OPERATION ENABLED" for n in ALL), 10.0), \
        {n: drv_state(g, n) for n in ALL}
    assert g.wait(lambda: all(message(g, emu(n)) == "OPERATION ENABLED" for n in ALL), 10.0)


@pytest.mark.parametrize("modules, option, fault, reaction", [
    (["left_hip_motor"], "slow_boot", "boot-up 2.5 s after NMT reset (slow_boot)",
     "waited for (boot_timeout_s 5 s), one reset; all four enabled"),
    (["right_knee_motor"], "power_up_fault", "drive powered up in FAULT, EMCY 0x3210 (power_up_fault)",
     "one fault reset at boot; all four enabled"),
    (ALL, "fixed_mapping", "drive refuses PDO mapping writes (SDO abort 0x06040043)",
     "runs on the drive's own mapping after reading and checking it; all four enabled"),
], ids=["slow_boot", "power_up_fault", "fixed_mapping"])
def test_a_drive_variation_the_boot_copes_with(graph_factory, fault_record, modules, option, fault, reaction):
    g = graph_factory(emulator_args=options(*[(n, option) for n in modules]))
    boot(g)
    all_enabled(g)
    which = modules[0] if len(modules) == 1 else "*"
    fault_record("drive variation", fault, f"-p drive_options:=[{which}:{option}]", reaction)


def test_a_fault_that_stays_is_reported_per_module(graph_factory, fault_record):
    g = graph_factory(emulator_args=options(("right_knee_motor", "stuck_fault")))
    monitor_up(g)
    r = g.call("init")
    assert not r.success
    assert "right_knee_motor: failed: in FAULT at boot" in r.message and "left_hip_motor SWITCH ON DISABLED" in r.message
    assert g.wait(lambda: g.diag[drv("right_knee_motor")].level == b"\x02", 10.0)
    assert "in FAULT at boot" in message(g, drv("right_knee_motor"))
    assert all(message(g, emu(n)) != "OPERATION ENABLED" for n in ALL)
    fault_record("drive variation", "drive in FAULT that a fault reset does not clear (stuck_fault)",
                 "-p drive_options:=[right_knee_motor:stuck_fault]",
                 "init fails naming every module and its state; ERROR for the module; none enabled")


def test_a_warning_emcy_warns_and_torque_goes_on(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    g.inject("left_hip_motor", "warning")
    assert g.wait(lambda: "0xFF01" in g.diag_value(drv("left_hip_motor"), "warning"), 8.0)
    assert g.diag[drv("left_hip_motor")].level == b"\x01" and drv_state(g, "left_hip_motor") == "OPERATION ENABLED"
    assert g.wait(lambda: g.diag_value(drv("left_hip_motor"), "warning") == "", 8.0)   # EMCY 0x0000
    assert g.diag_value(drv("left_hip_motor"), "fault") == ""
    fault_record("drive variation", "warning EMCY 0xFF01, error register 0x80, drive stays enabled",
                 "inject left_hip_motor:warning",
                 "WARN with the code in words, torque goes on; cleared by the drive's EMCY 0x0000")


def test_padded_pdos(graph_factory, fault_record):
    g = graph_factory(emulator_args=options(*[(n, "padded_tpdo") for n in ALL]))
    boot(g)
    all_enabled(g)
    assert g.wait(lambda: int(g.diag_value(BUS, "padded_frames")) > 0, 8.0)
    assert g.diag_value(BUS, "malformed_frames") == "0"
    fault_record("drive variation", "TPDOs padded to 8 bytes (TPDO2 maps 6)",
                 "-p drive_options:=[*:padded_tpdo]",
                 "mapped bytes used, counted as padded_frames; no malformed frame, no fault")


def test_a_standard_servo_with_a_read_only_heartbeat_consumer(graph_factory, fault_record):
    g = graph_factory(emulator_args=SERVO + options(*[(n, "readonly_heartbeat_consumer") for n in ALL]),
                      driver_args=SERVO)
    boot(g)
    all_enabled(g)
    assert g.diag_value(drv("left_hip_motor"), "temperature_c") == "nan"   # the servo reports none
    fault_record("drive variation", "standard servo (no manufacturer objects, fixed TPDOs), 0x1016 read-only",
                 "-p modules.profile:=[cia402_servo]*4, drive_options:=[*:readonly_heartbeat_consumer]",
                 "boots on RPDO deadline monitoring (0x1400:5); all four enabled, no temperature")


def test_a_drive_without_host_silence_protection_is_refused(graph_factory, tmp_path, fault_record):
    text = (config.config_path("drives") / "exo_module.yaml").read_text()
    prof = tmp_path / "hb_only.yaml"
    prof.write_text(text.replace("eds_file: exo_module.eds", f"eds_file: {config.config_path('exo_module.eds')}")
                    .replace("host_silence: [rpdo_event_timer, heartbeat_consumer, 0x2001]",
                             "host_silence: [heartbeat_consumer]"))
    profiles = ["-p", f"modules.profile:=[{prof},{prof},{prof},{prof}]"]
    g = graph_factory(emulator_args=profiles + options(("left_knee_motor", "readonly_heartbeat_consumer")),
                      driver_args=profiles)
    monitor_up(g)
    r = g.call("init")
    assert not r.success
    assert "left_knee_motor: failed" in r.message and "the motors must stop when the host goes silent" in r.message
    assert "SDO write of 0x1016:01 (Consumer heartbeat time 1) refused (abort code 0x06010002" in r.message
    fault_record("drive variation", "a drive that takes no host-silence protection",
                 "profile host_silence [heartbeat_consumer], 0x1016 read-only",
                 "init refused: names 0x1016:01 and the abort; the motors must stop when the host goes silent")


def test_the_orderly_stop(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    proc, _ = g.procs["can_driver_node"]
    proc.send_signal(signal.SIGINT)   # as ros2 run's Ctrl-C
    assert g.wait(lambda: all(message(g, emu(n)) == "READY TO SWITCH ON" for n in ALL), 10.0), \
        {n: message(g, emu(n)) for n in ALL}
    assert g.wait(lambda: all(g.diag_value(emu(n), "nmt") == "PRE-OPERATIONAL" for n in ALL), 5.0)
    assert all(g.diag_value(emu(n), "error_code") == "0" for n in ALL)   # no watchdog tripped
    fault_record("drive variation", "the driver stops (Ctrl-C) while the modules are enabled",
                 "kill -INT can_driver_node",
                 "disable operation, shutdown, NMT pre-operational: READY TO SWITCH ON, no watchdog tripped")


def test_a_mode_the_drive_did_not_take_is_refused(graph_factory, fault_record):
    g = graph_factory(emulator_args=options(("left_knee_motor", "csp_only")))
    monitor_up(g)
    assert g.call("init").success
    r = g.call("enable")
    assert not r.success
    assert "left_knee_motor: not enabled: modes of operation display 0x6061 reads 8 (CSP)" in r.message
    assert message(g, emu("left_knee_motor")) != "OPERATION ENABLED"
    fault_record("drive variation", "a drive that stays in CSP whatever 0x6060 says (csp_only)",
                 "-p drive_options:=[left_knee_motor:csp_only]",
                 "not enabled: 0x6061 reads 8 (CSP), 0x6060 was set to 10 (CST)")
