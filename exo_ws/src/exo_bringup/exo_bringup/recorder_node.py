"""ROS 2 shell of the recorder: subscribes the configured topics serialized and hands them, with
the middleware's receive time (ns), to exo_bringup.bag.BagWriter on a writer thread.

Parameters (config/recorder.yaml, described by its comments; read at start, read-only; what each
allows: bag.RECORDER_RULES): ``output`` (bag directory), ``topics`` (relative names resolve in the
node's namespace, the graph's: ``reference`` -> /exo/reference; the bag, its report and
/diagnostics name them fully qualified), ``discovery_period_s``,
``max_bag_size`` (bytes) and ``max_bag_duration_s`` (splits), ``flush_period_s``.
A configured topic is subscribed as soon as it appears in the graph, with its publishers' type and
QoS (the QoS offered is stored in the bag). SIGINT/SIGTERM: stop receiving, write everything
queued, close the bag (metadata.yaml), print per topic received/written; a gap is an error (exit 1).
SIGKILL / power loss: ``exo-bag recover BAG`` makes the bag whole (all but the last flush period).
"""
from __future__ import annotations

import importlib
import json
import queue
import sys
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Header

from exo_common import contract, diagnostics
from exo_common.param_spec import specs_from_file
from exo_common.parameters import NodeParameters
from exo_common.ros_io import FastSubscriptions, diagnostic_status, run

from .bag import RECORDER_RULES, BagWriter, qos

CONFIG = Path(__file__).parent / "config" / "recorder.yaml"
DISCOVERY_GRACE_S = 5.0   # a configured topic may take this long to appear before it is a warning
QUEUE_WARN = 1000         # messages received but not yet written


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class RecorderNode(Node):
    def __init__(self):
        super().__init__(contract.RECORDER)
        v = NodeParameters(self, specs_from_file(CONFIG, RECORDER_RULES)).values
        self.wanted = [self.resolve_topic_name(t) for t in v["topics"]]
        output = v["output"] or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        try:
            self.bag = BagWriter(output, max_bytes=v["max_bag_size"], max_duration_s=v["max_bag_duration_s"],
                                 flush_period_s=v["flush_period_s"])
        except (ValueError, OSError) as exc:   # e.g. the output directory exists
            raise SystemExit(f"recorder: {exc}") from None
        self.received: dict[str, int] = {}
        self._queue: queue.Queue = queue.Queue()
        self.write_error = ""
        self._started = time.monotonic()
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.create_timer(v["diagnostics_period_s"], self.publish_diagnostics)
        self.io = FastSubscriptions("recorder_io", namespace=self.get_namespace()).start()
        self._writer = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._writer.start()
        self.create_timer(v["discovery_period_s"], self.discover)
        self.discover()
        self.get_logger().info(f"recording {self.wanted} to {self.bag.path}")

    def discover(self):
        types = dict(self.get_topic_names_and_types())
        for topic in list(self.wanted):
            if self.bag.has(topic) or topic not in types:
                continue
            type_name = types[topic][0]
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # known by name before its publishers' QoS: look again at the next discovery
            offered = [qos(e.qos_profile.reliability.name.lower(), e.qos_profile.durability.name.lower(),
                           e.qos_profile.history.name.lower(), e.qos_profile.depth) for e in publishers]
            try:
                self.bag.add_topic(topic, type_name, offered)
            except ValueError as exc:   # a type rosbags' Jazzy typestore lacks: say so once, record the rest
                self.get_logger().error(f"not recording {topic}: {exc}")
                self.wanted.remove(topic)
                continue
            self.received[topic] = 0
            # reliable and deep: a recorder that falls behind must queue, not drop
            self.io.subscribe(_msg_class(type_name), topic, lambda data, info, t=topic: self._on_message(t, data, info),
                              QoSProfile(depth=1000), raw=True, with_info=True)
            self.get_logger().info(f"recording {topic} ({type_name})")

    def _on_message(self, topic: str, data: bytes, info: dict):
        self.received[topic] += 1
        self._queue.put((topic, info["received_timestamp"], data))

    def _write_loop(self):
        try:
            while True:
                try:
                    item = self._queue.get(timeout=self.bag.flush_period_s)
                except queue.Empty:
                    self.bag.flush()   # quiet topics: what came in is on the disk within a flush period
                    continue
                if item is None:
                    return
                self.bag.write(*item)
        except Exception as exc:  # noqa: BLE001 - a full disk: say so (received != written reports the loss)
            self.write_error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"writing the bag failed, recording stopped: {self.write_error}")

    def publish_diagnostics(self):
        """ERROR when writing failed, WARN while a configured topic is not recorded (after
        ``discovery_grace_s``) or the write queue is backing up; values: per topic received/written."""
        waiting = self._queue.qsize()
        missing = [t for t in self.wanted if not self.bag.has(t)]
        level, why = diagnostics.worst(
            (diagnostics.ERROR, f"writing failed: {self.write_error}") if self.write_error else (diagnostics.OK, ""),
            (diagnostics.WARN, f"not recorded yet: {', '.join(missing)}")
            if missing and time.monotonic() - self._started > DISCOVERY_GRACE_S else (diagnostics.OK, ""),
            (diagnostics.WARN, f"{waiting} messages waiting to be written") if waiting > QUEUE_WARN else (diagnostics.OK, ""))
        values = [("bag", self.bag.path), ("files", len(self.bag.files) + 1), ("queued", waiting)]
        for t in self.wanted:
            values += [(f"{t} received", self.received.get(t, 0)), (f"{t} written", self.bag.written.get(t, 0))]
        d = diagnostic_status(contract.RECORDER_STATUS, "recorder", level, why or f"recording to {self.bag.path}", values)
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[d]))

    def finish(self) -> dict:
        """Stop receiving, drain the queue, close the bag; per-topic counts."""
        self.io.close()
        self._queue.put(None)
        self._writer.join()
        self.bag.close()
        report = {t: {"received": self.received.get(t, 0), "written": self.bag.written.get(t, 0)} for t in self.wanted}
        (self.bag.path / "exo_recording.json").write_text(json.dumps(report, indent=2))
        return report

    def destroy_node(self):
        report = self.finish()
        lost = {t: c for t, c in report.items() if c["received"] != c["written"]}
        for t, c in report.items():
            print(f"recorder: {t:24s} received {c['received']:7d}  written {c['written']:7d}", file=sys.stderr)
        print(f"recorder: bag {self.bag.path}" + (f"; ERROR: messages lost {lost}" if lost else ""), file=sys.stderr)
        self.lost = bool(lost)
        super().destroy_node()


def main(args=None):
    node = run(RecorderNode, args)
    sys.exit(1 if node is None or node.lost else 0)


if __name__ == "__main__":
    main()
