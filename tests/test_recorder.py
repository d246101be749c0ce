"""The recorder on a real graph run: the bag it writes (rosbags, MCAP) is read back with a
different reader -- mcap's own reader with its ROS 2 decoder -- and compared, message by message,
with what a probe received from the same publishers."""
import os
import signal
import subprocess
import time

import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from exo_bringup.bringup import BIN, Graph, node_commands, ros_env
from exo_bringup.demo import Collector, stamp_s

JOINTS = ["left_hip", "left_knee", "right_hip", "right_knee"]
RATE_HZ = 500.0 if (os.cpu_count() or 1) >= 4 else 250.0   # as tests/test_walk_graph.py


def read_bag(bag):
    out = {}
    with open(bag / f"{bag.name}.mcap", "rb") as fh:
        for schema, channel, message, decoded in make_reader(fh, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


def test_bag_holds_every_message_as_published(tmp_path):
    env = ros_env(domain=20 + os.getpid() % 30)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    bag = tmp_path / "bag"
    graph = Graph(node_commands("virtual", 0.8, rate_hz=RATE_HZ), env, tmp_path / "logs")
    import rclpy
    rclpy.init()
    probe = Collector(JOINTS, "bag_probe")
    rec_log = open(tmp_path / "recorder.log", "w")
    rec = subprocess.Popen([str(BIN / "recorder"), "--ros-args", "-p", f"output:={bag}"], env=env,
                           stdout=rec_log, stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and probe.received("ms") < 500:
            time.sleep(0.1)
        time.sleep(4.0)
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=30) == 0, (tmp_path / "recorder.log").read_text()
        time.sleep(0.5)
    finally:
        if rec.poll() is None:
            rec.kill()
        probe.close()
        rclpy.shutdown()
        graph.stop()
        rec_log.close()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in meta["topics_with_message_count"]}
    assert types["/exo/motor_states"] == "sensor_msgs/msg/JointState"
    assert types["/exo/reference"] == "trajectory_msgs/msg/JointTrajectory"
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in meta["topics_with_message_count"]}
    assert qos["/exo/motor_states"], "offered QoS of the driver's publisher not stored"
    msgs = read_bag(bag)
    for topic, key in (("/exo/motor_states", "ms"), ("/exo/reference", "ref"), ("/exo/motor_commands", "cmd")):
        got = msgs[topic]
        assert len(got) > 400, (topic, len(got))
        stamps = [stamp_s(m.header) for _, _, m in got]
        # what the probe received over the bag's span (both subscribed well before and stopped after)
        seen = {stamp_s(m.header): m for _, m in probe.messages(key)}
        window = [s for s in seen if stamps[0] <= s <= stamps[-1]]
        missing = set(window) - set(stamps)
        assert not missing, (topic, len(missing), "messages published but missing from the bag")
        if key == "cmd":
            continue   # commands share the stamp of the motor states they used: not a unique key
        # the two subscribers discover the publishers independently: compare over the probe's span
        both = [g for g in got if min(seen) <= stamp_s(g[2].header) <= max(seen)]
        assert len(both) > 400, (topic, len(both))
        for _, log_time, m in both[:: max(1, len(both) // 50)]:
            ref = seen[stamp_s(m.header)]
            if key == "ref":
                assert list(m.points[0].positions) == list(ref.points[0].positions)
                assert list(m.points[0].effort) == list(ref.points[0].effort)
            else:
                assert list(m.name) == list(ref.name)
                assert list(m.position) == list(ref.position) and list(m.effort) == list(ref.effort)
            assert abs(log_time * 1e-9 - stamp_s(m.header)) < 1.0   # receive time in ns since the epoch
    report = (bag / "exo_recording.json").read_text()
    assert '"received"' in report
