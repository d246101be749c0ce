"""CPU time of the model node's 50 Hz tick without its ROS graph (a benchmark, not a test).

One tick: ReferenceStream.chunk (the walk stepped to now + horizon), the /exo/reference message
of the chunk, and its serialization (rclpy.serialization, what publish does before DDS). The
message is made two ways in the same run, taking turns: as the node makes it
(model_node.ChunkMessages: each point's message once, the others re-timed) and as the baseline,
every point built anew for each chunk. The exo_model.yaml stream: 0.4 s chunks of 10 ms points,
10 ms walk steps, the suspended leg's load (the demo's). Printed: per way the median over turns
of CPU ms per tick for each part, and the ratio baseline / node.

    .venv/bin/python benchmarks/model_tick.py [--ticks 1000] [--turns 4]
"""
from __future__ import annotations

import argparse
import statistics
import time

from builtin_interfaces.msg import Duration
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_common.ros_io import stamp_msg
from exo_model.model_node import ChunkMessages
from exo_model.reference_stream import ReferenceStream
from exo_model.walk import WalkReference


def whole(c) -> JointTrajectory:
    """The baseline: every point of the chunk built anew."""
    points = [JointTrajectoryPoint(positions=c.position[k].tolist(), velocities=c.velocity[k].tolist(),
                                   accelerations=c.acceleration[k].tolist(), effort=c.effort[k].tolist(),
                                   time_from_start=stamp_msg(c.t[k], Duration)) for k in range(len(c.t))]
    return JointTrajectory(header=Header(stamp=stamp_msg(c.start)), joint_names=list(c.joints), points=points)


def turn(make, ticks: int) -> dict:
    """CPU ms per tick of each part over ``ticks`` ticks at 50 Hz of a fresh walk."""
    walk = WalkReference()
    walk.set_load("suspended")
    stream = ReferenceStream(walk, 0.4, 0.01, 0.01)
    walk.start()
    message = make()
    now, cpu = 1.7e9, {"chunk": 0.0, "message": 0.0, "serialize": 0.0}
    for _ in range(ticks):
        now += 0.02
        a = time.thread_time()
        c = stream.chunk(now)
        b = time.thread_time()
        m = message(c)
        d = time.thread_time()
        serialize_message(m)
        e = time.thread_time()
        cpu["chunk"] += b - a
        cpu["message"] += d - b
        cpu["serialize"] += e - d
    return {k: v / ticks * 1e3 for k, v in cpu.items()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=1000)
    ap.add_argument("--turns", type=int, default=4)
    a = ap.parse_args(argv)
    ways = {"node (ChunkMessages)": lambda: ChunkMessages().message, "baseline (whole)": lambda: whole}
    runs = {w: [] for w in ways}
    for _ in range(a.turns):
        for w, make in ways.items():
            runs[w].append(turn(make, a.ticks))
    med = {w: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for w, rs in runs.items()}
    print(f"model tick, CPU ms per tick (median of {a.turns} turns of {a.ticks} ticks):")
    for w, m in med.items():
        print(f"  {w:22s} " + "  ".join(f"{k} {v:.3f}" for k, v in m.items()) + f"  all {sum(m.values()):.3f}")
    node, base = med["node (ChunkMessages)"], med["baseline (whole)"]
    print("  baseline / node: " + "  ".join(f"{k} {base[k] / node[k]:.2f}" for k in node)
          + f"  all {sum(base.values()) / sum(node.values()):.2f}")


if __name__ == "__main__":
    main()
