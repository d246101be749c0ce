"""Two graphs in one ROS domain, each in its own namespace (exo_common.contract: relative topic
names, ``-r __ns:=`` per process), do not mix: /exo walks, /rig2 stands, and each graph's
topics are published and subscribed only by its own nodes; the /rig2 controller, enabled, commands
/rig2's standing reference, not /exo's walk; each driver's motor states arrive at its own rate.
Both graphs are the simulated walk's (model; control process with the emulated modules in it), at
a reduced rate: two of them share this machine's cores."""
import os
import time

import numpy as np
import pytest
import rclpy
from std_srvs.srv import SetBool

from exo_bringup.bringup import Graph, node_commands, ros_env
from exo_bringup.graph_probe import Collector
from exo_common import contract
from exo_common.polling import poll_until
from exo_common.stamps import stamp_s

RATE_HZ = 100.0
NAMESPACES = ("exo", "rig2")
WALKING = "exo"      # its model walks from the start; the other one stands
TOPICS = (contract.REFERENCE, contract.GAIT_STATE, contract.MOTOR_COMMANDS, contract.MOTOR_STATES,
          contract.JOINT_STATES)
HIP = contract.MOTORS.index("left_hip_motor")


def wait(pred, timeout, what):
    if not poll_until(pred, timeout, step_s=0.05):
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    logs = tmp_path_factory.mktemp("namespaces")
    env = ros_env(domain=85 + os.getpid() % 10)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    running = []
    rclpy.init()
    probes = {}
    try:
        for ns in NAMESPACES:
            extra = {"model_node": ["-p", f"model_node.start_walking:={str(ns == WALKING).lower()}"]}
            running.append(Graph(node_commands("virtual", 0.8, extra, rate_hz=RATE_HZ, namespace=ns), env, logs / ns))
            probes[ns] = Collector(name="ns_probe", namespace=ns)
        for ns, c in probes.items():
            wait(lambda: c.received("ms") > 50 and c.received("ref") > 20, 60, f"{ns}'s motor states and references")
        yield probes
    finally:
        for c in probes.values():
            c.close()
        rclpy.shutdown()
        for g in running:
            g.stop()
        for f in sorted(logs.glob("*/*.log")):
            print(f"--- {f.relative_to(logs)}\n{f.read_text()[-1500:]}")


def test_each_graphs_topics_have_only_its_own_nodes(graphs):
    node = graphs[NAMESPACES[0]].node
    names = {t for t, _ in node.get_topic_names_and_types()}
    assert not {"/" + t for t in TOPICS} & names, "a node outside the namespaces: " + str(sorted(names))
    for ns in NAMESPACES:
        for topic in TOPICS:
            name = contract.resolve(topic, ns)
            pubs = node.get_publishers_info_by_topic(name)
            subs = node.get_subscriptions_info_by_topic(name)
            assert pubs, f"nobody publishes {name}"
            assert {e.node_namespace for e in pubs + subs} == {"/" + ns}, (name, [(e.node_namespace, e.node_name)
                                                                             for e in pubs + subs])
        controller_inputs = {e.node_name for t in (contract.REFERENCE, contract.GAIT_STATE)
                             for e in node.get_subscriptions_info_by_topic(contract.resolve(t, ns))}
        assert "controller_io" in controller_inputs, controller_inputs


def test_each_controller_follows_its_own_reference(graphs):
    for ns, c in graphs.items():
        end = time.monotonic() + 30
        while True:   # the modules come up in their own time; enable refuses until then
            r = c.call(SetBool, contract.ENABLE, SetBool.Request(data=True))
            if r.success or time.monotonic() > end:
                break
            time.sleep(0.5)
        assert r.success, (ns, r.message)
    time.sleep(4.0)   # the walk past its ramp-in (2 s), the soft start (0.5 s) long over
    t1 = time.time()
    t0 = t1 - 2.0
    hip = {}
    for ns, c in graphs.items():
        assert c.gait_state.walking is (ns == WALKING), (ns, c.gait_state)
        ref = [q[HIP] for t, q in c.ref if t0 <= t <= t1]
        cmd = [m.position[HIP] for _, m in c.messages("cmd") if t0 <= stamp_s(m.header) <= t1]
        states = [m for _, m in c.messages("ms") if t0 <= stamp_s(m.header) <= t1]
        assert len(ref) > 50 and len(cmd) > 0.8 * 2.0 * RATE_HZ, (ns, len(ref), len(cmd))
        # one driver per namespace: its rate, not two drivers' (the probe received everything sent)
        assert len(states) < 1.2 * 2.0 * RATE_HZ, (ns, len(states))
        assert all(list(m.name) == list(contract.MOTORS) for m in states)
        hip[ns] = {k: float(np.rad2deg(np.ptp(v))) for k, v in (("ref", ref), ("cmd", cmd))}
    # the walk swings the hip through ~40 deg; standing holds it
    assert hip[WALKING]["ref"] > 15.0 and hip[WALKING]["cmd"] > 15.0, hip
    standing = next(ns for ns in NAMESPACES if ns != WALKING)
    assert hip[standing]["ref"] < 1.0 and hip[standing]["cmd"] < 1.0, hip
