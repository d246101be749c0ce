"""Every node's parameters through rclpy's parameter services, as ``ros2 param describe / set`` call
them (rcl_interfaces ListParameters, DescribeParameters, SetParameters on /<node>/...): each
parameter has a descriptor with a description, an out-of-range or invalid value is refused with
the reason, a read-only one is refused, a valid one is accepted; and a bad -p value at start ends
each console script with one line naming parameter, value and what is allowed, no traceback.

The model node runs in this process (its own rclpy context and ROS domain); the control process
(CAN driver + controller, emulated modules on python-can's virtual bus), the module emulator and
the recorder as their console scripts. No walk: the driver is configured (its bus cycle runs, the
modules are not enabled) for the emulated modules' fault injection; seconds, not minutes.
"""
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import rclpy
import yaml
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor

from exo_common import param_file
from exo_common.parameters import RCLPY_PARAMETERS
from exo_model import params as model_params
from param_client import ParameterClient

BIN = Path(sys.executable).parent
DOMAIN = 91 + os.getpid() % 10     # the graph tests use 10..89
ENV = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
       "PYTHONUNBUFFERED": "1"}
QUIET_RT = ["-p", "realtime.priority:=0", "-p", "realtime.process_priority:=0", "-p", "realtime.mlockall:=false"]
CONTROL = [str(BIN / "control_process"), "--ros-args", "-p", "interface:=virtual", "-p", "channels:=[params_test]",
           "-p", "emulate_modules:=true", *QUIET_RT]
EMULATOR = [str(BIN / "module_emulator"), "--ros-args", "-p", "interface:=virtual", "-p", "channels:=[params_test]"]


@pytest.fixture(scope="module")
def ros():
    """A context of its own in this test's domain, and a client node spun by one executor."""
    ctx = rclpy.Context()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init(context=ctx, domain_id=DOMAIN)
    client = rclpy.create_node("params_test_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(client)
    yield ctx, client, ex
    ex.shutdown()
    client.destroy_node()
    rclpy.shutdown(context=ctx)


def check_descriptors(pc: ParameterClient, expect=()) -> dict:
    """Every parameter of the node but rclpy's own has a descriptor with a description; ``expect``
    are among them. Returns name -> descriptor."""
    names = [n for n in pc.names() if n not in RCLPY_PARAMETERS and not n.startswith("qos_overrides.")]
    assert set(expect) <= set(names), set(expect) - set(names)
    d = pc.describe(names)
    assert sorted(d) == sorted(names)
    undescribed = [n for n, x in d.items() if not x.description.strip()]
    assert not undescribed, undescribed
    return d


def start(argv, tmp_path, name):
    log = open(tmp_path / f"{name}.log", "w")
    return subprocess.Popen(argv, env=ENV, stdout=log, stderr=subprocess.STDOUT), log


def stop(proc, log):
    proc.send_signal(2)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    log.close()


# ---------------------------------------------------------------------------------------------- model node

@pytest.fixture(scope="module")
def model(ros, tmp_path_factory):
    """The model node in this process, started from a copy of exo_model.yaml (--params-file) that
    changes a start-up value and the speed, as a user's file would."""
    from exo_model.model_node import ModelNode
    ctx, client, ex = ros
    doc = yaml.safe_load(model_params.config_path().read_text())
    doc["/**"]["ros__parameters"]["model_node"].update(publish_rate_hz=25.0, loop_priority=0)
    doc["/**"]["ros__parameters"]["gait"]["speed_m_s"] = 1.0
    f = tmp_path_factory.mktemp("model") / "exo_model.yaml"
    f.write_text(yaml.safe_dump(doc))
    node_ctx = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(f)], context=node_ctx, domain_id=DOMAIN)
    node = ModelNode(context=node_ctx)
    node_ex = SingleThreadedExecutor(context=node_ctx)
    node_ex.add_node(node)
    t = threading.Thread(target=node_ex.spin, daemon=True)
    t.start()
    yield node, ParameterClient(client, ex, "model_node")
    node_ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=node_ctx)
    t.join(timeout=5)


def test_model_node_declares_its_files_keys_and_applies_a_params_file(model):
    node, pc = model
    d = check_descriptors(pc, param_file.flatten(param_file.load(model_params.config_path())))   # the file's keys
    assert pc.get("model_node.publish_rate_hz") == 25.0 and node.dt == pytest.approx(1 / 25)
    assert pc.get("gait.speed_m_s") == 1.0 and node.walk.speed == 1.0
    sp = d["gait.speed_m_s"]
    assert not sp.read_only and "[m/s]" in sp.description
    assert (sp.floating_point_range[0].from_value, sp.floating_point_range[0].to_value) == (0.49, 1.4)
    assert d["model_node.load"].additional_constraints == "one of suspended, ground, ground_paper"
    assert d["model_node.publish_rate_hz"].read_only and d["subject.mass_kg"].read_only
    assert d["model_node.loop_priority"].integer_range[0].to_value == 99


