"""Fault injection on the full graph walking (model; the control process: driver and controller,
with the emulated modules on python-can's virtual bus; recorder), checked on the wire: the modules' own torques in
/exo/motor_states, the controller's state in /diagnostics, the driver's module statuses, the bag.
Each fault ends with /exo/recover (where recovery is possible) and the graph walking again, without
a process restarted; each writes a row of docs/faults.md (tests/conftest.py's fault_record).
Faults that need the emulated modules outside the control process (it stopped or killed, CAN
traffic) are in tests/hil/test_faults_hil.py."""
import contextlib
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_bringup.bringup import BIN, ros_env
from exo_can_driver import config as can_config
from exo_common import contract
from exo_common.param_file import flatten
from exo_model import params as model_params
import can_wire
from rig import JOINTS, MOTORS, PROFILE, RATE_HZ, TRACKING_RMS_DEG, stamp_s, wait, walking_graph, zero_torque_after

# The graph's timeouts on this VM (the simulation graph profile, exo_common.profile, over the
# parameter file): the reference chunks' horizon (a gap longer than it faults the controller), 0.4 s.
REFERENCE_TIMEOUT_S = {**flatten(model_params.load()), **PROFILE.parameters("model_node")}["model_node.horizon_s"]
TOLERANCE_S = 0.5          # this VM stalls whole processes for up to ~0.3 s now and then (measured)
# After a recovery the torque ramps in over soft_start_s (0.5 s) and takes up a leg that hung during
# the fault: how far it hung depends on the gait phase. Measured over 0.5 s windows after 12
# recoveries: up to 30 deg RMS in the first, mostly < 6 deg from 1.0-1.5 s on -- but this 2-core VM
# drops a leg now and then (commands expire in 2-8 % of module-cycles of a plain walk at 250 Hz,
# measured) and one recovery showed 9-16 deg windows from 1.5 to 4.5 s. A recovery is judged by
# the walk coming back: a 2 s window under the walk's own tracking bound within RECOVERED_WITHIN_S;
# the time until that window ends goes in docs/faults.md.
TRACKING_WINDOW_S, RECOVERED_WITHIN_S = 2.0, 8.0
FREEZES, FREEZE_S = 10, 0.3   # the short version of benchmarks/control_cycle.py's 50 x 0.3 s per process
MODULE_MAX_NM = np.array([m.max_torque_Nm for m in can_config.load().modules])   # in MOTORS order


@pytest.fixture(scope="module")
def graph_walking(tmp_path_factory):
    d = tmp_path_factory.mktemp("faults")
    with walking_graph(d / "logs", 30 + os.getpid() % 30, record_to=d / "bag", can_log=d / "can.log") as (graph, p):
        yield graph, p, d / "bag"


@pytest.fixture
def walk(graph_walking):
    """Each fault starts from WALKING: a test that failed before its recovery is not passed on."""
    _, p, _ = graph_walking
    if p.controller() != "WALKING":
        p.call(Trigger, contract.RECOVER, Trigger.Request())
        wait(lambda: p.controller() == "WALKING", 10, "WALKING before the next fault")
    return graph_walking


def recover(p) -> float:
    """/exo/recover; seconds until the controller is WALKING again."""
    t0 = time.monotonic()
    r = p.call(Trigger, contract.RECOVER, Trigger.Request())
    assert r.success, r.message
    try:
        wait(lambda: p.controller() == "WALKING", 5, "WALKING after /exo/recover")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; /exo/recover said: {r.message}; controller now: {controller_message(p)}") from None
    return time.monotonic() - t0


def rms_between(p, t0: float, t1: float) -> np.ndarray:
    """Per-joint RMS (deg) of the measured joints against the model's reference, stamps in [t0, t1]."""
    ref = p.reference_since(t0 - 0.5)
    js = [r for r in p.since("js", t0, lambda m: list(m.position)) if r[0] <= t1]
    ref_t, ref_q = np.array([r[0] for r in ref]), np.array([r[1] for r in ref])
    t, q = np.array([r[0] for r in js]), np.array([r[1] for r in js])
    err = q - np.stack([np.interp(t, ref_t, ref_q[:, i]) for i in range(4)], axis=1)
    return np.rad2deg(np.sqrt(np.mean(err ** 2, axis=0)))


