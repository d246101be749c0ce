"""The graph's contract: the gait state's writer and reader, names and their checks."""
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from exo_common import contract
from exo_common.contract import GaitState, GaitStateError

STATE = GaitState(phase=0.25, support=2, walking=True, strides=7, blend=0.5, speed_m_s=0.8, assist_ratio=0.6)


def test_gait_state_round_trip_through_the_message():
    msg = STATE.to_msg()
    assert isinstance(msg, Float64MultiArray)
    assert [(d.label, d.size) for d in msg.layout.dim] == [(f, 1) for f in GaitState.FIELDS]
    assert GaitState.FIELDS == ("phase", "support", "walking", "strides", "blend", "speed_m_s", "assist_ratio")
    assert GaitState.from_msg(msg) == STATE
    standing = GaitState.from_msg(GaitState(0.0, 0, False, 0, 0.0, 0.0, 1.0).to_msg())
    assert standing.walking is False and standing.support == 0


def test_gait_state_fields_are_found_by_label_not_position():
    """A writer that orders its fields differently (or adds one) is read right."""
    order = ["extra", *reversed(GaitState.FIELDS)]
    values = {**{f: float(v) for f, v in zip(GaitState.FIELDS, (0.25, 2, 1, 7, 0.5, 0.8, 0.6))}, "extra": 99.0}
    msg = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label=f, size=1, stride=1) for f in order]),
                            data=[values[f] for f in order])
    assert GaitState.from_msg(msg) == STATE


def test_gait_state_without_a_field_is_refused_by_name():
    msg = STATE.to_msg()
    del msg.layout.dim[2]
    msg.data = [v for i, v in enumerate(msg.data) if i != 2]
    with pytest.raises(GaitStateError, match="no field walking"):
        GaitState.from_msg(msg)
    # the old single-label layout ("phase,support,...") has none of the fields by name
    old = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label=",".join(GaitState.FIELDS),
                                                                             size=7, stride=1)]),
                            data=[0.25, 2.0, 1.0, 7.0, 0.5, 0.8, 0.6])
    with pytest.raises(GaitStateError):
        GaitState.from_msg(old)


def test_gait_state_with_labels_and_data_of_different_length_is_refused():
    msg = STATE.to_msg()
    msg.data = list(msg.data)[:-1]
    with pytest.raises(GaitStateError, match="7 labelled fields but 6 values"):
        GaitState.from_msg(msg)


def test_names_resolve_in_the_namespace():
    assert contract.resolve(contract.REFERENCE) == "/exo/reference"
    assert contract.resolve(contract.JOINT_STATES) == "/exo/joint_states"
    assert contract.resolve(contract.REFERENCE, "rig2") == "/rig2/reference"
    assert contract.resolve(contract.DIAGNOSTICS, "rig2") == "/diagnostics"
    assert contract.resolve(contract.private(contract.CAN_DRIVER, "init")) == "/exo/can_driver/init"
    assert contract.namespace_remap("/rig2") == ["-r", "__ns:=/rig2"]
    for bad in ("", "2rig", "rig-2", "a//b"):
        with pytest.raises(ValueError):
            contract.ros_namespace(bad)
    with pytest.raises(ValueError):
        contract.resolve("~/start")
    relative = [t for t in contract.TOPICS if t != contract.DIAGNOSTICS]
    assert all(not t.startswith(("/", "~")) for t in relative)


def test_joints_modules_and_status_names():
    assert contract.MOTORS == ("left_hip_motor", "left_knee_motor", "right_hip_motor", "right_knee_motor")
    assert [contract.joint_name(m) for m in contract.MOTORS] == list(contract.JOINTS)
    with pytest.raises(ValueError):
        contract.joint_name("left_knee")
    contract.check_modules(["right_knee_motor", "left_hip_motor"], "here")   # a subset, any order
    with pytest.raises(ValueError, match="unknown \\['left_ankle_motor'\\]"):
        contract.check_modules(["left_hip_motor", "left_ankle_motor"], "can_driver.yaml")
    with pytest.raises(ValueError, match="listed twice"):
        contract.check_modules(["left_hip_motor", "left_hip_motor"], "can_driver.yaml")
    contract.check_joints(list(contract.JOINTS), "here")
    with pytest.raises(ValueError, match="differ from the graph's"):
        contract.check_joints(["left_knee", "left_hip", "right_hip", "right_knee"], "exo_model.yaml")
    assert contract.driver_status("left_knee_motor") == "exo_can_driver: left_knee_motor"
    assert contract.driver_bus_status("vcan0") == "exo_can_driver: bus vcan0"
    assert contract.bus_of_status(contract.driver_bus_status("vcan0")) == "vcan0"
    assert contract.driver_status_subject(contract.driver_status("left_hip_motor")) == "left_hip_motor"
    assert contract.is_driver_bus_status("exo_can_driver: bus exo")
    assert not contract.is_driver_bus_status(contract.driver_status("left_hip_motor"))
    assert contract.emulator_status("left_hip_motor") == "module_emulator: left_hip_motor"
