"""Recording and monitoring on a real graph run. The bags the recorder writes (rosbags, MCAP) are
read back with a different reader -- mcap's own reader with its ROS 2 decoder -- and compared, message by message,
with what a probe received from the same publishers: a bag closed by SIGINT, and a split bag
whose recorder was SIGKILLed, recovered with `exo-bag recover`. exo-plot makes its figures and
CSV tables from both (the closed bag's walk_angles.png is kept as docs/walk_angles.png, the
README's picture); exo-monitor shows every node and module of the graph."""
import csv
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from exo_bringup.bringup import BIN, Graph, node_commands, ros_args, ros_env
from exo_bringup.graph_probe import Collector
from exo_common import contract
from exo_common.polling import poll_until
from exo_common.stamps import stamp_s

# exo-monitor --once: how long it listens (s); DDS discovery of the graph's six participants on
# this loaded 2-core VM took longer than 3 s once (the model node's status missing)
MONITOR_WINDOW_S = "6"

JOINTS = list(contract.JOINTS)
from rig import PROFILE, RATE_HZ  # noqa: E402 - the walking graph's profile and rate, one place

DOCS = Path(__file__).resolve().parents[1] / "docs"
# the graph's topics as the bag names them (fully qualified, in the graph's namespace)
REFERENCE, MOTOR_STATES, MOTOR_COMMANDS, JOINT_STATES = (
    contract.resolve(t) for t in (contract.REFERENCE, contract.MOTOR_STATES, contract.MOTOR_COMMANDS,
                                  contract.JOINT_STATES))


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The node graph in its own ROS domain, with a probe subscribed to it."""
    logs = tmp_path_factory.mktemp("graph")
    env = ros_env(domain=20 + os.getpid() % 30)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    g = Graph(node_commands("virtual", 0.8, profile=PROFILE.name, rate_hz=RATE_HZ), env, logs)
    import rclpy
    rclpy.init()
    probe = Collector(JOINTS, "bag_probe")
    poll_until(lambda: probe.received("ms") >= 500, 60, step_s=0.1)   # the tests say what is missing
    yield env, probe
    probe.close()
    rclpy.shutdown()
    g.stop()


def record(env, out, seconds, *params):
    """The recorder for ``seconds`` from when it records the per-cycle topics and the reference:
    it subscribes to each once DDS discovery shows its type, which on this loaded VM took up to 3 s
    (then a 6 s recording held 1.4 s of motor states). Not found in 30 s: the asserts say what is
    missing."""
    path = out.parent / f"{out.name}.log"
    log = open(path, "w")
    rec = subprocess.Popen([str(BIN / "recorder"), *ros_args(), "-p", f"output:={out}", *params], env=env,
                           stdout=log, stderr=subprocess.STDOUT)
    want = [f"recording {t} (" for t in (REFERENCE, MOTOR_STATES, MOTOR_COMMANDS)]
    poll_until(lambda: all(w in path.read_text() for w in want) or rec.poll() is not None, 30, step_s=0.1)
    time.sleep(seconds)
    return rec, log


def read_mcap(files):
    """topic -> [(type name, log time ns, decoded message)] over the storage files, with mcap."""
    out = {}
    for f in files:
        with open(f, "rb") as fh:
            for schema, channel, message, decoded in make_reader(fh, decoder_factories=[DecoderFactory()]) \
                    .iter_decoded_messages():
                out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


def metadata(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def assert_holds_what_was_published(msgs, probe):
    """Every message the probe got within the bag's span is in the bag, with the same content."""
    for topic, key in ((MOTOR_STATES, "ms"), (REFERENCE, "ref"), (MOTOR_COMMANDS, "cmd")):
        got = msgs[topic]
        assert len(got) > (40 if key == "ref" else 400), (topic, len(got))
        stamps = [stamp_s(m.header) for _, _, m in got]
        seen = {stamp_s(m.header): m for _, m in probe.messages(key)}
        window = [s for s in seen if stamps[0] <= s <= stamps[-1]]
        missing = set(window) - set(stamps)
        assert not missing, (topic, len(missing), "messages published but missing from the bag")
        if key == "cmd":
            continue   # commands share the stamp of the motor states they used: not a unique key
        for _, log_time, m in got[:: max(1, len(got) // 50)]:
            ref = seen[stamp_s(m.header)]
            if key == "ref":
                assert list(m.points[0].positions) == list(ref.points[0].positions)
                assert list(m.points[0].effort) == list(ref.points[0].effort)
            else:
                assert list(m.name) == list(ref.name)
                assert list(m.position) == list(ref.position) and list(m.effort) == list(ref.effort)
            assert abs(log_time * 1e-9 - stamp_s(m.header)) < 1.0   # receive time in ns since the epoch


def assert_plots(bag, msgs, out):
    p = subprocess.run([str(BIN / "exo-plot"), str(bag), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    for fig in ("walk_angles.png", "walk_torques.png", "module_speeds.png", "loop_timing.png", "modules.png"):
        assert (out / fig).stat().st_size > 10_000, fig
    with open(out / "csv" / "exo__motor_states.csv") as fh:
        rows = list(csv.DictReader(fh))
    ms = msgs[MOTOR_STATES]
    assert len(rows) == len(ms)
    for row, (_, log_time, m) in list(zip(rows, ms))[::97]:
        assert float(row["t_s"]) == pytest.approx(log_time * 1e-9, abs=1e-6)
        assert float(row["left_knee_motor/position"]) == pytest.approx(m.position[1], abs=1e-12)


def test_monitor_shows_every_node_and_module(graph):
    env, probe = graph
    p = subprocess.run([str(BIN / "exo-monitor"), "--once", MONITOR_WINDOW_S], env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    row = {ln.split()[0]: ln for ln in lines if ln.strip()}
    for name in contract.MOTORS:
        # the module table shows the state and temperature the driver reports (the probe's view of it)
        state = probe.value(contract.driver_status(name), "cia402")
        assert state and row[name].split()[2:2 + len(state.split())] == state.split(), (state, p.stdout)
        temperature = float(row[name].split()[2 + len(state.split())])
        assert temperature == pytest.approx(float(probe.value(contract.driver_status(name), "temperature_c")), abs=0.5)
    assert any(ln.startswith(contract.CONTROLLER_STATUS) for ln in lines), p.stdout
    assert any(ln.startswith(contract.MODEL_STATUS) for ln in lines), p.stdout
    bus = [ln for ln in lines if contract.is_driver_bus_status(ln)]
    assert bus and "frames/s" in bus[0], p.stdout


def test_bag_holds_every_message_as_published(graph, tmp_path):
    env, probe = graph
    bag = tmp_path / "bag"
    rec, log = record(env, bag, 4.0)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout=30) == 0, (tmp_path / "bag.log").read_text()
    log.close()
    time.sleep(0.5)   # the probe keeps receiving past the bag's end
    meta = metadata(bag)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    assert topics[MOTOR_STATES]["type"] == "sensor_msgs/msg/JointState"
    assert topics[REFERENCE]["type"] == "trajectory_msgs/msg/JointTrajectory"
    assert topics[MOTOR_STATES]["offered_qos_profiles"], "offered QoS of the driver's publisher not stored"
    msgs = read_mcap([bag / "bag_0.mcap"])
    assert {t: len(m) for t, m in msgs.items()} == {t["topic_metadata"]["name"]: t["message_count"]
                                                   for t in meta["topics_with_message_count"]}
    assert_holds_what_was_published(msgs, probe)
    assert contract.DIAGNOSTICS in msgs and JOINT_STATES in msgs
    assert_plots(bag, msgs, tmp_path / "plots")
    shutil.copyfile(tmp_path / "plots" / "walk_angles.png", DOCS / "walk_angles.png")   # the README's picture


def test_split_bag_of_a_killed_recorder_is_recovered(graph, tmp_path):
    env, probe = graph
    bag = tmp_path / "killed"
    rec, log = record(env, bag, 4.0, "-p", "max_bag_duration_s:=1.0", "-p", "flush_period_s:=0.2")
    t_kill = time.time()
    rec.kill()
    rec.wait()
    log.close()
    time.sleep(0.5)
    p = subprocess.run([str(BIN / "exo-plot"), str(bag)], capture_output=True, text=True)
    assert p.returncode == 1 and "exo-bag recover" in p.stderr   # tells what to do
    p = subprocess.run([str(BIN / "exo-bag"), "recover", str(bag)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    meta = metadata(bag)
    files = [bag / f for f in meta["relative_file_paths"]]
    assert len(files) >= 3 and all(f.exists() for f in files), meta["relative_file_paths"]
    msgs = read_mcap(files)
    assert sum(len(m) for m in msgs.values()) == meta["message_count"]
    assert_holds_what_was_published(msgs, probe)
    last = max(t for m in msgs.values() for _, t, _ in m) * 1e-9
    # lost: at most the last flush period (0.2 s) before the kill, plus this VM's scheduling
    assert t_kill - last < 1.0, f"recovered bag ends {t_kill - last:.2f} s before the kill"
    assert_plots(bag, msgs, tmp_path / "plots")