def walking_again(p) -> dict:
    """After a recovery: seconds until the last TRACKING_WINDOW_S track under the walk's bound
    (asserted within RECOVERED_WITHIN_S), with that window's worst joint."""
    t0 = time.time()
    while True:
        time.sleep(0.5)
        now = time.time()
        if now - t0 < TRACKING_WINDOW_S:
            continue
        rms = rms_between(p, now - TRACKING_WINDOW_S, now)
        if np.all(rms < TRACKING_RMS_DEG):
            return {"tracking_back_s": f"{now - t0:.1f}", "rms_then_deg": f"{rms.max():.1f}"}
        assert now - t0 < RECOVERED_WITHIN_S, (
            f"no {TRACKING_WINDOW_S} s window under {TRACKING_RMS_DEG} deg RMS within {RECOVERED_WITHIN_S} s "
            "of the recovery; the last", dict(zip(JOINTS, rms.round(1))))


def controller_message(p):
    return p.diag[contract.CONTROLLER_STATUS].message


def ref_msg(positions, names=JOINTS):
    pt = JointTrajectoryPoint(positions=positions, velocities=[0.0] * len(positions), effort=[0.0] * len(positions))
    return JointTrajectory(joint_names=names, points=[pt])


def cmd_msg(names, effort, age_s=0.0):
    m = JointState(name=names, position=[0.0] * len(names), velocity=[0.0] * len(names), effort=effort)
    t = time.time() - age_s
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    return m


def rejected(p) -> int:
    return int(p.value(contract.driver_bus_status("exo"), "commands_rejected") or 0)


def controller_value(p, key):
    return p.value(contract.CONTROLLER_STATUS, key)


def foreign_refused(p) -> int:
    return int(controller_value(p, "foreign_references") or 0)


# -------------------------------------------------------------------- 1. bad input, graph integrity
@pytest.mark.parametrize("label,positions", [
    ("a well-formed reference", [0.3, -0.5, 0.3, -0.5]), ("NaN", [math.nan, 0.0, 0.0, 0.0]),
    ("inf", [math.inf, 0.0, 0.0, 0.0])])
def test_a_second_reference_publisher_is_refused_and_named(walk, fault_record, label, positions):
    """The controller takes references from the stream of the first one after enable (the model
    node's): a second publisher on /exo/reference -- here this probe, whose publisher existed before
    the enable -- is refused with an ERROR that names it, and the walk goes on (before: a
    well-formed chunk was obeyed, a NaN one faulted the walk)."""
    _, p, _ = walk
    n0, refused0 = len(p.messages("cmd")), foreign_refused(p)
    nonfinite0 = int(controller_value(p, "nonfinite_references"))
    for _ in range(50):
        p.fake_ref.publish(ref_msg(positions))
        time.sleep(0.01)
    wait(lambda: foreign_refused(p) - refused0 >= 50, 3, "the controller to count the 50 refused")
    named = controller_value(p, "foreign_publishers")
    assert "/walk_probe" in named and "/exo/model_node" in named, named
    wait(lambda: p.diag[contract.CONTROLLER_STATUS].level == b"\x02" and "second publisher" in controller_message(p), 3,
         "an ERROR on /diagnostics naming the second publisher")
    hips = np.array([m.position[0] for _, m in p.messages("cmd")[n0:]])
    assert hips.size > 50 and not np.any(np.abs(hips - 0.3) < 1e-9), hips   # never the fake's target
    assert p.controller() == "WALKING", controller_message(p)
    assert int(controller_value(p, "nonfinite_references")) == nonfinite0
    fault_record("graph integrity", f"{label} in /exo/reference from a second publisher", "50 messages from this probe",
                 "refused (not the stream taken at enable), ERROR on /diagnostics naming the publishers, walk goes on",
                 refused=foreign_refused(p) - refused0, commands_meanwhile=hips.size, with_the_fake_target=0,
                 state_after=p.controller())


