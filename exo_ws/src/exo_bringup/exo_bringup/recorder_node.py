"""ROS 2 shell of the recorder: subscribes the configured topics serialized and hands them, with
the middleware's receive time (ns), to exo_bringup.bag.BagWriter on a writer thread.

Parameters (config/recorder.yaml, described by its comments; read at start, read-only; what each
allows: bag.RECORDER_RULES): ``output`` (bag directory), ``topics`` (relative names resolve in the
node's namespace, the graph's: ``reference`` -> /exo/reference; the bag, its report and
/diagnostics name them fully qualified), ``discovery_period_s``,
``max_bag_size`` (bytes) and ``max_bag_duration_s`` (splits), ``flush_period_s``,
``optional_topics`` (recorded when they appear, no warning while absent: operator_events),
``record_at_start`` (open ``output`` at start), ``next_bag`` (settable: the name ``~/start`` uses).
Services: ``~/stop`` closes the bag (after everything queued for it; its report
exo_recording.json); ``~/start`` opens a new one named ``next_bag`` beside ``output``. Stopped,
messages are neither recorded nor counted. A configured topic is subscribed as soon as it appears in the graph, with its publishers' type and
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
from std_srvs.srv import Trigger

from exo_common import contract, diagnostics, os_thread
from exo_common.param_spec import specs_from_file
from exo_common.parameters import NodeParameters
from exo_common.ros_io import FastSubscriptions, check_overrides, diagnostic_status, run

from .bag import RECORDER_RULES, BagWriter, qos

CONFIG = Path(__file__).parent / "config" / "recorder.yaml"
DISCOVERY_GRACE_S = 5.0   # a configured topic may take this long to appear before it is a warning
QUEUE_WARN = 1000         # messages received but not yet written


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _timestamped() -> str:
    """A bag's name when none is given, as ``ros2 bag record`` names it."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class _Recording:
    """One bag and what it was sent: received per topic (the subscriptions' thread counts)."""

    def __init__(self, bag: BagWriter, optional=()):
        self.bag, self.received, self.started = bag, {}, time.monotonic()
        self.optional = set(optional)   # topics that may stay silent (an operator who did nothing)

    def report(self, failed: bool = False) -> dict:
        """Per topic received and written; after a write error ``failed``: written = what reached
        the disk (the last successful flush), the rest counts as lost."""
        written = self.bag.flushed if failed else self.bag.written
        return {t: {"received": self.received.get(t, 0), "written": written.get(t, 0),
                    **({"optional": True} if t in self.optional else {})}
                for t in sorted(set(self.received) | set(self.bag.written))}


