import itertools
import logging

import can
import pytest

from exo_can_driver import config, driver
from exo_common import profile
from exo_module_sim import emulator
from exo_can_driver.can_log import CanLog
from exo_module_sim.inline_bus import attach_inline

_channels = itertools.count()
# the driver's timeouts of the simulation graph profile (this VM's stalls), as config.load overrides
STALL_TOLERANT = dict(profile.load("simulation").overrides["can_driver"])


@pytest.fixture
def rig(request, tmp_path):
    """Driver and emulated modules on a fresh python-can virtual bus (in one process: the fast unit
    level; the vcan HIL tests in tests/ run them as separate processes over SocketCAN)."""
    logging.getLogger("exo_can_driver").setLevel(logging.CRITICAL)
    ch = f"exo-test-{next(_channels)}"
    marker = request.node.get_closest_marker("faults")
    faults = marker.args[0] if marker else ()
    # This VM stalls whole processes for up to ~170 ms now and then (measured); the timeouts get a
    # margin over that so a stall is not mistaken for a fault. The real-time values stay in the YAML;
    # a test's rig_config marker (a short timeout to provoke a fault) goes over them.
    overrides = request.node.get_closest_marker("rig_config")
    cfg = config.load(interface="virtual", channels=[ch], **{**STALL_TOLERANT, **(overrides.kwargs if overrides else {})})
    ebus, dbus = can.Bus(interface="virtual", channel=ch), can.Bus(interface="virtual", channel=ch)
    emu = emulator.ModuleEmulator(ebus, cfg, faults=faults)
    if request.node.get_closest_marker("inline"):   # as the demo's in-process modules (virtual_bus.py)
        attach_inline(ebus, emu.network)
    log_marker = request.node.get_closest_marker("can_log")
    log = CanLog(tmp_path / f"bus{log_marker.args[0]}") if log_marker else None
    drv = driver.CanDriver(cfg, buses=[dbus], can_log=log)
    yield drv, emu
    drv.close()
    emu.close()
    ebus.shutdown()
    dbus.shutdown()
