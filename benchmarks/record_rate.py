"""Sustained record rate of the recorder (a benchmark): 6 topics x 1 kHz, zero drops required.

A publisher process sends ``--topics`` JointState topics (4 joints, the suite's motor/joint
messages) at ``--rate`` Hz each for ``--seconds``, starting once every topic has a subscriber, and
reports how many it published. Measured, in the same run, twice on the same publisher:
1. baseline: a subscriber process that only takes the messages (serialized, FastSubscriptions,
   the recorder's receive path) and drops them;
2. the recorder (the `recorder` executable) writing them to an MCAP bag.
Printed: messages/s and MB/s written, drops (published - written; must be 0), and the CPU share
of each process (user+system CPU s / wall s over the publishing span), the recorder's as a ratio
to the baseline's. Run:

    .venv/bin/python benchmarks/record_rate.py [--rate 1000] [--topics 6] [--seconds 10] [--keep]
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from exo_bringup.bringup import BIN, ros_env

PUBLISHER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from exo_common import contract
    from exo_common.periodic import PeriodicLoop
    rate, n_topics, seconds = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, f"/bench/topic_{i}", qos) for i in range(n_topics)]
    end = time.monotonic() + 60
    while time.monotonic() < end and not all(p.get_subscription_count() for p in pubs):
        time.sleep(0.05)
    time.sleep(1.0)   # the subscriber's discovery of the publisher settles
    names = list(contract.JOINTS)
    sent = [0]
    def tick(now):
        msg = JointState(name=names, position=[now] * 4, velocity=[0.1] * 4, effort=[1.0] * 4)
        msg.header.stamp = node.get_clock().now().to_msg()
        for p in pubs:
            p.publish(msg)
        sent[0] += 1
    print("START", time.time(), flush=True)
    loop = PeriodicLoop(1.0 / rate, tick, "publisher").start()
    time.sleep(seconds)
    loop.stop()
    print("END", time.time(), json.dumps({"published_per_topic": sent[0], "missed": loop.missed}), flush=True)
    time.sleep(2.0)   # let the subscriber take the last messages before the publisher goes
""")

SINK = textwrap.dedent("""
    import signal, sys, time
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from exo_common.ros_io import FastSubscriptions
    rclpy.init()
    io = FastSubscriptions("bench_sink")
    count = [0]
    for i in range(int(sys.argv[1])):
        io.subscribe(JointState, f"/bench/topic_{i}", lambda b: count.__setitem__(0, count[0] + 1),
                     QoSProfile(depth=1000), raw=True)
    io.start()
    signal.signal(signal.SIGINT, lambda *_: (io.close(), print("RECEIVED", count[0], flush=True), sys.exit(0)))
    while True:
        time.sleep(0.1)
""")


def cpu_s(pid: int) -> float:
    """user + system CPU seconds of a process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def one_run(argv_consumer: list[str], args, env) -> dict:
    consumer = subprocess.Popen(argv_consumer, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(args.rate), str(args.topics), str(args.seconds)],
                           env=env, stdout=subprocess.PIPE, text=True)
    start_line = pub.stdout.readline().split()
    if not start_line or start_line[0] != "START":
        raise RuntimeError(f"publisher did not start: {start_line}")
    cpu0, t0 = cpu_s(consumer.pid), time.monotonic()
    end_line = pub.stdout.readline().split(maxsplit=2)
    cpu1, t1 = cpu_s(consumer.pid), time.monotonic()
    pub.wait(timeout=30)
    consumer.send_signal(signal.SIGINT)
    out, _ = consumer.communicate(timeout=60)
    report = json.loads(end_line[2])
    return {"published": report["published_per_topic"] * args.topics, "publisher_missed": report["missed"],
            "cpu_share": (cpu1 - cpu0) / (t1 - t0), "wall_s": t1 - t0, "output": out}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0, help="Hz per topic")
    ap.add_argument("--topics", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--keep", action="store_true", help="keep the bag (default: removed)")
    args = ap.parse_args()
    env = ros_env(domain=90 + os.getpid() % 10)
    tmp = Path(tempfile.mkdtemp(prefix="exo_record_bench_"))
    bag = tmp / "bag"
    base = one_run([sys.executable, "-c", SINK, str(args.topics)], args, env)
    received = int(base["output"].split("RECEIVED")[-1].split()[0])
    topics = "[" + ", ".join(f"/bench/topic_{i}" for i in range(args.topics)) + "]"
    rec = one_run([str(BIN / "recorder"), "--ros-args", "-p", f"output:={bag}", "-p", f"topics:={topics}"], args, env)
    counts = json.loads((bag / "exo_recording.json").read_text())
    written = sum(c["written"] for c in counts.values())
    size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    print(f"record rate benchmark: {args.topics} topics x {args.rate:.0f} Hz for {args.seconds:.0f} s "
          f"(sensor_msgs/JointState, 4 joints), {os.cpu_count()} CPUs")
    print(f"  baseline (receive only): published {base['published']}, received {received}, "
          f"drops {base['published'] - received}; CPU {100 * base['cpu_share']:.1f} % of one core")
    print(f"  recorder: published {rec['published']}, written {written} ({written / rec['wall_s']:.0f} msg/s, "
          f"{size / rec['wall_s'] / 1e6:.2f} MB/s, bag {size / 1e6:.1f} MB), drops {rec['published'] - written}; "
          f"CPU {100 * rec['cpu_share']:.1f} % of one core = {rec['cpu_share'] / base['cpu_share']:.2f}x the baseline")
    print(f"  publisher cycles missed: baseline run {base['publisher_missed']}, recorder run {rec['publisher_missed']}")
    if args.keep:
        print(f"  bag: {bag}")
    else:
        shutil.rmtree(tmp)
    return 0 if rec["published"] == written else 1


if __name__ == "__main__":
    sys.exit(main())