def test_a_second_model_node_is_refused_and_named(walk, fault_record, tmp_path):
    """A second model node started by mistake in the graph's namespace, walking at another speed:
    its references are refused, the ERROR names it as new since the enable, the walk goes on."""
    graph, p, _ = walk
    refused0 = foreign_refused(p)
    n0 = len(p.messages("cmd"))
    cmd = [str(BIN / "model_node"), "--ros-args", *contract.namespace_remap(), "-p", "model_node.start_walking:=true",
           "-p", "gait.speed_m_s:=1.2", "-p", "model_node.loop_priority:=0"]
    with open(tmp_path / "second_model.log", "w") as log:
        second = subprocess.Popen(cmd, env=ros_env(), stdout=log, stderr=subprocess.STDOUT)   # the graph's domain (walking_graph set it here)
    try:
        wait(lambda: foreign_refused(p) - refused0 >= 100, 30, "the second model node's references refused")
        named = controller_value(p, "foreign_publishers")
        assert "/exo/model_node" in named and "new since enable" in named, named
        assert p.controller() == "WALKING", controller_message(p)
    finally:
        # stopped as a person stops it (Ctrl-C). A SIGKILLed DDS peer can stall the other processes'
        # publishing for ~1.3 s (docs/known-issues.md), past this VM's 0.4 s reference horizon
        second.send_signal(signal.SIGINT)
        try:
            second.wait(10)
        except subprocess.TimeoutExpired:
            second.kill()
            second.wait(10)
    tracking = walking_again(p)
    fault_record("graph integrity", "a second model node started by mistake (1.2 m/s)", "model_node in the graph's namespace",
                 "its references refused, ERROR naming it new since enable, walk goes on", refused=foreign_refused(p) - refused0,
                 commands_meanwhile=len(p.messages("cmd")) - n0, **tracking)


def test_every_process_discovers_this_computer_only(walk, fault_record):
    """The bring-up limits discovery to this computer (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST): a
    process elsewhere on the network cannot join the graph (docs/architecture.md: the graph's threat)."""
    graph, _, _ = walk
    ranges = {}
    for name, (proc, _) in graph.procs.items():
        env = dict(kv.split("=", 1) for kv in Path(f"/proc/{proc.pid}/environ").read_text().split("\0") if "=" in kv)
        ranges[name] = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "unset")
    assert set(ranges.values()) == {"LOCALHOST"}, ranges
    fault_record("graph integrity", "a process on another computer of the network", "the graph's environment",
                 "no discovery beyond this computer (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in every process)",
                 processes=len(ranges))


def test_motor_commands_from_outside_reach_nothing(walk, fault_record):
    """The controller's update runs in the CAN driver's cycle (the control process): a second
    publisher on /exo/motor_commands -- a monitoring topic there -- has no subscriber in the control
    process and moves no module. (The driver alone, with its /exo/motor_commands input, rejects bad
    commands: tests/hil and exo_can_driver's tests.)"""
    _, p, _ = walk
    subs = {i.node_name for i in p.node.get_subscriptions_info_by_topic(contract.resolve(contract.MOTOR_COMMANDS))}
    assert not subs & {"can_driver", "can_driver_io", "controller", "controller_io"}, subs
    t0 = time.time()
    for _ in range(20):
        p.fake_cmd.publish(cmd_msg(MOTORS, [math.nan, 80.0, -80.0, 170.0]))
        time.sleep(0.01)
    time.sleep(0.3)
    torques = np.array([e for _, e in p.module_torques_since(t0)])
    assert np.all(np.isfinite(torques)) and np.all(np.abs(torques) <= MODULE_MAX_NM), np.abs(torques).max(axis=0)
    assert rejected(p) == 0   # nothing of them was even looked at
    assert p.controller() == "WALKING", controller_message(p)
    fault_record("bad input", "/exo/motor_commands from a second publisher (NaN, 80-170 N m)",
                 "20 messages", "no subscriber in the control process: nothing sent, walk goes on",
                 subscribers=",".join(sorted(subs)) or "none", max_module_torque_Nm=f"{np.abs(torques).max():.1f}")


