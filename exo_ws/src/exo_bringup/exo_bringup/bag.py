"""rosbag2 bags of a walk, written with rosbags and recovered with mcap (rclpy-free).

Layout (what ROS 2 Jazzy's ``ros2 bag record -s mcap -b/-d`` writes): a bag directory ``BAG/`` with
the storage files ``BAG_0.mcap``, ``BAG_1.mcap``, ... (one per split) and ``metadata.yaml``
(version 9) listing them. The messages are stored as received (serialized CDR) with their type's
definition and hash from rosbags' Jazzy typestore, the receive time in ns since the epoch as the
log time, and the offered QoS of each topic's publishers.

Each split is written by one rosbags ``Writer`` in ``BAG/BAG_i/`` (rosbags writes one file per bag)
and moved up to ``BAG/BAG_i.mcap`` when it is closed; metadata.yaml is rewritten after every split,
from the rosbag2 metadata record that rosbags puts into each MCAP file (the record rosbag2's own
reindex reads). The open split's pending chunk is flushed to disk every ``flush_period_s``, so a
recorder killed by SIGKILL or a power loss loses at most that span: ``recover`` rewrites the
readable part of an unclosed split into a complete file and rebuilds metadata.yaml.
"""
from __future__ import annotations

import os
import re
import shutil
import threading
import time
from io import StringIO
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from exo_common.param_spec import POSITIVE, Rule

BAG_VERSION = 9   # rosbag2 metadata version of ROS 2 Jazzy
MCAP_MESSAGE_OVERHEAD = 31   # bytes of an MCAP message record besides its data (opcode, length, header)

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _check_topics(topics) -> None:
    """Topic names as a node accepts them: relative (resolved in the recorder's namespace) or
    absolute; not private (~), no empty part, no characters ROS refuses."""
    bad = [t for t in topics if not t or t.startswith("~") or "//" in t or t.endswith("/")
           or not all(c.isalnum() or c in "_/" for c in t)]
    if bad:
        raise ValueError(f"topics must be ROS topic names (e.g. reference or /diagnostics), got {bad}")


def check_bag_name(name: str) -> None:
    """A bag's directory name (the recorder's ``next_bag``): letters, digits, '_', '-', '.', not
    first a '.', at most 100; "" = a timestamped name. ValueError with the rule otherwise."""
    if name and (len(name) > 100 or name.startswith(".") or not all(c.isalnum() or c in "_-." for c in name)):
        raise ValueError(f"a bag name is 1-100 letters, digits, '_', '-' or '.' (not first a '.'), got {name!r}")


#: what the keys of the recorder's parameter file (config/recorder.yaml) allow: the recorder node's
#: parameter descriptors and checks (exo_common.param_spec)
RECORDER_RULES = {"discovery_period_s": POSITIVE, "diagnostics_period_s": POSITIVE, "flush_period_s": POSITIVE,
                  "max_bag_size": Rule(low=0, note="0 = no split"),
                  "max_bag_duration_s": Rule(low=0.0, note="0 = no split"), "topics": Rule(check=_check_topics),
                  "optional_topics": Rule(check=_check_topics), "next_bag": Rule(check=check_bag_name, settable=True)}


