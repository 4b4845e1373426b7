"""One trial as a rosbag2 bag in MCAP storage, written with the PyPI `rosbags` package. No ROS.

The recorder hands over each message as the CDR bytes it arrived as (a raw subscription), so
nothing is re-serialised; `rosbags` adds the message definitions of ROS 2 Jazzy (its typestore)
and writes metadata.yaml plus one .mcap, which `ros2 bag info` and Foxglove open.
"""

from __future__ import annotations

import shutil
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

#: rosbag2 version written (metadata.yaml `version`); rosbags writes 8 or 9, Jazzy reads 9.
BAG_VERSION: Literal[9] = 9
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def known_type(msgtype: str) -> bool:
    """Whether the Jazzy typestore has `msgtype` (e.g. nav_msgs/msg/Odometry)."""
    return msgtype in _TYPESTORE.fielddefs


class TrialBag:
    """A bag being written: `write(topic, t_ns, cdr)` from any thread, then `close()`."""

    def __init__(self, path: Path, topics: Mapping[str, str]) -> None:
        """`topics`: topic name -> message type (`pkg/msg/Name`). An old bag at `path` goes."""
        if path.exists():
            shutil.rmtree(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._lock = threading.Lock()
        self._writer: Writer | None = Writer(path, version=BAG_VERSION,
                                             storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {topic: self._writer.add_connection(topic, msgtype,
                                                                typestore=_TYPESTORE)
                             for topic, msgtype in topics.items()}
        self.counts = dict.fromkeys(topics, 0)

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        with self._lock:
            if self._writer is None:
                return
            self._writer.write(self._connections[topic], t_ns, data)
            self.counts[topic] += 1

    def close(self) -> None:
        """Write the summary and metadata.yaml; later writes are dropped."""
        with self._lock:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