def test_model_node_set_parameters(model):
    node, pc = model
    ok, why = pc.set("gait.speed_m_s", 5.0)
    assert not ok and "out of range" in why and "1.4" in why
    ok, why = pc.set("model_node.load", "moon")
    assert not ok and "must be one of suspended, ground, ground_paper" in why
    ok, why = pc.set("model_node.assist_ratio", 1.5)
    assert not ok and why
    ok, why = pc.set("gait.speed_m_s", 2)          # an integer for a double
    assert not ok and "type" in why
    ok, why = pc.set("model_node.publish_rate_hz", 10.0)
    assert not ok and "read-only" in why
    assert pc.get("gait.speed_m_s") == 1.0 and pc.get("model_node.load") == "ground"
    assert pc.set("gait.speed_m_s", 0.8) == (True, "")
    assert pc.set("model_node.assist_ratio", 0.5) == (True, "")
    assert pc.set("model_node.load", "suspended") == (True, "")
    assert pc.get("gait.speed_m_s") == 0.8
    # handed to the walk (applied at its next stride boundary)
    assert (node.walk._pending_speed, node.walk._pending_assist, node.walk._pending_load) == (0.8, 0.5, "suspended")


# ---------------------------------------------------------------------------------------------- the control process

@pytest.fixture(scope="module")
def control(ros, tmp_path_factory):
    proc, log = start(CONTROL, tmp_path_factory.mktemp("control"), "control_process")
    yield ros
    stop(proc, log)


