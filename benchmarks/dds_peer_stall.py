"""How long another process of the ROS domain starting and being SIGKILLed holds the model node's
references (a benchmark, not a test; docs/known-issues.md, "A DDS peer killed mid-walk").

The walking graph (exo-bringup's processes on the virtual bus, the demo's probe in this process)
walks; ``--cycles`` times a process with a reliable /exo/reference subscriber starts, lives
``--alive`` s and is SIGKILLed, one each ``--alive`` + 1 s. Printed, over that span, from the
probe's /exo/reference: the largest gap between the model node's header stamps (the model's own
loop held: its period otherwise, 20 ms), the stalls over 100 ms, and the largest delivery delay
(receive time - stamp); the controller's FAULTs. Run it twice in one session, once as it is (the
baseline) and once with the environment under test, e.g.
``FASTRTPS_DEFAULT_PROFILES_FILE=profile.xml`` or ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``:

    .venv/bin/python benchmarks/dds_peer_stall.py [--cycles 10] [--alive 2.0] [--profile realtime]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy

from exo_bringup.bringup import Graph, node_commands, ros_env
from exo_bringup.graph_probe import Collector, start_walking
from exo_common import contract
from exo_common import profile as graph_profile
from exo_common.stamps import stamp_s

SUBSCRIBER = r"""
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory
rclpy.init()
node = rclpy.create_node("intruder", namespace="/exo")
node.create_subscription(JointTrajectory, "reference", lambda m: None,
                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
rclpy.spin(node)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=10, help="starts and SIGKILLs of the subscriber process")
    ap.add_argument("--alive", type=float, default=2.0, help="s each subscriber process lives")
    ap.add_argument("--profile", default="simulation", choices=graph_profile.names(),
                    help="the graph profile (realtime: the exo computer's parameter files as they are)")
    args = ap.parse_args()
    env = ros_env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    under_test = ", ".join(f"{k}={os.environ[k]}" for k in (
        "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS", "RMW_FASTRTPS_PUBLICATION_MODE")
        if k in os.environ)
    print(f"environment under test: {under_test or 'none (Fast DDS defaults)'}; graph profile {args.profile}")
    with tempfile.TemporaryDirectory() as logs:
        graph = Graph(node_commands("virtual", 0.8, {}, profile=args.profile), env, Path(logs))
        rclpy.init()
        c = Collector(contract.JOINTS, "dds_stall_probe")
        try:
            start_walking(c, graph, record=False, start_timeout_s=graph_profile.load(args.profile).start_timeout_s)
            time.sleep(2.0)
            faults0, t_start = len(c.transitions), time.time()
            for _ in range(args.cycles):
                p = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                time.sleep(args.alive)
                p.kill()
                p.wait()
                time.sleep(1.0)
            t_end = time.time()
            c.stop_recording()
            got = [(t, stamp_s(m.header)) for t, m in c.messages("ref") if t_start <= t <= t_end]
            faults = c.transitions[faults0:]
        finally:
            c.close()
            rclpy.shutdown()
            graph.stop()
    stamps = np.array([s for _, s in got])
    delay = np.array([t - s for t, s in got])
    gaps = np.diff(stamps)
    stalls = [f"{g * 1e3:.0f} ms at {stamps[k] - t_start:.1f} s" for k, g in enumerate(gaps) if g > 0.1]
    print(f"{args.cycles} subscriber processes started and SIGKILLed over {t_end - t_start:.0f} s; "
          f"{len(got)} references")
    print(f"  model's header stamps: largest gap {gaps.max() * 1e3:.0f} ms (period {np.median(gaps) * 1e3:.0f} ms); "
          f"stalls over 100 ms: {len(stalls)}" + (f" ({', '.join(stalls)})" if stalls else ""))
    print(f"  delivery (receive - stamp): p50 {np.median(delay) * 1e3:.1f} ms, max {delay.max() * 1e3:.0f} ms")
    print(f"  controller faults meanwhile: {faults or 'none'}")


if __name__ == "__main__":
    main()
