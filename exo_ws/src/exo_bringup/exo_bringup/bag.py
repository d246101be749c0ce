"""rosbag2 bags of a walk, written with rosbags (rclpy-free).

MCAP storage, metadata version 9 (what ROS 2 Jazzy's rosbag2 writes and reads); the messages are
stored as received (serialized CDR) with their type's definition and hash from rosbags' Jazzy
typestore, the receive time in ns since the epoch as the log time, and the offered QoS of each
topic's publishers. Counts per topic what was handed in (received) and what was written.
"""
from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

BAG_VERSION = 9   # rosbag2 metadata version of ROS 2 Jazzy

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def qos(reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last",
        depth: int = 10) -> Qos:
    """A rosbag2 QoS profile from the names rclpy uses (lower case)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory[history.upper()], depth, QosReliability[reliability.upper()],
               QosDurability[durability.upper()], zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class BagWriter:
    """One bag directory; ``add_topic`` then ``write``; ``close`` writes metadata.yaml."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists: rosbag2 writes into a new directory; choose another "
                                  "output or remove it")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conn: dict[str, object] = {}
        self.written: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, offered_qos: list[Qos] = ()) -> None:
        """``msgtype`` as ROS names it, e.g. 'sensor_msgs/msg/JointState'."""
        if msgtype not in _TYPESTORE.types:
            raise ValueError(f"{topic}: type {msgtype} is not in the ROS 2 Jazzy typestore; cannot record it")
        self._conn[topic] = self._writer.add_connection(topic, msgtype, typestore=_TYPESTORE,
                                                        offered_qos_profiles=list(offered_qos))
        self.written[topic] = 0

    def has(self, topic: str) -> bool:
        return topic in self._conn

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self._writer.write(self._conn[topic], int(t_ns), data)
        self.written[topic] += 1

    def close(self) -> None:
        self._writer.close()
