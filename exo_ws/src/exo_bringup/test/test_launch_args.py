"""The launch file's arguments, parsed once (launch_args): for every combination of the arguments
that decide what runs, the processes it gives. Never a real interface with the emulator, never an
emulator without vcan0 alone, never autostart without enable_on_start:=true."""
import itertools

import pytest

from exo_bringup import launch_args
from exo_common import profile as graph_profile

SPELLINGS = {"true": True, "True": True, "1": True, "yes": True, "ON": True,
             "false": False, "False": False, "0": False, "no": False, "off": False}


@pytest.mark.parametrize("emulate", SPELLINGS)
def test_each_combination_gives_one_consistent_graph(emulate):
    for enable, record, can_log, profile in itertools.product(
            [None, "true", "false", "1", "True"], ["true", "0"], ["", "/data/walk.log"], graph_profile.names()):
        raw = {"emulate": emulate, "record": record, "can_log": can_log, "profile": profile}
        if enable is not None:
            raw["enable_on_start"] = enable
        check_graph(raw, launch_args.processes(launch_args.parse(raw)))


def check_graph(raw, procs):
    control = procs["control_process"].parameters
    emulated = SPELLINGS[raw["emulate"]]
    assert ("module_emulator" in procs) == emulated, raw
    assert control["interface"] == "socketcan" and control["emulate_modules"] is False, raw
    assert control["channels"] == (["vcan0"] if emulated else ["can0"]), raw
    if emulated:   # the emulator and the driver on the same bus, vcan0 only
        assert procs["module_emulator"].parameters["channels"] == ["vcan0"], raw
    assert control["autostart"] is SPELLINGS.get(raw.get("enable_on_start"), False), raw
    assert ("recorder" in procs) == SPELLINGS[raw["record"]], raw
    assert control.get("can_log", "") == raw["can_log"], raw
    assert procs["model_node"].parameters["model_node.load"] == ("suspended" if emulated else "ground"), raw
    for key, value in graph_profile.load(raw["profile"]).parameters("control_process").items():
        assert control[key] == value, (raw, key)


def test_defaults_are_the_real_bus_without_autostart_and_localhost_discovery():
    a = launch_args.parse({})
    procs = launch_args.processes(a)
    assert "module_emulator" not in procs and procs["control_process"].parameters["channels"] == ["can0"]
    assert procs["control_process"].parameters["autostart"] is False
    assert launch_args.environment(a)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert {"recorder", "exo_panel"} <= set(procs)


@pytest.mark.parametrize("raw,why", [
    ({"emulate": "maybe"}, "launch argument emulate:='maybe': give true or false"),
    ({"enable_on_start": ""}, "launch argument enable_on_start:='': give true or false"),
    ({"profile": "fast"}, "launch argument profile:='fast': one of realtime"),
    ({"discovery_range": "WORLD"}, "launch argument discovery_range:='WORLD': one of LOCALHOST"),
    ({"emulated": "true"}, "unknown launch arguments ['emulated']"),
])
def test_a_bad_argument_is_refused_in_one_line(raw, why):
    with pytest.raises(ValueError) as exc:
        launch_args.parse(raw)
    assert str(exc.value).startswith(why) and "\n" not in str(exc.value), str(exc.value)