def qos(reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last",
        depth: int = 10) -> Qos:
    """A rosbag2 QoS profile from the names rclpy uses (lower case)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory[history.upper()], depth, QosReliability[reliability.upper()],
               QosDurability[durability.upper()], zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class BagWriter:
    """One bag directory; ``add_topic`` then ``write``; ``close`` writes the last split and metadata.yaml.

    ``max_bytes`` / ``max_duration_s``: start a new storage file when the current one holds that many
    bytes of messages / that span of log time (0: never), as ``ros2 bag record -b / -d``.
    ``flush_period_s``: longest span of received messages held only in memory.
    Thread-safe: the recorder adds topics from its discovery timer while its writer thread writes
    (a topic added during a split once met the closed writer).
    """

    def __init__(self, path: Path | str, max_bytes: int = 0, max_duration_s: float = 0.0,
                 flush_period_s: float = 1.0):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists: rosbag2 writes into a new directory; choose another "
                                  "output or remove it")
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise OSError(f"cannot create the bag directory {self.path}: {exc.strerror}: give an output "
                                     "on a writable disk") from None
        self.max_bytes, self.max_ns = int(max_bytes), int(max_duration_s * 1e9)
        self.flush_period_s = flush_period_s
        self._topics: dict[str, tuple[str, list[Qos]]] = {}
        self.written: dict[str, int] = {}
        self._flushed: dict[str, int] = {}  # ``written`` at the last flush
        self._removed = False               # the directory was removed while open (folder_removed)
        self.files: list[Path] = []   # closed storage files
        self._infos: list[dict] = []  # their rosbag2 metadata
        self._lock = threading.Lock()
        self._open_split()

    # -- splits --------------------------------------------------------------------------------
    def _open_split(self) -> None:
        self._split_dir = self.path / f"{self.path.name}_{len(self.files)}"
        self._writer = Writer(self._split_dir, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conn = {}
        for topic, (msgtype, offered) in self._topics.items():
            self._connect(topic, msgtype, offered)
        self._split_bytes, self._split_t0 = 0, None
        self._last_flush = time.monotonic()

    def _close_split(self) -> None:
        self._writer.close()
        self.files.append(_move_up(self._split_dir))
        self._infos.append(file_info(self.files[-1]))
        write_metadata(self.path, self._infos)

    def _connect(self, topic: str, msgtype: str, offered: list[Qos]) -> None:
        self._conn[topic] = self._writer.add_connection(topic, msgtype, typestore=_TYPESTORE,
                                                        offered_qos_profiles=offered)

    # -- recording -----------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, offered_qos: list[Qos] = ()) -> None:
        """``msgtype`` as ROS names it, e.g. 'sensor_msgs/msg/JointState'."""
        if msgtype not in _TYPESTORE.types:
            raise ValueError(f"{topic}: type {msgtype} is not in the ROS 2 Jazzy typestore; cannot record it")
        with self._lock:
            self._topics[topic] = (msgtype, list(offered_qos))
            self._connect(topic, msgtype, list(offered_qos))
            self.written[topic] = 0

    def has(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """``t_ns``: receive time, ns since the epoch (the bag's log time)."""
        with self._lock:
            self._write(topic, int(t_ns), data)

    def _write(self, topic: str, t_ns: int, data: bytes) -> None:
        if self._split_t0 is not None and (
                (self.max_bytes and self._split_bytes >= self.max_bytes)
                or (self.max_ns and t_ns - self._split_t0 >= self.max_ns)):
            self._close_split()
            self._open_split()
        if self._split_t0 is None:
            self._split_t0 = t_ns
        self._writer.write(self._conn[topic], t_ns, data)
        self._split_bytes += len(data) + MCAP_MESSAGE_OVERHEAD
        self.written[topic] += 1
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self._flush()

    def flush(self) -> None:
        """Write the pending chunk and push it to the disk (rosbags keeps up to 1 MiB in memory)."""
        with self._lock:
            self._flush()

    def _flush(self) -> None:
        storage = self._writer.storage
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
        self._last_flush = time.monotonic()
        self._flushed = dict(self.written)

    def close(self) -> None:
        with self._lock:
            self._close_split()
            self._flushed = dict(self.written)

    @property
    def flushed(self) -> dict[str, int]:
        """Of ``written``, how many reached the disk (the last flush's); none once the folder is gone."""
        return {} if self._removed else self._flushed

    def folder_removed(self) -> None:
        """The bag's directory was removed while the bag was open (its files stay writable, unlinked):
        nothing of it is on the disk. ``flushed`` is empty from now on, whatever flush another thread
        has under way or makes later."""
        self._removed = True


def _move_up(split_dir: Path) -> Path:
    """A closed rosbags bag BAG/BAG_i/ -> its storage file BAG/BAG_i.mcap."""
    dst = split_dir.parent / f"{split_dir.name}.mcap"
    (split_dir / dst.name).replace(dst)
    shutil.rmtree(split_dir)
    return dst


# -- metadata ----------------------------------------------------------------------------------
def file_info(mcap_file: Path) -> dict:
    """The rosbag2 metadata of one storage file, from its 'rosbag2' metadata record."""
    with open(mcap_file, "rb") as fh:
        for record in make_reader(fh).iter_metadata():
            if record.name == "rosbag2":
                return YAML(typ="safe").load(record.metadata["serialized_metadata"])
    raise ValueError(f"{mcap_file}: no rosbag2 metadata record; not a closed rosbag2 MCAP file "
                     f"(run `exo-bag recover {mcap_file.parent}`)")


def merge_info(infos: list[dict]) -> dict:
    """One bag's rosbag2_bagfile_information from its files' (in split order)."""
    used = [i for i in infos if i["message_count"]]
    start = min((i["starting_time"]["nanoseconds_since_epoch"] for i in used), default=0)
    end = max((i["starting_time"]["nanoseconds_since_epoch"] + i["duration"]["nanoseconds"] for i in used),
              default=0)
    topics: dict[str, dict] = {}
    for info in infos:
        for t in info["topics_with_message_count"]:
            name = t["topic_metadata"]["name"]
            entry = topics.setdefault(name, {"topic_metadata": t["topic_metadata"], "message_count": 0})
            entry["message_count"] += t["message_count"]
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [f["path"] for i in infos for f in i["files"]],
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(i["message_count"] for i in infos),
        "topics_with_message_count": list(topics.values()),
        "compression_format": "",
        "compression_mode": "",
        "files": [f for i in infos for f in i["files"]],
        "custom_data": None,
        "ros_distro": infos[0]["ros_distro"] if infos else "rosbags",
    }


