"""The graph's contract (rclpy-free): the one place for the names the nodes share and the fields
of the messages they exchange.

Namespace and topics. The graph runs under one namespace, ``NAMESPACE`` (``exo``), as a namespaced
robot does: every process is started with ``--ros-args -r __ns:=/exo`` (exo_bringup.bringup) or
``namespace="exo"`` (the launch file), and every node uses the RELATIVE names below, which resolve
in its namespace: ``reference`` -> /exo/reference, ``joint_states`` -> /exo/joint_states. A second
graph under another namespace (``-r __ns:=/rig2``) in the same ROS domain has topics and services
of its own. ``DIAGNOSTICS`` stays absolute (/diagnostics: one for the whole system, as
diagnostic_aggregator expects); the status names there do not carry the namespace.

Services: the controller's are relative (``enable`` -> /exo/enable); node-private ones stay
``~/`` (the model node's ``~/start`` -> /exo/model_node/start, the driver's ``~/init`` ->
/exo/can_driver/init); a caller in the graph's namespace reaches them by ``private(node, name)``.

Joints and modules: ``JOINTS`` in the order of every per-joint list (exo_control.yaml's gains,
the messages' name arrays); a joint's module (motor) is ``motor_name(joint)`` = joint + "_motor".
The parameter files that still list names (can_driver.yaml ``modules.names``) are checked against
these by ``check_modules`` / ``check_joints``.

/diagnostics status names: the functions and constants under "Status names", used by every
writer (the nodes) and reader (exo-monitor, exo-plot, the demo, the tests).

/exo/gait_state: std_msgs/Float64MultiArray with one ``layout.dim`` per field (label = the
field's name, size 1) and the values in ``data`` in the same order; written by
``GaitState.to_msg`` and read by ``GaitState.from_msg``, which looks each field up by its label.
"""
from __future__ import annotations

from dataclasses import astuple, dataclass, fields

# ---------------------------------------------------------------------------- namespace and topics
NAMESPACE = "exo"   # the graph's namespace (no slash): its topics resolve to /exo/<name>

REFERENCE = "reference"            # trajectory_msgs/JointTrajectory: the model's reference chunks
GAIT_STATE = "gait_state"          # std_msgs/Float64MultiArray: GaitState below
MOTOR_COMMANDS = "motor_commands"  # sensor_msgs/JointState: motor side, the controller's commands
MOTOR_STATES = "motor_states"      # sensor_msgs/JointState: motor side, measured (the driver)
JOINT_STATES = "joint_states"      # sensor_msgs/JointState: joint side, measured (the controller)
DIAGNOSTICS = "/diagnostics"       # diagnostic_msgs/DiagnosticArray: absolute, system-wide
# diagnostic_msgs/DiagnosticArray, one status (OPERATOR_EVENT_STATUS) per action a person took on
# the operator panel: header.stamp when; values who, action, value, accepted, http_status, reason.
# Only while a panel runs: the recorder takes it when it appears (its optional_topics)
OPERATOR_EVENTS = "operator_events"

TOPICS = (REFERENCE, GAIT_STATE, MOTOR_COMMANDS, MOTOR_STATES, JOINT_STATES, DIAGNOSTICS)

# ---------------------------------------------------------------------------- nodes and services
MODEL_NODE = "model_node"
CONTROLLER = "controller"
CAN_DRIVER = "can_driver"
MODULE_EMULATOR = "module_emulator"
RECORDER = "recorder"
PANEL = "exo_panel"

ENABLE = "enable"     # std_srvs/SetBool, the controller's
ESTOP = "estop"       # std_srvs/Trigger, the controller's
RESET = "reset"       # std_srvs/Trigger, the controller's
RECOVER = "recover"   # std_srvs/Trigger, the controller's

MODEL_SERVICES = ("start", "stop")                                 # ~/<name> of the model node
DRIVER_SERVICES = ("init", "enable", "disable", "halt", "recover")  # ~/<name> of the CAN driver node


