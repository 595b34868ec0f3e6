"""One MCAP file per run, as rosbag2 writes it: profile 'ros2', schemas 'ros2msg', messages
'cdr', channel metadata 'offered_qos_profiles', log time = publish time = simulated time.

Messages are written as the serialized bytes they arrived as.  Chunks are small and flushed
to disk as they fill, so a killed recorder leaves a readable prefix of whole chunks.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..topics import EVENT, QOS_DEPTH, TOPICS
from .mcap_file import CHANNEL_OFFSET, SEQUENCE_OFFSET, McapFileWriter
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
                 chunk_size: int = 65536, topics=None, background: bool = False):
        """background: chunks compressed and written on a thread of their own
        (McapFileWriter), for a writer that must not wait for the disk."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, 'wb')
        self._writer = McapFileWriter(self._stream, PROFILE, 'rths_nodes', chunk_size,
                                      background)
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        schemas: dict[str, int] = {}
        qos = offered_qos_profiles()
        for name in (topics or TOPICS):
            type_name = TOPICS[name].type_name
            if type_name not in schemas:
                schemas[type_name] = len(schemas) + 1
                self._writer.register_schema(schemas[type_name], type_name, 'ros2msg',
                                             message_definition(type_name).encode())
            self._channels[name] = len(self._channels) + 1
            self._writer.register_channel(self._channels[name], schemas[type_name], name, 'cdr',
                                          {'offered_qos_profiles': qos})
            self._sequence[name] = 0
        for key, record in (metadata or {}).items():
            self._writer.add_metadata(key, record)
        self._stream.flush()
        self.closed = False

    @property
    def count(self) -> int:
        """Messages written so far."""
        return sum(self._sequence.values())

    def write(self, topic: str, time_ns: int, payload: bytes) -> None:
        """Record one serialized message with log/publish time = simulated time [ns]."""
        sequence = self._sequence[topic] = self._sequence[topic] + 1
        self._writer.add_message(self._channels[topic], sequence, time_ns, time_ns, payload)

    def write_block(self, block: np.ndarray, offsets: np.ndarray, topics: list[str],
                    topic_index: np.ndarray, log_times: np.ndarray) -> None:
        """Record messages already laid out as MCAP message records in `block` (uint8, see
        rths_nodes.message_rows), record i of topic topics[topic_index[i]] at offsets[i];
        their channel ids and sequence numbers (counting on from the topics' last) are
        written in here."""
        channels = np.array([self._channels[name] for name in topics], dtype=np.int64)
        for i, name in enumerate(topics):
            mine = np.flatnonzero(topic_index == i)
            first = self._sequence[name] + 1
            sequence = np.arange(first, first + mine.size, dtype='<u4')
            at = offsets[mine][:, None]
            block[at + CHANNEL_OFFSET + np.arange(2)] = \
                np.full(mine.size, channels[i], dtype='<u2').view(np.uint8).reshape(-1, 2)
            block[at + SEQUENCE_OFFSET + np.arange(4)] = sequence.view(np.uint8).reshape(-1, 4)
            self._sequence[name] += int(mine.size)
        self._writer.add_message_block(block, offsets, channels[topic_index], log_times)

    def flush(self) -> None:
        """Write the current chunk out (the recorder calls this every few hundred steps)."""
        self._writer.flush_chunk()

    def end_run(self, schedule, steps: int, node: str, end_reason: str) -> None:
        """Close the recording of a run stepped in one process (engine, reference): the
        `end` event of its last step in `node`'s name, then the rths_run_end metadata."""
        from ..messages import event_msg
        last = max(steps - 1, 0)
        self.write(EVENT, schedule.time_ns(last),
                   event_msg(schedule, last, node, 'end', end_reason))
        self.close({'rths_run_end': {'steps': str(steps), 'end_reason': end_reason}})

    def close(self, metadata: dict[str, dict[str, str]] | None = None) -> None:
        if self.closed:
            return
        for key, record in (metadata or {}).items():
            self._writer.add_metadata(key, record)
        self._writer.finish()
        self._stream.close()
        self.closed = True