def write_metadata(bag: Path, infos: list[dict]) -> dict:
    """(Re)write BAG/metadata.yaml from the storage files' metadata (file_info); returns what was written."""
    info = merge_info(infos)
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, text)
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(text.getvalue())
    tmp.replace(bag / "metadata.yaml")   # atomic: a crash leaves the previous metadata, never half of it
    return info


# -- recovery ----------------------------------------------------------------------------------
def _readable_records(mcap_file: Path) -> tuple[list, str]:
    """Schemas, channels and messages of a possibly truncated MCAP file, in file order, up to the
    first record that cannot be read; and why reading stopped ('' at a proper end)."""
    out = []
    with open(mcap_file, "rb") as fh:
        try:
            for record in StreamReader(fh, validate_crcs=True).records:
                if isinstance(record, (Schema, Channel, Message)):
                    out.append(record)
        except Exception as exc:   # truncated or torn record: everything before it is kept
            return out, f"{type(exc).__name__}: {exc}"
    return out, ""


def storage_files(bag: Path) -> list[Path]:
    """BAG/BAG_i.mcap in split order."""
    files = [p for p in bag.glob(f"{bag.name}_*.mcap") if re.fullmatch(rf"{re.escape(bag.name)}_\d+\.mcap", p.name)]
    return sorted(files, key=lambda p: int(p.stem.rsplit("_", 1)[1]))


def unclosed(bag: Path | str) -> list[Path]:
    """What a recorder still running, or killed, has left out of metadata.yaml: open splits
    (BAG/BAG_i/) and closed storage files that metadata.yaml does not list yet (a kill between a
    split's close and the metadata's rewrite). Empty for a bag that was closed."""
    bag = Path(bag)
    if not bag.is_dir():
        return []
    listed = set()
    if (bag / "metadata.yaml").exists():
        meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        listed = set(meta["relative_file_paths"])
    open_splits = [p for p in bag.iterdir() if p.is_dir() and re.fullmatch(rf"{re.escape(bag.name)}_\d+", p.name)]
    return sorted(open_splits) + [f for f in storage_files(bag) if f.name not in listed]


def closed_bag_problem(bag: Path | str) -> str | None:
    """None when ``bag`` is a closed bag; else one line saying what it is instead and what to do."""
    bag = Path(bag)
    if not bag.exists():
        return f"{bag}: no such directory (give the bag's directory: the recorder's output)"
    if not bag.is_dir():
        return f"{bag} is a file, not a bag: give the directory that holds its metadata.yaml"
    left = unclosed(bag)
    if not (bag / "metadata.yaml").exists() and not storage_files(bag) and not left:
        return f"{bag} holds no bag (no metadata.yaml, no {bag.name}_<i>.mcap storage files)"
    if not (bag / "metadata.yaml").exists() or left:
        return (f"{bag} is not closed (no metadata.yaml, or a split still open): if its recorder was killed, "
                f"run `exo-bag recover {bag}` first")
    return None


def recover(bag: Path | str) -> dict:
    """Make a bag whose recorder was killed readable: each unclosed split (BAG/BAG_i/BAG_i.mcap) is
    rewritten with what can be read of it into BAG/BAG_i.mcap, then metadata.yaml is rebuilt from
    all storage files. Returns {'recovered': {file: (messages, why reading stopped)}, 'info': ...}."""
    bag = Path(bag)
    if not bag.is_dir():
        raise FileNotFoundError(f"{bag}: no such bag directory")
    recovered = {}
    for split_dir in (p for p in unclosed(bag) if p.is_dir()):
        if not (split_dir / f"{split_dir.name}.mcap").exists():
            shutil.rmtree(split_dir)   # killed after the split's file was moved up: only rosbags' metadata left
            continue
        broken = split_dir.with_name(split_dir.name + ".broken")
        split_dir.rename(broken)
        records, why = _readable_records(broken / f"{split_dir.name}.mcap")
        schemas = {r.id: r for r in records if isinstance(r, Schema)}
        writer = Writer(split_dir, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        conns, n = {}, 0
        for r in records:
            if isinstance(r, Channel):
                conns[r.id] = writer.add_connection(
                    r.topic, schemas[r.schema_id].name, typestore=_TYPESTORE,
                    offered_qos_profiles=parse_qos(r.metadata.get("offered_qos_profiles", "[]")))
            elif isinstance(r, Message):
                writer.write(conns[r.channel_id], r.log_time, r.data)
                n += 1
        writer.close()
        recovered[f"{split_dir.name}.mcap"] = (n, why)
        _move_up(split_dir)
        shutil.rmtree(broken)
    files = storage_files(bag)
    if not files:
        raise FileNotFoundError(f"{bag}: no storage files {bag.name}_N.mcap; nothing to recover")
    return {"recovered": recovered, "info": write_metadata(bag, [file_info(f) for f in files])}
