"""One MCAP file per run, as rosbag2 writes it: profile 'ros2', schemas 'ros2msg', messages
'cdr', channel metadata 'offered_qos_profiles', log time = publish time = simulated time.

Messages are written as the serialized bytes they arrived as.  Chunks are small and flushed
to disk as they fill, so a killed recorder leaves a readable prefix of whole chunks.
"""
from __future__ import annotations

import os
from pathlib import Path

from mcap.writer import CompressionType, Writer

from ..topics import QOS_DEPTH, TOPICS
from .schema import message_definition

PROFILE = 'ros2'


def offered_qos_profiles(depth: int = QOS_DEPTH) -> str:
    """The loop QoS in rosbag2's (Jazzy) YAML form."""
    infinite = '    sec: 9223372036\n    nsec: 854775807\n'
    return (f'- history: keep_last\n  depth: {depth}\n  reliability: reliable\n'
            '  durability: volatile\n'
            f'  deadline:\n{infinite}  lifespan:\n{infinite}  liveliness: automatic\n'
            f'  liveliness_lease_duration:\n{infinite}'
            '  avoid_ros_namespace_conventions: false\n')


class RunWriter:
    """Append-only MCAP writer for the run's topics."""

    def __init__(self, path: str | os.PathLike, metadata: dict[str, dict[str, str]] | None = None,
                 chunk_size: int = 262144, topics=None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, 'wb')
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library='rths_nodes')
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        schemas: dict[str, int] = {}
        qos = offered_qos_profiles()
        for name in (topics or TOPICS):
            topic = TOPICS[name]
            if topic.type_name not in schemas:
                schema_name = topic.type_name
                schemas[topic.type_name] = self._writer.register_schema(
                    schema_name, 'ros2msg', message_definition(topic.type_name).encode())
            self._channels[name] = self._writer.register_channel(
                name, 'cdr', schemas[topic.type_name], {'offered_qos_profiles': qos})
            self._sequence[name] = 0
        for key, record in (metadata or {}).items():
            self._writer.add_metadata(key, record)
        self._stream.flush()
        self.count = 0
        self.closed = False

    def write(self, topic: str, time_ns: int, payload: bytes) -> None:
        """Record one serialized message with log/publish time = simulated time [ns]."""
        self._sequence[topic] += 1
        self._writer.add_message(self._channels[topic], time_ns, payload, time_ns,
                                 self._sequence[topic])
        self.count += 1

    def flush(self) -> None:
        self._stream.flush()

    def close(self, metadata: dict[str, dict[str, str]] | None = None) -> None:
        if self.closed:
            return
        for key, record in (metadata or {}).items():
            self._writer.add_metadata(key, record)
        self._writer.finish()
        self._stream.close()
        self.closed = True
