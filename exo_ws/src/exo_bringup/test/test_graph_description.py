"""The one description of the graph (graph_description.describe) for each bus: the emulator runs
exactly on vcan and on the driver's channels, the real bus never has emulated modules, the model
node's load follows the bus, and the profile's values reach every process."""
import pytest

from exo_bringup import graph_description
from exo_common import profile as graph_profile


@pytest.mark.parametrize("bus", graph_description.BUSES)
@pytest.mark.parametrize("buses", [1, 2])
@pytest.mark.parametrize("profile", graph_profile.names())
def test_each_bus_gives_a_consistent_graph(bus, buses, profile):
    procs = graph_description.describe(bus, profile, buses=buses, autostart=False)
    control = procs["control_process"].parameters
    assert ("module_emulator" in procs) == (bus == "vcan")
    assert control["emulate_modules"] is (bus == "virtual")
    assert control["interface"] == ("virtual" if bus == "virtual" else "socketcan")
    assert len(control["channels"]) == buses and control.get("modules.bus", [0, 0, 0, 0]) == ([0, 0, 1, 1] if buses == 2 else [0, 0, 0, 0])
    if bus == "vcan":
        assert procs["module_emulator"].parameters["channels"] == control["channels"]
    assert all(c.startswith("can") for c in control["channels"]) == (bus == "can")
    assert procs["model_node"].parameters["model_node.load"] == ("ground" if bus == "can" else "suspended")
    assert control["autostart"] is False and "can_log" not in control
    prof = graph_profile.load(profile)
    for name, p in procs.items():
        for key, value in prof.parameters(name).items():
            assert p.parameters[key] == value, (name, key)


def test_a_bus_it_does_not_know_is_refused():
    with pytest.raises(ValueError, match="bus 'can2': one of can, vcan, virtual"):
        graph_description.describe("can2")
    with pytest.raises(ValueError, match="buses must be 1 or 2"):
        graph_description.describe("vcan", buses=3)
