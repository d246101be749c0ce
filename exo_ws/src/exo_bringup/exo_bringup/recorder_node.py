"""ROS 2 shell of the recorder: subscribes the configured topics serialized and hands them, with
the middleware's receive time (ns), to exo_bringup.bag.BagWriter on a writer thread.

Parameters (config/recorder.yaml): ``output`` (bag directory), ``topics``, ``discovery_period_s``,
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
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile

from exo_model import params as model_params
from exo_model.ros_io import FastSubscriptions, run

from .bag import BagWriter, qos

CONFIG = Path(__file__).parent / "config" / "recorder.yaml"


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class RecorderNode(Node):
    def __init__(self):
        super().__init__("recorder")
        p = model_params.load(CONFIG)
        for k, v in p.items():
            self.declare_parameter(k, v)
        self.wanted = list(self.get_parameter("topics").value)
        gp = self.get_parameter
        self.bag = BagWriter(gp("output").value, max_bytes=gp("max_bag_size").value,
                             max_duration_s=gp("max_bag_duration_s").value, flush_period_s=gp("flush_period_s").value)
        self.received: dict[str, int] = {}
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self.io = FastSubscriptions("recorder_io").start()
        self._writer = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._writer.start()
        self.create_timer(self.get_parameter("discovery_period_s").value, self.discover)
        self.discover()
        self.get_logger().info(f"recording {self.wanted} to {self.bag.path}")

    def discover(self):
        types = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            if self.bag.has(topic) or topic not in types:
                continue
            type_name = types[topic][0]
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # known by name before its publishers' QoS: look again at the next discovery
            offered = [qos(e.qos_profile.reliability.name.lower(), e.qos_profile.durability.name.lower(),
                           e.qos_profile.history.name.lower(), e.qos_profile.depth) for e in publishers]
            self.bag.add_topic(topic, type_name, offered)
            self.received[topic] = 0
            # reliable and deep: a recorder that falls behind must queue, not drop
            self.io.subscribe(_msg_class(type_name), topic, lambda data, info, t=topic: self._on_message(t, data, info),
                              QoSProfile(depth=1000), raw=True, with_info=True)
            self.get_logger().info(f"recording {topic} ({type_name})")

    def _on_message(self, topic: str, data: bytes, info: dict):
        self.received[topic] += 1
        self._queue.put((topic, info["received_timestamp"], data))

    def _write_loop(self):
        while True:
            try:
                item = self._queue.get(timeout=self.bag.flush_period_s)
            except queue.Empty:
                self.bag.flush()   # quiet topics: what came in is on the disk within a flush period
                continue
            if item is None:
                return
            self.bag.write(*item)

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