@pytest.mark.parametrize("label,names,positions", [
    ("wrong joint names", ["hip", "knee", "ankle", "toe"], [0.3, -0.5, 0.3, -0.5]),
    ("3 positions for 4 joints", JOINTS[:3], [0.3, -0.5, 0.3])])
def test_malformed_references_are_ignored(walk, fault_record, label, names, positions):
    _, p, _ = walk
    n0 = len(p.messages("cmd"))
    for _ in range(50):
        p.fake_ref.publish(ref_msg(positions, names))
        time.sleep(0.01)
    time.sleep(0.2)
    # the controller went on commanding from the model's references: no position target of the
    # burst is the fake's (hips: motor = joint; the model's hip passes 0.3 rad within 1e-9 by chance
    # with a probability of ~2e-6 per crossing)
    hips = np.array([m.position[0] for _, m in p.messages("cmd")[n0:]])
    assert hips.size > 50, hips.size
    assert not np.any(np.abs(hips - positions[0]) < 1e-9), hips
    assert p.controller() == "WALKING", controller_message(p)
    fault_record("bad input", f"/exo/reference with {label}", "50 messages from a second publisher",
                 "refused (a second publisher, then malformed); the model's references are used, walk goes on",
                 commands_meanwhile=hips.size, with_the_fake_target=0)


# -------------------------------------------------------------------- 2. stale streams
@contextlib.contextmanager
def frozen(proc):
    """The process stopped (SIGSTOP) while inside, continued (SIGCONT) on the way out."""
    proc.send_signal(signal.SIGSTOP)
    try:
        yield
    finally:
        proc.send_signal(signal.SIGCONT)


def test_model_node_stopped(walk, fault_record):
    graph, p, _ = walk
    t0 = time.time()
    with frozen(graph.procs["model_node"][0]):
        wait(lambda: p.controller() == "FAULT", REFERENCE_TIMEOUT_S + 3, "FAULT on a stale reference")
        t_fault = time.time() - t0
        assert "reference stream stale" in controller_message(p)
        dt = zero_torque_after(p, t0)
    assert dt < REFERENCE_TIMEOUT_S + 0.1 + TOLERANCE_S, dt
    time.sleep(0.5)
    back = recover(p)
    fault_record("stale stream", "model node frozen (SIGSTOP), then SIGCONT", "kill -STOP model_node",
                 f"controller FAULT 'reference stream stale' (timeout {REFERENCE_TIMEOUT_S} s), zero torque; "
                 "/exo/recover -> WALKING", fault_s=f"{t_fault:.3f}", zero_torque_s=f"{dt:.3f}",
                 walking_again_s=f"{back:.2f}")


