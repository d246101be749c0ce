"""exo-monitor: a live terminal view of the exo graph, from /diagnostics (works over SSH).

    exo-monitor [--period S] [--stale S] [--once AFTER_S]

Refreshes in place every --period s (ANSI; colours on a terminal): per node and bus the level,
loop timing, bus load and message; per module the CiA 402 state, temperature, torque, position,
heartbeat age and fault. A status not repeated for --stale s is shown STALE. --once prints one
view after AFTER_S seconds of listening and exits (scripts, logs). Ctrl-C quits.
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from exo_common import contract

from .monitor_view import MonitorView


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-monitor", description="live view of the exo graph's /diagnostics")
    ap.add_argument("--period", type=float, default=0.5, help="refresh period, s")
    ap.add_argument("--stale", type=float, default=3.0, help="a status older than this is STALE, s")
    ap.add_argument("--once", type=float, default=None, metavar="AFTER_S", help="print one view and exit")
    args, ros_args = ap.parse_known_args(argv)
    # the graph's discovery range (exo-bringup, the demo, the launch file): this computer, unless set
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=ros_args or None)
    node = rclpy.create_node("exo_monitor")
    view = MonitorView(args.stale)
    lock = threading.Lock()

    def on_diag(msg: DiagnosticArray):
        with lock:
            for s in msg.status:
                view.update(s.name, s.level[0] if isinstance(s.level, bytes) else s.level, s.message,
                            {kv.key: kv.value for kv in s.values})

    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diag, 100)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    tty = sys.stdout.isatty()
    header = f"exo-monitor  ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}"
    try:
        if args.once is not None:
            end = time.monotonic() + args.once
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            with lock:
                print(f"{header}  {time.strftime('%H:%M:%S')}\n{view.render(color=tty)}")
            return 0
        next_draw = 0.0
        while True:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() >= next_draw:
                next_draw = time.monotonic() + args.period
                with lock:
                    text = view.render(color=tty, width=os.get_terminal_size().columns if tty else 120)
                # home + clear to the end: redraws in place without scrolling
                sys.stdout.write(f"\x1b[H\x1b[J{header}  {time.strftime('%H:%M:%S')}  (Ctrl-C quits)\n{text}\n")
                sys.stdout.flush()
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
