"""Peak memory of exo-plot against the length of the bag (a benchmark): bounded, not linear.

Writes two synthetic walks' bags with exo_bringup.bag's BagWriter, ``--short`` and ``--long``
seconds of the suite's 500 Hz topics (/exo/motor_states and /exo/joint_states: JointState of
4 joints; /exo/reference: 50 Hz chunks of 41 points; /diagnostics: 2 Hz, 6 statuses), and runs
the ``exo-plot`` executable on each in a process of its own. Printed for each: messages, seconds,
the process's peak resident memory (ru_maxrss); then the long bag's peak as a ratio to the short
one's, the baseline of the same run. With thinned figures and streamed CSV the ratio stays near 1
while the bag is ``long / short`` times larger. Run:

    .venv/bin/python benchmarks/bag_plot_memory.py [--short 60] [--long 600]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from exo_bringup.bag import BagWriter
from exo_common import contract

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
RATE_HZ, CHUNK_HZ, DIAG_HZ, POINTS = 500, 50, 2, 41


def _header(t_ns):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                                    frame_id="")


def write_bag(path: Path, seconds: float) -> int:
    ms, js, ref = (contract.resolve(t) for t in (contract.MOTOR_STATES, contract.JOINT_STATES, contract.REFERENCE))
    w = BagWriter(path)
    for topic, kind in ((ms, "sensor_msgs/msg/JointState"), (js, "sensor_msgs/msg/JointState"),
                        (ref, "trajectory_msgs/msg/JointTrajectory"),
                        (contract.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray")):
        w.add_topic(topic, kind)
    ser = TS.serialize_cdr
    kv = T["diagnostic_msgs/msg/KeyValue"]
    t0, n = 1_700_000_000 * 10**9, 0
    for i in range(int(seconds * RATE_HZ)):
        t = t0 + i * (10**9 // RATE_HZ)
        x = np.sin(0.01 * i + np.arange(4))
        for topic, names in ((ms, contract.MOTORS), (js, contract.JOINTS)):
            m = T["sensor_msgs/msg/JointState"](header=_header(t), name=list(names), position=x, velocity=x, effort=x)
            w.write(topic, t, bytes(ser(m, "sensor_msgs/msg/JointState")))
            n += 1
        if i % (RATE_HZ // CHUNK_HZ) == 0:
            pts = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=x, velocities=x, accelerations=x, effort=x,
                time_from_start=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=k * 10_000_000)) for k in range(POINTS)]
            m = T["trajectory_msgs/msg/JointTrajectory"](header=_header(t), joint_names=list(contract.JOINTS), points=pts)
            w.write(ref, t, bytes(ser(m, "trajectory_msgs/msg/JointTrajectory")))
            n += 1
        if i % (RATE_HZ // DIAG_HZ) == 0:
            st = [T["diagnostic_msgs/msg/DiagnosticStatus"](
                level=0, name=contract.driver_status(mo) if k < 4 else f"status {k}", message="ok", hardware_id="",
                values=[kv(key="temperature_c", value="31.0"), kv(key="cia402", value="OPERATION ENABLED")])
                for k, mo in enumerate([*contract.MOTORS, "", ""])]
            m = T["diagnostic_msgs/msg/DiagnosticArray"](header=_header(t), status=st)
            w.write(contract.DIAGNOSTICS, t, bytes(ser(m, "diagnostic_msgs/msg/DiagnosticArray")))
            n += 1
    w.close()
    return n


def plot_peak(bag: Path, out: Path) -> tuple[float, float]:
    """(wall s, peak RSS MB) of ``exo-plot bag --out out`` in its own process."""
    t = time.monotonic()
    p = subprocess.Popen([str(Path(sys.executable).parent / "exo-plot"), str(bag), "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"exo-plot failed on {bag}: {p.stderr.read().decode()}")
    return time.monotonic() - t, usage.ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=float, default=60.0, help="s of the baseline bag")
    ap.add_argument("--long", type=float, default=600.0, help="s of the long bag")
    args = ap.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, seconds in (("short", args.short), ("long", args.long)):
            n = write_bag(Path(tmp) / name, seconds)
            wall, peak = plot_peak(Path(tmp) / name, Path(tmp) / f"{name}_plots")
            rows[name] = (n, peak)
            print(f"{name:5s} bag: {seconds:6.0f} s of walk, {n:8d} messages: exo-plot {wall:6.1f} s, "
                  f"peak RSS {peak:6.1f} MB")
    (n_s, p_s), (n_l, p_l) = rows["short"], rows["long"]
    print(f"long / short: {n_l / n_s:.1f} x the messages, {p_l / p_s:.2f} x the peak memory")


if __name__ == "__main__":
    main()