def test_frozen_processes_do_not_delay_sync(walk, fault_record):
    """The bus cycle hands its monitoring to the relay process through shared memory: the
    recorder, the model node and exo-monitor stopped for 0.3 s (SIGSTOP), in turn. Judged on the
    driver's CAN log (tests/can_wire.py, decoded from the log alone): over the freezes as over the
    seconds before them, no period under 80 % of nominal (a stall is never made up with a burst),
    no period held up by a freeze (none as long as half a freeze), and the walk goes on. (With the
    publisher thread in the control process: 1 period of ~0.3 s in 30 freezes of a clean-clone
    run, 1 in 150 in benchmarks/control_cycle.py.)"""
    graph, p, bag = walk
    log = bag.parent / "can.log"
    monitor = subprocess.Popen([str(BIN / "exo-monitor")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)   # exo-monitor subscribed
        t_base = time.time()
        time.sleep(4.0)
        t0 = time.time()
        procs = {"recorder": graph.procs["recorder"][0], "model_node": graph.procs["model_node"][0],
                 "exo-monitor": monitor}
        for _ in range(FREEZES):
            for proc in procs.values():
                with frozen(proc):
                    time.sleep(FREEZE_S)
                time.sleep(0.2)
        t1 = time.time()
    finally:
        monitor.terminate()
        monitor.wait(5)
    time.sleep(1.0)   # the log's writer keeps a short reorder window
    frames = can_wire.read_log(log)
    nominal = 1.0 / RATE_HZ
    syncs = sorted(f.t for f in frames if f.can_id == can_wire.SYNC and t0 <= f.t <= t1)
    base = next(iter(can_wire.sync_periods(frames, nominal, (t_base, t0)).values()))
    during = next(iter(can_wire.sync_periods(frames, nominal, (t0, t1)).values()))
    assert during["n"] > 0.5 * (t1 - t0) * RATE_HZ, during
    assert base["under_80"] == 0 and during["under_80"] == 0, (base, during)
    held = sum(1 for a, b in zip(syncs, syncs[1:]) if b - a > 0.5 * FREEZE_S)
    assert held == 0, (held, during)
    assert p.controller() == "WALKING", controller_message(p)
    fault_record("stale stream", f"recorder, model node and exo-monitor frozen (SIGSTOP {FREEZE_S} s), "
                 f"{FREEZES} times each", "kill -STOP / -CONT in turn", "SYNC on the CAN log: none under 80 %, "
                 "none held up by a freeze; walk goes on",
                 held_up_periods=held,
                 sync_max_ms=f"{during['max_ms']:.1f}", over_150_pct=f"{100 * during['over_150_frac']:.2f}",
                 over_150_pct_before=f"{100 * base['over_150_frac']:.2f}", periods=during["n"])


# -------------------------------------------------------------------- 3. module faults
def inject(p, module, kind):
    p.set_parameter(contract.CAN_DRIVER, "inject", f"{module}:{kind}")


def module_status(p, module):
    return p.diag[contract.driver_status(module)]


@pytest.mark.parametrize("kind,code", [("overcurrent", "0x2310"), ("statusword_fault", "0x5530"),
                                       ("overtemperature", "0x4310"), ("reboot", "rebooted"),
                                       ("heartbeat_stop", "heartbeat"), ("pdo_silence", "TPDO1")])
def test_module_fault_mid_walk_then_recover(walk, fault_record, kind, code):
    _, p, _ = walk
    module = "right_knee_motor"
    t0 = time.time()
    inject(p, module, kind)
    wait(lambda: p.controller() == "FAULT", 5, f"FAULT on {kind}")
    t_fault = time.time() - t0
    msg = controller_message(p)
    assert "driver fault" in msg and module in msg, msg
    wait(lambda: module_status(p, module).level == b"\x02", 3, "the module's ERROR status")
    assert code in module_status(p, module).message, module_status(p, module).message
    # a module that stopped its TPDOs (or is not operational after its reboot) reports nothing: its last
    # torque stays in /exo/motor_states
    dt = zero_torque_after(p, t0, exclude=(module,) if kind in ("pdo_silence", "reboot") else ())
    note = ""
    if kind in ("heartbeat_stop", "pdo_silence"):
        # a module that stays silent cannot be recovered: /exo/recover says so and nothing moves
        r = p.call(Trigger, contract.RECOVER, Trigger.Request())
        time.sleep(1.5)
        assert p.controller() == "FAULT", (r.message, controller_message(p))
        note = "recover while silent: still FAULT; module power-cycled (reboot), then "
        inject(p, module, "reboot")
        time.sleep(0.5)
    elif kind == "overtemperature":
        # the module trips again while hot (at 80 deg C; walking heats it): recover once it cooled to
        # 77 deg C, 3 K below the trip (60 s time constant: ~9 s from 85 deg C). 79 deg C re-tripped once.
        def temperature():
            return float(p.value(contract.driver_status(module), "temperature_c"))
        # the first status after the fault may be the one published at once with the fault, still
        # with the temperature from before it: wait for the hot reading first (found: recovered
        # straight away and re-tripped, 2 of 3 runs)
        wait(lambda: temperature() >= 80.0, 5, "the module's report of its over-temperature")
        wait(lambda: temperature() < 77.0, 25, "cooling")
        note = "waited for < 77 deg C, then "
    back = recover(p)
    tracking = walking_again(p)
    fault_record("module fault", f"{kind} on {module} mid-walk", f"emulator inject {module}:{kind}",
                 f"driver ERROR naming the module ({code}), controller FAULT, zero torque; {note}/exo/recover "
                 "-> WALKING", fault_s=f"{t_fault:.3f}", zero_torque_s=f"{dt:.3f}", walking_again_s=f"{back:.2f}",
                 **tracking)


# -------------------------------------------------------------------- 5. the recorder killed
def test_recorder_killed_mid_walk(walk, fault_record):
    graph, p, bag = walk
    rec = graph.procs["recorder"][0]
    time.sleep(1.0)
    t_kill = time.time()
    rec.kill()
    rec.wait()
    # niced: on a 2-core machine the recovery's CPU would otherwise starve the walking graph
    r = subprocess.run(["nice", "-n", "19", str(BIN / "exo-bag"), "recover", str(bag)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    log_times, bag_stamps = [], set()
    for f in sorted(bag.glob("bag_*.mcap")):
        with open(f, "rb") as fh:
            for _, _, message, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=[contract.resolve(contract.MOTOR_STATES)]):
                log_times.append(message.log_time * 1e-9)
                bag_stamps.add(stamp_s(m.header))
    last = max(log_times)
    # everything the probe received up to 1 s before the kill is in the bag (the flush period is 0.2 s)
    seen = [stamp_s(m.header) for _, m in p.messages("ms")]
    window = [s for s in seen if min(log_times) + 1.0 < s < t_kill - 1.0]
    missing = [s for s in window if s not in bag_stamps]
    assert not missing, (len(missing), len(window))
    assert p.controller() == "WALKING", controller_message(p)   # the walk does not depend on the recorder
    fault_record("recorder", "recorder killed mid-walk (SIGKILL)", "kill -KILL recorder; exo-bag recover",
                 "bag recovered, every /exo/motor_states message up to the kill there; walk goes on",
                 lost_before_kill_s=f"{t_kill - last:.2f}", checked_messages=len(window))


# -------------------------------------------------------------------- 2'. processes killed (last)
def test_model_node_killed(walk, fault_record):
    """The model node gone for good: the controller faults when the last chunk's horizon has passed,
    zero torque, and stays there (the control process itself going silent is the modules' watchdogs'
    case: tests/hil/test_faults_hil.py)."""
    graph, p, _ = walk
    t0 = time.time()
    graph.procs["model_node"][0].kill()
    wait(lambda: p.controller() == "FAULT", REFERENCE_TIMEOUT_S + 3, "FAULT on the lost reference")
    t_fault = time.time() - t0
    assert "reference stream stale" in controller_message(p)
    dt = zero_torque_after(p, t0)
    assert dt < REFERENCE_TIMEOUT_S + 0.1 + TOLERANCE_S, dt
    time.sleep(1.0)
    assert p.controller() == "FAULT"
    fault_record("stale stream", "model node killed (SIGKILL)", "kill -KILL model_node",
                 "controller FAULT 'reference stream stale' once the last chunk's horizon passed, zero "
                 "torque, stays FAULT", fault_s=f"{t_fault:.3f}", zero_torque_s=f"{dt:.3f}")
