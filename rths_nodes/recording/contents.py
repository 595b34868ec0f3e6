"""What one read of an MCAP recording holds: its definitions, metadata and, per topic, the
messages' log times, control steps and (for the topics asked for) payloads, decodable in bulk.
Filled by rths_nodes.recording.mcap_scan; read through rths_nodes.recording.reader."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import cdr
from .bulk import decode_rows
from .steps import StepAccount

DEFAULT_DT_CON_NS = 2_000_000               # Δt_con [ns] when the file does not record it
DEFAULT_EXCHANGE_EVERY = 5                  # N [-]


class RecordingError(ValueError):
    """A file that is not a readable rths/ROS 2 MCAP recording."""


class TruncatedRecordingWarning(UserWarning):
    """The file ends before its MCAP footer, or is damaged: only its readable prefix is used."""


@dataclass(frozen=True)
class SchemaRecord:
    id: int
    name: str                       # 'package/msg/Type'
    encoding: str                   # 'ros2msg', 'ros2idl', ...
    data: bytes                     # the definition text


@dataclass(frozen=True)
class ChannelRecord:
    id: int
    schema_id: int
    topic: str
    message_encoding: str           # 'cdr'
    metadata: dict[str, str]


@dataclass
class TopicData:
    """The messages of one topic, in file order."""

    topic: str
    type_name: str                  # schema name, '' when the channel has no schema
    log_time: np.ndarray            # [ns], int64
    step: np.ndarray                # control step k [-], int64
    order: np.ndarray               # position among all messages of the file [-], int64
    lengths: np.ndarray | None = None    # payload sizes [bytes]; None: payloads not kept
    buffer: np.ndarray | None = None     # the payloads back to back, uint8

    def __len__(self) -> int:
        return len(self.order)

    @property
    def kept(self) -> bool:
        return self.lengths is not None

    def _starts(self) -> np.ndarray:
        return np.concatenate(([0], np.cumsum(self.lengths)[:-1])).astype(np.int64)

    def payloads(self) -> list[bytes]:
        """The serialized messages, exactly as recorded."""
        if not self.kept:
            raise ValueError(f'{self.topic}: payloads were not read (ask for the topic)')
        data = self.buffer.tobytes()
        return [data[s:s + n] for s, n in zip(self._starts().tolist(), self.lengths.tolist())]

    def rows(self) -> np.ndarray | None:
        """The payloads as an (n, L) uint8 array if they all have one length L, else None."""
        if not self.kept or not len(self) or np.any(self.lengths != self.lengths[0]):
            return None
        return self.buffer.reshape(len(self), int(self.lengths[0]))

    def columns(self) -> dict[str, np.ndarray]:
        """{dotted field: values, one per message}: decoded in bulk when every payload has
        the same layout, else message by message (rths_nodes.cdr.decode)."""
        rows = self.rows()
        if rows is not None:
            try:
                return decode_rows(self.type_name, rows)
            except ValueError:
                pass
        decoded = [cdr.decode(self.type_name, p) for p in self.payloads()]
        if not decoded:
            return {}
        return {name: np.array([d[name] for d in decoded]) for name in decoded[0]}

    def decoded(self) -> list[cdr.Decoded]:
        """Each message decoded on its own (for the few variable ones, e.g. events)."""
        return [cdr.decode(self.type_name, p) for p in self.payloads()]


@dataclass
class McapContents:
    """What one read of a file found."""

    path: Path
    profile: str = ''
    library: str = ''
    schemas: dict[int, SchemaRecord] = field(default_factory=dict)
    channels: dict[int, ChannelRecord] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    topics: dict[str, TopicData] = field(default_factory=dict)
    message_count: int = 0
    truncated: str | None = None     # why the read stopped before the footer; None if whole
    account: StepAccount | None = None

    @property
    def cut(self) -> bool:
        return self.truncated is not None

    @property
    def dt_con_ns(self) -> int:
        return int(self.metadata.get('rths_run', {}).get('dt_con_ns', DEFAULT_DT_CON_NS))

    @property
    def exchange_every(self) -> int:
        return int(self.metadata.get('rths_run', {}).get('exchange_every',
                                                         DEFAULT_EXCHANGE_EVERY))

    def last_complete_step(self) -> int:
        return self.account.last_complete_step() if self.account else -1

    def channel(self, topic: str) -> ChannelRecord:
        for c in self.channels.values():
            if c.topic == topic:
                return c
        raise RecordingError(f'{self.path}: no topic {topic!r} (recorded topics: '
                             f'{", ".join(sorted(c.topic for c in self.channels.values()))})')

    def message_type(self, topic: str):
        """The installed Python class for a topic, checked against the file's own schema.

        Raises RecordingError if the type is not installed here, or if the recorded ros2msg
        text differs from the installed definition (the bytes would decode wrongly)."""
        from ..topics import message_class
        from .schema import message_definition
        channel = self.channel(topic)
        schema = self.schemas.get(channel.schema_id)
        name = schema.name if schema else ''
        try:
            cls = message_class(name)
        except (ImportError, AttributeError, ValueError):
            raise RecordingError(
                f'{self.path}: topic {topic!r} has schema {name!r}, whose message type is not '
                'installed here: cannot decode it (unknown schema)') from None
        if schema.encoding == 'ros2msg':
            try:
                installed = message_definition(name)
            except (OSError, LookupError, ValueError):
                installed = None
            if installed is not None and \
                    installed.strip() != schema.data.decode(errors='replace').strip():
                raise RecordingError(
                    f'{self.path}: topic {topic!r}: the recorded definition of {name} differs '
                    'from the installed one; the recording was made with another version of '
                    'the message')
        return cls

    @property
    def warning(self) -> str | None:
        """The one text every command prints for a cut file (None if the file is whole)."""
        if not self.cut:
            return None
        return cut_warning(self.path, self.truncated, self.message_count,
                           self.last_complete_step(), self.dt_con_ns)


def cut_warning(path, reason: str, messages: int, last_complete: int, dt_con_ns: int) -> str:
    where = (f'the last complete step is {last_complete} '
             f'(t = {last_complete * dt_con_ns / 1e9:.3f} s)'
             if last_complete >= 0 else 'no step is complete')
    return (f'{path}: recording ends early ({reason}); using its readable prefix of '
            f'{messages} messages: {where}')
