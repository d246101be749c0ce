"""The graph's processes start in its namespace, and the recorder records the contract's topics."""
import pytest

from exo_bringup import bringup
from exo_common import contract, param_file


@pytest.mark.parametrize("bus", ["virtual", "vcan"])
def test_every_process_starts_in_the_namespace(bus):
    for namespace, ros_ns in ((contract.NAMESPACE, "/exo"), ("rig2", "/rig2"), ("/rig2", "/rig2")):
        cmds = bringup.node_commands(bus, 0.8, namespace=namespace)
        assert set(cmds) == ({"model_node", "control_process"} | ({"module_emulator"} if bus == "vcan" else set()))
        for name, argv in cmds.items():
            i = argv.index("--ros-args")
            assert argv[i + 1:i + 3] == ["-r", f"__ns:={ros_ns}"], (name, argv)
            assert argv.count("__ns:=" + ros_ns) == 1


def test_a_bad_namespace_is_refused():
    with pytest.raises(ValueError, match="namespace"):
        bringup.node_commands("virtual", namespace="rig-2")


def test_the_recorder_records_the_contracts_topics():
    topics = param_file.load(param_file.package_config("exo_bringup", "recorder.yaml"))["topics"]
    assert topics == list(contract.TOPICS)
