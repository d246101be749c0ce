"""exo-monitor's view: levels as published, STALE once a status is not repeated, modules tabled."""
from exo_bringup.monitor_view import MonitorView
from exo_common import contract
from exo_common.diagnostics import ERROR, OK


def test_levels_staleness_and_module_table():
    v = MonitorView(stale_after_s=3.0)
    v.update(contract.CONTROLLER_STATUS, OK, "WALKING: enabled",
             {"period_p50_ms": "2.0", "period_p99_ms": "3.1", "period_max_ms": "9.9"}, received=100.0)
    v.update(contract.driver_status("left_knee_motor"), ERROR, "overcurrent (EMCY 0x2310)",
             {"cia402": "FAULT", "temperature_c": "41.25", "torque_Nm": "0.0", "position_rad": "-0.5",
              "heartbeat_age_s": "0.02", "fault": "overcurrent (EMCY 0x2310)"}, received=101.0)
    text = v.render(now=102.0)
    ctl = next(ln for ln in text.splitlines() if ln.startswith(contract.CONTROLLER_STATUS))
    assert ctl.split()[2] == "OK" and "2.0/3.1/9.9" in ctl and "WALKING" in ctl
    knee = next(ln for ln in text.splitlines() if ln.startswith("left_knee_motor"))
    assert knee.split()[1:4] == ["ERROR", "FAULT", "41.2"] and "overcurrent" in knee
    later = v.render(now=103.5)      # the controller's status is 3.5 s old, the module's 2.5 s
    assert next(ln for ln in later.splitlines() if ln.startswith(contract.CONTROLLER_STATUS)).split()[2] == "STALE"
    assert next(ln for ln in later.splitlines() if ln.startswith("left_knee_motor")).split()[1] == "ERROR"


def test_empty_view_says_what_to_check():
    assert "ROS_DOMAIN_ID" in MonitorView().render()
