"""Control-loop period jitter and reference -> command latency on the full graph (a benchmark).

Starts the graph (exo_bringup: model, controller, CAN driver with emulated modules on the virtual
bus, or vcan0 where present) at the parameter files' 500 Hz, walks for ``--seconds`` and prints:
- the controller's period p50/p99/max from the stamps of /exo/motor_commands;
- reference -> command latency: command stamp minus the stamp of the newest reference published
  before it (how old the reference the controller acted on was), p50/p99;
each as a ratio to a baseline measured in the same run: an empty PeriodicLoop at 500 Hz in this
process (what the machine's scheduler alone gives).

    .venv/bin/python benchmarks/control_loop.py [--seconds S]
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from exo_bringup.bag_plot import stamp_s
from exo_bringup.bringup import Graph, have_vcan, node_commands, ros_env
from exo_bringup.demo import Collector, wait
from exo_model.periodic import PeriodicLoop


def pct(x, q):
    return float(np.percentile(x, q)) * 1e3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    secs = ap.parse_args().seconds
    bus = "vcan" if have_vcan() else "virtual"
    env = ros_env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    graph = Graph(node_commands(bus, 0.8), env, Path(tempfile.mkdtemp(prefix="exo-bench-")))
    rclpy.init()
    c = Collector(["left_hip", "left_knee", "right_hip", "right_knee"])
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    refs, cmds = [], []
    c.node.create_subscription(JointTrajectory, "/exo/reference", lambda m: refs.append(stamp_s(m.header)), qos)
    c.node.create_subscription(JointState, "/exo/motor_commands", lambda m: cmds.append(stamp_s(m.header)), qos)
    try:
        wait(lambda: all(c.diag.get(f"exo_can_driver: {m}") is not None
                         and c.value(f"exo_can_driver: {m}", "cia402") == "OPERATION ENABLED" for m in c.motors),
             60, "the modules", graph)
        wait(lambda: len(c.js) > 10, 20, "joint states", graph)
        c.call(SetBool, "/exo/enable", SetBool.Request(data=True))
        c.call(Trigger, "/model_node/start", Trigger.Request())
        time.sleep(3.0)
        base = PeriodicLoop(0.002, lambda now: None, "baseline").start()
        n0, m0 = len(cmds), len(refs)
        time.sleep(secs)
        base.stop()
        cmd_t, ref_t = np.array(cmds[n0:]), np.array(sorted(refs[m0 - 50:]))
    finally:
        c.close()
        rclpy.shutdown()
        graph.stop()
    period = np.diff(cmd_t)
    b = np.diff(np.array(base.starts))
    idx = np.searchsorted(ref_t, cmd_t, side="right") - 1
    lat = (cmd_t - ref_t[np.clip(idx, 0, None)])[idx >= 0]
    print(f"bus {bus}; {len(cmd_t)} commands in {secs:.0f} s = {len(cmd_t) / secs:.0f} Hz (nominal 500)")
    print(f"baseline empty 500 Hz loop: period p50 {pct(b, 50):.3f} ms p99 {pct(b, 99):.3f} ms max {b.max() * 1e3:.1f} ms")
    print(f"controller period:          p50 {pct(period, 50):.3f} ms p99 {pct(period, 99):.3f} ms "
          f"max {period.max() * 1e3:.1f} ms  (p99 {pct(period, 99) / pct(b, 99):.2f} x baseline)")
    print(f"reference -> command:       p50 {pct(lat, 50):.3f} ms p99 {pct(lat, 99):.3f} ms  "
          f"(p50 {pct(lat, 50) / pct(b, 50):.2f} x the baseline period)")


if __name__ == "__main__":
    main()
