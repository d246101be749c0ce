"""monitor_relay.MonitorRelay: every record becomes one JointState per block, in order, from a
process of its own; a stopped relay never holds up the writer, and loses (and counts) only what
the ring could not hold; the relay goes with its owner, killed or closed."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from exo_common.monitor_relay import MonitorRelay
from exo_common.polling import poll_until
from exo_common.stamps import stamp_s

DOMAIN = 170 + os.getpid() % 30   # the graph tests use 10..100, the lifecycle test 200..229 (DDS: <= 232)
NS = "/relay_test"
BLOCKS = [(f"{NS}/a", ["x", "y"]), (f"{NS}/b", ["z"])]


@pytest.fixture
def ros(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN))   # the killed owner's relay takes it from there
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node("relay_listener", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got = {topic: [] for topic, _ in BLOCKS}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for topic in got:
        node.create_subscription(JointState, topic, got[topic].append, qos)
    yield node, ex, got
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def put(relay, k):
    """Record k: stamps k s, values from k."""
    a, b = relay.blocks_views
    a.fill(float(k), [k, k + 0.5], [-k, 0.0], [1.0, 2.0])
    b.fill(float(k), [k / 10], [0.0], [3.0])
    relay.publish()


def spin_until(ex, pred, timeout):
    end = time.monotonic() + timeout
    while not pred() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    return pred()


def warm_up(relay, ex, got):
    """Records until both topics deliver (discovery), then the received ones forgotten."""
    k = 0
    end = time.monotonic() + 30
    while not all(got.values()) and time.monotonic() < end:
        put(relay, k)
        k += 1
        ex.spin_once(timeout_sec=0.02)
    assert all(got.values()), "the relay's topics never arrived"
    last = float(k - 1)
    assert spin_until(ex, lambda: all(v and stamp_s(v[-1].header) == last for v in got.values()), 10)
    for v in got.values():
        v.clear()


def test_every_record_in_order_one_message_per_block(ros):
    node, ex, got = ros
    relay = MonitorRelay("drv_monitor", NS, BLOCKS, slots=2000, domain_id=DOMAIN).start()
    try:
        warm_up(relay, ex, got)
        assert poll_until(lambda: ("drv_monitor", NS) in node.get_node_names_and_namespaces(), 10, step_s=0.1)
        for k in range(1000, 1500):
            put(relay, k)
        assert spin_until(ex, lambda: all(len(v) >= 500 for v in got.values()), 20), {t: len(v) for t, v in got.items()}
        a, b = got[BLOCKS[0][0]], got[BLOCKS[1][0]]
        assert [stamp_s(m.header) for m in a] == list(range(1000, 1500))
        assert [stamp_s(m.header) for m in b] == list(range(1000, 1500))
        assert list(a[7].name) == ["x", "y"] and list(b[7].name) == ["z"]
        assert np.allclose(a[7].position, [1007, 1007.5]) and np.allclose(a[7].velocity, [-1007, 0])
        assert np.allclose(a[7].effort, [1, 2]) and np.allclose(b[7].position, [100.7])
        assert relay.dropped == 0
        pid = relay.proc.pid
    finally:
        relay.close()
    assert relay.proc is None and _gone(pid)


def test_up_once_its_publishers_exist(ros):
    """``up`` (what the driver's autostart waits for) comes once the relay has made its publishers:
    from then on its records reach a subscriber (once DDS has matched them)."""
    node, ex, got = ros
    relay = MonitorRelay("drv_monitor", NS, BLOCKS, slots=100, domain_id=DOMAIN).start()
    try:
        assert poll_until(lambda: relay.up, 20, step_s=0.01), "the relay never said it was up"
        assert relay.up and relay.alive
        assert spin_until(ex, lambda: put(relay, 7) or all(v and stamp_s(v[-1].header) == 7 for v in got.values()),
                          10)
    finally:
        relay.close()


def test_a_stopped_relay_loses_only_what_the_ring_cannot_hold(ros):
    _, ex, got = ros
    relay = MonitorRelay("drv_monitor", NS, BLOCKS, slots=50).start()
    try:
        warm_up(relay, ex, got)
        os.kill(relay.proc.pid, signal.SIGSTOP)
        for k in range(2000, 2200):   # the writer goes on: 200 records into 50 slots
            put(relay, k)
        assert relay.behind == 200
        os.kill(relay.proc.pid, signal.SIGCONT)
        assert spin_until(ex, lambda: relay.behind == 0 and len(got[BLOCKS[0][0]]) >= 49, 10)
        assert relay.dropped == 200 - 49   # the newest slots - 1 kept
        assert [stamp_s(m.header) for m in got[BLOCKS[0][0]]] == list(range(2151, 2200))
    finally:
        relay.close()


def _gone(pid) -> bool:
    """Ended (or a zombie nobody reaps in this container)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            return "State:\tZ" in f.read()
    except FileNotFoundError:
        return True


def test_the_relay_goes_with_a_killed_owner(ros):
    owner = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from exo_common.monitor_relay import MonitorRelay; "
        f"r = MonitorRelay('drv_monitor', '{NS}', [('{NS}/a', ['x'])], slots=10).start(); "
        "print(r.proc.pid, flush=True); time.sleep(60)")], stdout=subprocess.PIPE, text=True)
    relay_pid = int(owner.stdout.readline())
    assert not _gone(relay_pid)
    owner.kill()
    owner.wait()
    assert poll_until(lambda: _gone(relay_pid), 10, step_s=0.05), "the relay outlived its owner"