def node_private(name: str) -> str:
    """The name a node creates its private service ``name`` with: ``~/name``."""
    return f"~/{name}"


def private(node: str, name: str) -> str:
    """Relative name of ``node``'s private service (or parameter service) ``name`` as seen from a
    node in the same namespace: ``private("can_driver", "init")`` -> ``can_driver/init``."""
    return f"{node}/{name}"


def ros_namespace(namespace: str = NAMESPACE) -> str:
    """The ROS namespace of ``namespace`` (with or without its leading slash): ``/exo``."""
    ns = namespace.strip("/")
    if not ns or any(not part or not (part[0].isalpha() or part[0] == "_")
                     or not all(c.isalnum() or c == "_" for c in part) for part in ns.split("/")):
        raise ValueError(f"namespace {namespace!r}: use letters, digits and '_' (not first a digit), "
                         "parts separated by '/', e.g. exo or rig2")
    return "/" + ns


def namespace_remap(namespace: str = NAMESPACE) -> list[str]:
    """The ROS arguments that start a process's nodes in ``namespace``: ``-r __ns:=/exo``."""
    return ["-r", f"__ns:={ros_namespace(namespace)}"]


def resolve(name: str, namespace: str = NAMESPACE) -> str:
    """Fully qualified name of the relative topic or service ``name`` in ``namespace``
    (``reference`` -> ``/exo/reference``); an absolute name is returned as it is. For graph
    introspection, bags and logs: nodes use the relative names."""
    if name.startswith("/"):
        return name
    if name.startswith("~"):
        raise ValueError(f"{name!r} is private to a node: use private(node, name)")
    return f"{ros_namespace(namespace)}/{name}"


# ---------------------------------------------------------------------------- joints and modules
JOINTS = ("left_hip", "left_knee", "right_hip", "right_knee")
MOTOR_SUFFIX = "_motor"


def motor_name(joint: str) -> str:
    """The module (motor) of ``joint``: ``left_knee`` -> ``left_knee_motor``."""
    return joint + MOTOR_SUFFIX


def joint_name(motor: str) -> str:
    """The joint of module ``motor``: ``left_knee_motor`` -> ``left_knee``."""
    if not motor.endswith(MOTOR_SUFFIX):
        raise ValueError(f"{motor!r} is not a module name (<joint>{MOTOR_SUFFIX})")
    return motor[: -len(MOTOR_SUFFIX)]


MOTORS = tuple(motor_name(j) for j in JOINTS)


def check_joints(names, where: str) -> None:
    """``names`` (a parameter file's joint list) must be ``JOINTS`` in that order, else ValueError."""
    if tuple(names) != JOINTS:
        raise ValueError(f"{where}: joints {list(names)} differ from the graph's {list(JOINTS)} "
                         "(exo_common/contract.py JOINTS): fix the list or leave it out")


def check_modules(names, where: str) -> None:
    """``names`` (a parameter file's or parameter's module list) must be modules of the contract,
    each once (any order, a subset for a test bench), else ValueError."""
    names = list(names)
    unknown = [n for n in names if n not in MOTORS]
    twice = sorted({n for n in names if names.count(n) > 1})
    if unknown or twice:
        raise ValueError(f"{where}: modules {names}: " + "; ".join(
            ([f"unknown {unknown}"] if unknown else []) + ([f"listed twice {twice}"] if twice else []))
            + f"; the graph's modules are {list(MOTORS)} (exo_common/contract.py)")


# ---------------------------------------------------------------------------- status names
DRIVER_PREFIX = "exo_can_driver: "
DRIVER_BUS_PREFIX = DRIVER_PREFIX + "bus "
EMULATOR_PREFIX = "module_emulator: "
DRIVER_LIFECYCLE_STATUS = DRIVER_PREFIX + "lifecycle"   # the driver node's lifecycle transitions
CONTROLLER_STATUS = "exo_control: controller"
MODEL_STATUS = "exo_model: model_node"
RECORDER_STATUS = "exo_bringup: recorder"
OPERATOR_EVENT_STATUS = "exo_panel: operator event"


