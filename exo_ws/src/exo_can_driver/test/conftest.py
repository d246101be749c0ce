import itertools
import logging
import re

import can
import pytest

from exo_can_driver import config, driver
from exo_common import profile
from exo_module_sim import emulator
from exo_can_driver.can_log import CanLog
from exo_module_sim.inline_bus import DriverVirtualBus, attach_inline

_channels = itertools.count()
# the driver's timeouts of the simulation graph profile (this VM's stalls), as config.load overrides
STALL_TOLERANT = dict(profile.load("simulation").overrides["can_driver"])


def profile_file(tmp_path, base: str, **change) -> str:
    """A copy of the package's drive profile ``base`` with top-level keys replaced (YAML values)."""
    text = (config.config_path("drives") / f"{base}.yaml").read_text()
    for key, value in change.items():
        text = re.sub(rf"^{key}:.*$", f"{key}: {value}", text, flags=re.M)
    text = re.sub(r"^eds_file: (\S+)", lambda m: f"eds_file: {config.config_path(m.group(1))}", text, flags=re.M)
    path = tmp_path / f"{base}_edited.yaml"
    path.write_text(text)
    return str(path)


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
    extra = dict(overrides.kwargs) if overrides else {}
    profiles = request.node.get_closest_marker("profiles")   # every module's drive profile, keys changed
    if profiles:
        prof = profile_file(tmp_path, profiles.args[0], **profiles.kwargs) if profiles.kwargs else profiles.args[0]
        extra["modules"] = {**config.raw()["modules"], "profile": [prof] * 4}
    cfg = config.load(interface="virtual", channels=[ch], **{**STALL_TOLERANT, **extra})
    inline = request.node.get_closest_marker("inline") is not None   # as the demo's in-process modules
    ebus = can.Bus(interface="virtual", channel=ch)
    dbus = DriverVirtualBus(channel=ch) if inline else can.Bus(interface="virtual", channel=ch)
    options = request.node.get_closest_marker("drive_options")   # {module: [emulator.OPTIONS]}
    emu = emulator.ModuleEmulator(ebus, cfg, faults=faults, options=options.args[0] if options else None)
    if inline:   # (exo_module_sim.emulated_buses)
        attach_inline(ebus, emu.network)
    log_marker = request.node.get_closest_marker("can_log")
    log = CanLog(tmp_path / f"bus{log_marker.args[0]}") if log_marker else None
    drv = driver.CanDriver(cfg, buses=[dbus], can_log=log)
    yield drv, emu
    drv.close()
    emu.close()
    ebus.shutdown()
    dbus.shutdown()