def test_can_driver_parameters(control):
    _, client, ex = control
    pc = ParameterClient(client, ex, "can_driver")
    d = check_descriptors(pc, ["sync_period_s", "realtime.priority", "modules.node_ids", "emulate_modules", "inject",
                               "stale_command_s", "autostart"])
    assert d["realtime.priority"].integer_range[0].to_value == 99 and d["mode"].additional_constraints == \
        "one of CSP, CST"
    assert all(x.read_only for n, x in d.items() if n != "inject")
    ok, why = pc.set("sync_period_s", 0.001)
    assert not ok and "read-only" in why
    ok, why = pc.set("realtime.priority", 500)
    assert not ok and why
    ok, why = pc.set("inject", "left_hip_motor:boom")
    assert not ok and "unknown fault 'boom'" in why
    # unconfigured (no autostart): the emulated modules power up at configure
    ok, why = pc.set("inject", "left_hip_motor:overtemperature")
    assert not ok and "no emulated modules running" in why
    configure = ParameterClient(client, ex, "can_driver")._call(
        ChangeState, "change_state", ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
    assert configure.success
    ok, why = pc.set("inject", "nobody:overcurrent")
    assert not ok and "not emulated here" in why
    assert pc.set("inject", "left_hip_motor:overtemperature") == (True, "")


def test_controller_parameters(control):
    _, client, ex = control
    pc = ParameterClient(client, ex, "controller")
    d = check_descriptors(pc, ["kp_Nm_per_rad", "reference_timeout_s", "joint_ranges_deg.knee_motion",
                               "knee_linkage.l_AF_m"])
    assert "rate_hz" not in d and all(x.read_only for x in d.values())
    assert list(pc.get("joint_ranges_deg.knee_motion")) == model_params.load()["joint_ranges_deg"]["knee_motion"]
    assert d["kp_Nm_per_rad"].additional_constraints.startswith("each >= 0 N m/rad; 4 entries")
    ok, why = pc.set("kp_Nm_per_rad", [1.0, 2.0])
    assert not ok and "read-only" in why
    ok, why = pc.set("joint_ranges_deg.knee_motion", [-120.0, 0.0])
    assert not ok and "read-only" in why


# ---------------------------------------------------------------------------------------------- module emulator, recorder

def test_module_emulator_parameters(ros, tmp_path):
    _, client, ex = ros
    proc, log = start(EMULATOR, tmp_path, "module_emulator")
    try:
        pc = ParameterClient(client, ex, "module_emulator")
        d = check_descriptors(pc, ["seed", "faults", "inject", "bus_index", "sync_period_s"])
        assert not d["inject"].read_only and d["seed"].read_only
        ok, why = pc.set("seed", 3)
        assert not ok and "read-only" in why
        ok, why = pc.set("inject", "left_knee_motor")
        assert not ok and "expected 'module:kind'" in why
        assert pc.set("inject", "left_knee_motor:overcurrent") == (True, "")
    finally:
        stop(proc, log)


def test_recorder_parameters(ros, tmp_path):
    _, client, ex = ros
    proc, log = start([str(BIN / "recorder"), "--ros-args", "-p", f"output:={tmp_path / 'bag'}"], tmp_path, "recorder")
    try:
        pc = ParameterClient(client, ex, "recorder")
        d = check_descriptors(pc, ["output", "topics", "flush_period_s", "max_bag_size", "next_bag"])
        assert [n for n, x in d.items() if not x.read_only] == ["next_bag"]   # the name ~/start gives a bag
        assert d["flush_period_s"].floating_point_range[0].from_value == 0.0
        ok, why = pc.set("flush_period_s", 0.2)
        assert not ok and "read-only" in why
        assert pc.set("next_bag", "walk_042") == (True, "")
        ok, why = pc.set("next_bag", "../elsewhere")
        assert not ok and "letters, digits" in why
    finally:
        stop(proc, log)


# ---------------------------------------------------------------------------------------------- start-up refusals

@pytest.mark.parametrize("argv,line", [
    ([str(BIN / "model_node"), "--ros-args", "-p", "gait.speed_m_s:=5.0"],
     "model_node: parameter gait.speed_m_s:=5.0 (from -p) refused: must be within [0.49, 1.4] m/s"),
    ([str(BIN / "model_node"), "--ros-args", "-p", "model_node.load:=moon"],
     "model_node: parameter model_node.load:='moon' (from -p) refused: must be one of suspended, ground, ground_paper"),
    ([str(BIN / "model_node"), "--ros-args", "-p", "gait.speed_m_s:=1"],
     "model_node: parameter gait.speed_m_s:=1 (from -p) refused: must be a double"),
    ([*CONTROL, "-p", "sync_period_s:=0.0"], "can_driver: parameter sync_period_s:=0.0 (from -p) refused: must be > 0 s"),
    ([*CONTROL, "-p", "realtime.priority:=200"], "can_driver: parameter realtime.priority:=200 (from -p) refused: must be "
                                                 "within [0, 99]"),
    ([*CONTROL, "-p", "kp_Nm_per_rad:=[100.0, 60.0, -1.0, 60.0]"],
     "controller: parameter kp_Nm_per_rad:=[100.0, 60.0, -1.0, 60.0] (from -p) refused: entry 2 (-1.0) must be >= 0 N m/rad"),
    ([*EMULATOR, "-p", "faults:=['left_knee_motor:melt:1.0']"],
     "module_emulator: parameter faults:=['left_knee_motor:melt:1.0'] (from -p) refused: fault 'left_knee_motor:melt:1.0'"),
    ([str(BIN / "recorder"), "--ros-args", "-p", "flush_period_s:=-1.0"],
     "recorder: parameter flush_period_s:=-1.0 (from -p) refused: must be > 0 s"),
    ([*EMULATOR, "-p", "faults:=[left_knee_motor:melt:1.0]"],   # not YAML: rcl refuses the command line
     "module_emulator: failed to initialize rcl: Couldn't parse parameter override rule"),
    # a name no node of the process has: rclpy would ignore it and the node run with its default
    ([str(BIN / "model_node"), "--ros-args", "-p", "speed_m_s:=5.0"],
     "model_node: no parameter speed_m_s (did you mean gait.speed_m_s?) in model_node"),
    ([*CONTROL, "-p", "feedback_timout_s:=0.5"],
     "control_process: no parameter feedback_timout_s (did you mean feedback_timeout_s?) in can_driver, controller"),
    ([str(BIN / "recorder"), "--ros-args", "-p", "outptu:=somewhere"],
     "recorder: no parameter outptu (did you mean output?) in recorder"),
    ([str(BIN / "recorder"), "--ros-args", "-p", "output:=/proc/exo/bag"],   # not writable, even for root
     "recorder: cannot create the bag directory /proc/exo/bag: No such file or directory: give an output on a "
     "writable disk"),
], ids=["model-range", "model-choice", "model-type", "driver-positive", "driver-realtime", "controller-list",
        "emulator-fault", "recorder", "not-yaml", "model-unknown", "composed-unknown", "recorder-unknown", "recorder-output"])
def test_bad_start_value_one_line_no_traceback(argv, line, tmp_path, fault_record):
    r = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode != 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    # the one line; anything else on stderr is log lines ([INFO] of a node built before, the control
    # process's driver; [ERROR] of rcl on a command line it cannot parse)
    mine = [ln for ln in r.stderr.splitlines() if not ln.startswith(("[INFO]", "[ERROR]"))]
    assert len(mine) == 1 and mine[0].startswith(line), r.stderr
    given = " ".join(a for a in argv[1:] if a != "-p" and a not in CONTROL and a not in EMULATOR)
    fault_record("configuration", f"{Path(argv[0]).name} started with {given}", "the command line",
                 f"refused in one line, exit {r.returncode}, no traceback", line=mine[0][:120])


# ---------------------------------------------------------------------------------------------- bad files, bus untouched

def _file(tmp_path, name: str, params: dict) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


def _eds_6044_as_int32(tmp_path) -> Path:
    """The package's EDS with 0x6044 an INTEGER32: TPDO1 then needs 80 bits."""
    from exo_can_driver import config
    text = config.config_path("exo_module.eds").read_text()
    head = text.index("[6044]")
    at = text.index("DataType=0x0003", head)
    path = tmp_path / "vendor.eds"
    path.write_text(text[:at] + "DataType=0x0004" + text[at + len("DataType=0x0003"):])
    return path


def _drive_profile(tmp_path, eds: Path) -> Path:
    """The exo module's drive profile on the EDS at ``eds``."""
    from exo_can_driver import config
    text = (config.config_path("drives") / "exo_module.yaml").read_text()
    path = tmp_path / "vendor_drive.yaml"
    path.write_text("\n".join(f"eds_file: {eds}" if ln.startswith("eds_file:") else ln for ln in text.splitlines()))
    return path


@pytest.mark.parametrize("case", ["exo_control.yaml", "exo_model.yaml", "eds", "can_driver.yaml"])
def test_a_bad_file_is_refused_before_the_bus(case, tmp_path, fault_record):
    """The control process with autostart: a bad parameter file or EDS ends it with one line naming
    file, key and value, and not one frame went on the bus (the driver's CAN log never opened)."""
    if case == "exo_control.yaml":
        args = ["--params-file", str(_file(tmp_path, case, {"kp_Nm_per_rad": [100.0, -5.0, 100.0, 100.0]}))]
        line = (f"controller: parameter kp_Nm_per_rad:=[100.0, -5.0, 100.0, 100.0] (from --params-file "
                f"{tmp_path}/exo_control.yaml) refused: entry 1 (-5.0) must be >= 0 N m/rad")
    elif case == "exo_model.yaml":
        args = ["--params-file", str(_file(tmp_path, case, {"knee_linkage": {"l_AF_m": 0.01}}))]
        line = "controller: knee_linkage (l_AB_m=0.2, l_BC_m=0.035, l_CD_m=0.015, l_DE_m=-0.025, l_AF_m=0.01, "
    elif case == "eds":
        prof = _drive_profile(tmp_path, _eds_6044_as_int32(tmp_path))
        args = ["-p", f"modules.profile:=[{prof},{prof},{prof},{prof}]"]
        line = "can_driver: vendor.eds: TPDO1 maps 0x6041 (16) + 0x6064 (32) + 0x6044 (32) = 80 bits, refused"
    else:   # a module missing: the right knee's left out of every list
        from exo_can_driver import config
        modules = {k: v[:3] if isinstance(v, list) else v for k, v in config.raw()["modules"].items()}
        args = ["--params-file", str(_file(tmp_path, case, {"modules": modules}))]
        line = "controller: the CAN driver has no modules ['right_knee_motor']"
    log = tmp_path / "can.log"
    r = subprocess.run([*CONTROL, "-p", "autostart:=true", "-p", f"can_log:={log}", *args], env=ENV,
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    mine = [ln for ln in r.stderr.splitlines() if not ln.startswith(("[INFO]", "[ERROR]"))]
    assert len(mine) == 1 and mine[0].startswith(line), r.stderr
    assert not log.exists() or not log.read_text().strip(), log.read_text()
    fault_record("configuration", {"exo_control.yaml": "exo_control.yaml with a negative gain",
                                   "exo_model.yaml": "exo_model.yaml with a knee crank too short to close the loop",
                                   "eds": "an EDS whose TPDO1 maps 80 bits",
                                   "can_driver.yaml": "can_driver.yaml without the right knee's module"}[case],
                 " ".join(re.sub(r"/\S*/", "", a) for a in args),   # the files by name
                 "the control process (autostart) refuses it in one line before any frame "
                 "is sent", line=mine[0][:120], frames_sent=0)