def driver_status(module: str) -> str:
    """The CAN driver's status of one module: ``exo_can_driver: left_knee_motor``."""
    return DRIVER_PREFIX + module


def driver_bus_status(channel: str) -> str:
    """The CAN driver's status of one bus: ``exo_can_driver: bus vcan0``."""
    return DRIVER_BUS_PREFIX + channel


EMULATOR_BUS_STATUS = EMULATOR_PREFIX + "bus"   # the emulator's frame counters (foreign, malformed, errors)


def emulator_status(module: str) -> str:
    """The module emulator's own status of one module: ``module_emulator: left_knee_motor``."""
    return EMULATOR_PREFIX + module


def is_driver_bus_status(name: str) -> bool:
    return name.startswith(DRIVER_BUS_PREFIX)


def is_driver_status(name: str) -> bool:
    """A status of the CAN driver (a module's or a bus's)."""
    return name.startswith(DRIVER_PREFIX)


def driver_status_subject(name: str) -> str:
    """What a driver status is about: the module (``left_knee_motor``) or ``bus <channel>``."""
    if not is_driver_status(name):
        raise ValueError(f"{name!r} is not a status of the CAN driver")
    return name[len(DRIVER_PREFIX):]


def bus_of_status(name: str) -> str:
    """The channel of a driver bus status: ``exo_can_driver: bus vcan0`` -> ``vcan0``."""
    if not is_driver_bus_status(name):
        raise ValueError(f"{name!r} is not a bus status of the CAN driver")
    return name[len(DRIVER_BUS_PREFIX):]


# ---------------------------------------------------------------------------- /exo/gait_state
class GaitStateError(ValueError):
    """A gait-state message that lacks a field or whose layout does not match its data."""


@dataclass(frozen=True)
class GaitState:
    """The walk's state at now (not the reference's look-ahead), as the model node publishes it."""

    phase: float          # 0..1 of the gait cycle, right heel strike = 0
    support: int          # 0 double support, 1 single right, 2 single left
    walking: bool         # the model walks (False: standing, or ramped out)
    strides: int          # strides completed since the node started
    blend: float          # 0..1: standing .. walking (the ramps in and out)
    speed_m_s: float      # walking speed, m/s
    assist_ratio: float   # fraction of the feed-forward torque applied, 0..1

    FIELDS = ()   # set below: the field names in message order

    def to_msg(self):
        """A std_msgs/Float64MultiArray: one layout dim per field (label = name, size 1, stride 1),
        ``data`` the values in the same order (bools and ints as 0.0/1.0, 2.0 ...)."""
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
        return Float64MultiArray(
            layout=MultiArrayLayout(dim=[MultiArrayDimension(label=f, size=1, stride=1) for f in self.FIELDS]),
            data=[float(v) for v in astuple(self)])

    @classmethod
    def from_msg(cls, msg) -> "GaitState":
        """The gait state of a Float64MultiArray written by ``to_msg``: each field looked up by its
        label (extra fields are ignored: a newer writer stays readable). GaitStateError when a
        field is missing or the labels and data differ in number."""
        labels = [d.label for d in msg.layout.dim]
        if len(labels) != len(msg.data):
            raise GaitStateError(f"gait state: {len(labels)} labelled fields but {len(msg.data)} values")
        index = {label: i for i, label in enumerate(labels)}
        missing = [f for f in cls.FIELDS if f not in index]
        if missing:
            raise GaitStateError(f"gait state: no field {', '.join(missing)} (labels: {', '.join(labels) or 'none'})")
        v = {f: msg.data[index[f]] for f in cls.FIELDS}
        return cls(phase=float(v["phase"]), support=int(round(v["support"])), walking=v["walking"] > 0.5,
                   strides=int(round(v["strides"])), blend=float(v["blend"]), speed_m_s=float(v["speed_m_s"]),
                   assist_ratio=float(v["assist_ratio"]))


GaitState.FIELDS = tuple(f.name for f in fields(GaitState))