class RecorderNode(Node):
    def __init__(self):
        super().__init__(contract.RECORDER)
        prm = NodeParameters(self, specs_from_file(CONFIG, RECORDER_RULES))
        check_overrides([self])   # a mistyped -p refused before a bag is made (alone in its process)
        v = prm.values
        self.required = [self.resolve_topic_name(t) for t in v["topics"]]
        self.wanted = self.required + [self.resolve_topic_name(t) for t in v["optional_topics"]
                                       if self.resolve_topic_name(t) not in self.required]
        self.output = v["output"]
        self.split = dict(max_bytes=v["max_bag_size"], max_duration_s=v["max_bag_duration_s"],
                          flush_period_s=v["flush_period_s"])
        self.known: dict[str, tuple[str, list]] = {}   # subscribed topic -> (type, QoS offered)
        self.rec: _Recording | None = None             # the bag being filled (None: stopped)
        self.last: _Recording | None = None            # the newest bag, open or closed
        self.lost = False
        self._queue: queue.Queue = queue.Queue()
        self.write_error = ""
        self._started = time.monotonic()
        if v["record_at_start"]:
            try:
                self._open(Path(self.output or _timestamped()))
            except (ValueError, OSError) as exc:   # e.g. the output directory exists
                raise SystemExit(f"recorder: {exc}") from None
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.create_timer(v["diagnostics_period_s"], self.publish_diagnostics)
        self.create_service(Trigger, contract.node_private("start"), self.on_start)
        self.create_service(Trigger, contract.node_private("stop"), self.on_stop)
        self.io = FastSubscriptions("recorder_io", namespace=self.get_namespace()).start()
        self._writer = os_thread.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._writer.start()
        self.create_timer(v["discovery_period_s"], self.discover)
        self.discover()
        self.get_logger().info(f"recording {self.wanted} to {self.rec.bag.path}" if self.rec else
                               f"waiting for {contract.private(contract.RECORDER, 'start')} to record {self.wanted}")

    # ------------------------------------------------------------------ bags
    def _open(self, path: Path) -> _Recording:
        """A new bag at ``path`` with every topic subscribed so far; from now it gets the messages."""
        rec = _Recording(BagWriter(path, **self.split), set(self.wanted) - set(self.required))
        for topic, (type_name, offered) in self.known.items():
            rec.bag.add_topic(topic, type_name, offered)
        self.rec = self.last = rec
        return rec

    def _bag_dir(self) -> Path:
        """Where named bags go: beside ``output`` (its parent), else here."""
        return Path(self.output).parent if self.output else Path(".")

    def on_start(self, request, response):
        if self.rec is not None:
            response.success, response.message = False, f"already recording to {self.rec.bag.path}: stop first"
            return response
        path = self._bag_dir() / (self.get_parameter("next_bag").value or _timestamped())
        try:
            rec = self._open(path)
        except (ValueError, OSError) as exc:
            response.success, response.message = False, str(exc)
            return response
        self.write_error = ""   # a new bag: the last one's storage failure is in its report
        self.get_logger().info(f"recording to {rec.bag.path}")
        response.success, response.message = True, f"recording to {rec.bag.path}"
        return response

    def on_stop(self, request, response):
        rec, self.rec = self.rec, None
        if rec is None:
            response.success, response.message = False, "not recording"
            return response
        closed = threading.Event()
        self._queue.put(("close", rec, closed))   # after every message queued for it
        if not closed.wait(10.0):
            response.success, response.message = False, f"closing {rec.bag.path} takes longer than 10 s"
            return response
        n = sum(c["written"] for c in rec.report().values())
        response.success, response.message = True, f"bag {rec.bag.path} closed: {n} messages"
        return response

    def _finish(self, rec: _Recording) -> dict:
        """Close the bag, write its report (exo_recording.json), print it; sets ``lost`` on a gap.
        After a write error (a full disk, the folder gone) the report says what reached the disk
        and is printed even if the bag cannot be closed (``exo-bag recover`` reads what is there)."""
        if not self.write_error:
            try:
                rec.bag.close()
            except Exception as exc:  # noqa: BLE001 - the disk: say so, report what reached it
                self._failed(exc)
        report = rec.report(failed=bool(self.write_error))
        try:
            (rec.bag.path / "exo_recording.json").write_text(json.dumps(report, indent=2))
        except OSError as exc:
            print(f"recorder: {rec.bag.path / 'exo_recording.json'} not written: {exc}", file=sys.stderr)
        if self.write_error:
            print(f"recorder: writing failed ({self.write_error}); `exo-bag recover {rec.bag.path}` makes the "
                  "part on the disk readable", file=sys.stderr)
        lost = {t: c for t, c in report.items() if c["received"] != c["written"]}
        for t, c in report.items():
            print(f"recorder: {t:24s} received {c['received']:7d}  written {c['written']:7d}", file=sys.stderr)
        print(f"recorder: bag {rec.bag.path}" + (f"; ERROR: messages lost {lost}" if lost else ""), file=sys.stderr)
        self.lost = self.lost or bool(lost)
        return report

    # ------------------------------------------------------------------ topics
    def discover(self):
        types = dict(self.get_topic_names_and_types())
        for topic in list(self.wanted):
            if topic in self.known or topic not in types:
                continue
            type_name = types[topic][0]
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # known by name before its publishers' QoS: look again at the next discovery
            offered = [qos(e.qos_profile.reliability.name.lower(), e.qos_profile.durability.name.lower(),
                           e.qos_profile.history.name.lower(), e.qos_profile.depth) for e in publishers]
            rec = self.rec
            try:
                if rec is not None:
                    rec.bag.add_topic(topic, type_name, offered)
            except ValueError as exc:   # a type rosbags' Jazzy typestore lacks: say so once, record the rest
                self.get_logger().error(f"not recording {topic}: {exc}")
                self.wanted.remove(topic)
                continue
            self.known[topic] = (type_name, offered)
            # reliable and deep: a recorder that falls behind must queue, not drop
            self.io.subscribe(_msg_class(type_name), topic, lambda data, info, t=topic: self._on_message(t, data, info),
                              QoSProfile(depth=1000), raw=True, with_info=True)
            self.get_logger().info(f"recording {topic} ({type_name})")

    def _on_message(self, topic: str, data: bytes, info: dict):
        rec = self.rec
        if rec is None:
            return   # stopped: not recorded, not counted
        rec.received[topic] = rec.received.get(topic, 0) + 1
        self._queue.put((rec, topic, info["received_timestamp"], data))

    def _write_loop(self):
        while True:
            try:
                item = self._queue.get(timeout=self.split["flush_period_s"])
            except queue.Empty:
                rec = self.rec
                try:
                    if rec is not None and not self.write_error:
                        rec.bag.flush()   # quiet topics: what came in is on the disk within a flush period
                except Exception as exc:  # noqa: BLE001 - a full disk: say so
                    self._failed(exc)
                continue
            if item is None:
                return
            if item[0] == "close":
                _, rec, closed = item
                self._finish(rec)
                closed.set()
                continue
            rec, topic, t_ns, data = item
            if self.write_error:
                continue   # received != written reports the loss
            try:
                rec.bag.write(topic, t_ns, data)
            except Exception as exc:  # noqa: BLE001 - a full disk: say so (received != written reports the loss)
                self._failed(exc)

    def _failed(self, exc: Exception):
        self.write_error = f"{type(exc).__name__}: {exc}"
        self.get_logger().error(f"writing the bag failed, recording stopped: {self.write_error}")

    def publish_diagnostics(self):
        """ERROR when writing failed, WARN while a configured topic is not recorded (after
        ``discovery_grace_s``) or the write queue is backing up; values: whether it records, the
        bag, its duration, per topic received/written (of the newest bag)."""
        waiting = self._queue.qsize()
        rec, last = self.rec, self.last
        if rec is not None and not self.write_error and not rec.bag.path.is_dir():
            # the files stay writable while open (unlinked), so nothing else would notice; from now on
            # the bag counts nothing on the disk, whatever the writer thread flushes
            rec.bag.folder_removed()
            self._failed(FileNotFoundError(f"{rec.bag.path} was removed while recording: nothing of this bag "
                                           "is left"))
        missing = [t for t in self.required if t not in self.known]
        level, why = diagnostics.worst(
            (diagnostics.ERROR, f"writing failed: {self.write_error}") if self.write_error else (diagnostics.OK, ""),
            (diagnostics.WARN, f"not recorded yet: {', '.join(missing)}")
            if missing and time.monotonic() - self._started > DISCOVERY_GRACE_S else (diagnostics.OK, ""),
            (diagnostics.WARN, f"{waiting} messages waiting to be written") if waiting > QUEUE_WARN else (diagnostics.OK, ""))
        values = [("recording", "true" if rec else "false"), ("bag", last.bag.path if last else ""),
                  ("duration_s", f"{time.monotonic() - rec.started:.1f}" if rec else ""),
                  ("files", len(last.bag.files) + (1 if rec else 0) if last else 0), ("queued", waiting),
                  ("optional_topics", " ".join(t for t in self.wanted if t not in self.required))]
        if last is not None:
            for t in self.wanted:
                if t in self.required or t in self.known:
                    values += [(f"{t} received", last.received.get(t, 0)), (f"{t} written", last.bag.written.get(t, 0))]
        message = why or (f"recording to {rec.bag.path}" if rec else "stopped")
        d = diagnostic_status(contract.RECORDER_STATUS, "recorder", level, message, values)
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[d]))

    def finish(self) -> dict:
        """Stop receiving, write everything queued, close the open bag; its per-topic counts."""
        self.io.close()
        rec, self.rec = self.rec, None
        if rec is not None:
            closed = threading.Event()
            self._queue.put(("close", rec, closed))
        self._queue.put(None)
        self._writer.join()
        return rec.report() if rec is not None else {}

    def destroy_node(self):
        self.finish()
        super().destroy_node()


def main(args=None):
    node = run(RecorderNode, args)
    sys.exit(1 if node is None or node.lost else 0)


if __name__ == "__main__":
    main()
