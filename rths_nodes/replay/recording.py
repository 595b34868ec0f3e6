"""A run's MCAP file opened for reading only: the ROS 2 profile checked, channels and schemas
described, messages streamed in file order or grouped by control step, and a file cut short
(a killed run, a partial copy) read up to its last readable record with a warning that names
the last complete step.

The file is opened 'rb' and never written.  Nothing here imports rclpy: payloads stay bytes,
and the step index comes straight from the CDR (rths_nodes.recording.cdr).
"""
from __future__ import annotations

import heapq
import logging
import warnings
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import yaml
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .. import topics as t
from ..recording.cdr import stamp_and_step
from ..recording.reader import RecordingError
from ..recording.schema import message_definition

log = logging.getLogger(__name__)

PROFILE = 'ros2'
SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')
MESSAGE_ENCODING = 'cdr'
# Topics with exactly one message per control step, and those of the host exchange (every N
# steps; fairlead_force carries two at step 0: the initial force and the first answer).
PER_STEP_TOPICS = (t.STEP, t.BODY_STATE, t.FORCE_COMMAND, t.ACTUATOR_STATE, t.BODY_WRENCH)
EXCHANGE_TOPICS = (t.FAIRLEAD_STATE, t.FAIRLEAD_FORCE)
# How far (in steps) a graph recording's arrival order may lag behind step order: the loop
# QoS depth bounds how many steps any topic can have in flight.
REORDER_WINDOW = t.QOS_DEPTH


class TruncatedRecordingWarning(UserWarning):
    """The file ends before its MCAP footer: only its readable prefix is used."""


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    type_name: str                  # schema name, 'package/msg/Type'
    schema_encoding: str
    message_encoding: str
    schema_text: str
    metadata: dict[str, str]

    def qos(self) -> dict:
        """The first offered QoS profile (rosbag2 YAML), {} if the channel has none."""
        text = self.metadata.get('offered_qos_profiles', '')
        if not text:
            return {}
        profiles = yaml.safe_load(text)
        return profiles[0] if isinstance(profiles, list) and profiles else {}


@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    log_time: int                   # [ns], simulated time
    step: int                       # control step k
    data: bytes                     # CDR payload exactly as recorded
    index: int                      # position in the file [-]


@dataclass
class StepAccount:
    """Which steps the messages read so far cover, per topic (for 'missing or repeated')."""

    exchange_every: int
    counts: dict[str, dict[int, int]] = field(default_factory=lambda: defaultdict(
        lambda: defaultdict(int)))

    def add(self, topic: str, step: int) -> None:
        self.counts[topic][step] += 1

    def expected(self, topic: str, step: int) -> int:
        """How many messages a complete recording holds for `topic` at control step k."""
        if topic in PER_STEP_TOPICS:
            return 1
        if topic in EXCHANGE_TOPICS:
            if step % self.exchange_every:
                return 0
            return 2 if topic == t.FAIRLEAD_FORCE and step == 0 else 1
        return 0

    def checked_topics(self) -> list[str]:
        return [n for n in PER_STEP_TOPICS + EXCHANGE_TOPICS if self.counts.get(n)]

    def last_step(self) -> int:
        """Highest control step any checked topic reached (-1 if none)."""
        return max((max(self.counts[n]) for n in self.checked_topics()), default=-1)

    def complete(self, step: int) -> bool:
        return all(self.counts[n].get(step, 0) >= self.expected(n, step)
                   for n in self.checked_topics())

    def last_complete_step(self) -> int:
        """Largest k such that steps 0..k are all complete (-1 if step 0 is not)."""
        k = -1
        while k + 1 <= self.last_step() and self.complete(k + 1):
            k += 1
        return k

    def gaps(self, topic: str, last: int | None = None) -> tuple[list[int], list[int]]:
        """(missing steps, repeated steps) of one checked topic over 0..last."""
        last = self.last_step() if last is None else last
        have = self.counts[topic]
        missing, repeated = [], []
        for k in range(last + 1):
            want, got = self.expected(topic, k), have.get(k, 0)
            if got < want:
                missing.append(k)
            elif got > want:
                repeated.append(k)
        repeated += sorted(k for k in have if k > last and have[k] > self.expected(topic, k))
        return missing, repeated


def _ranges(steps: list[int]) -> str:
    """[1, 2, 3, 7] -> '1-3, 7'."""
    parts, start = [], None
    for i, k in enumerate(steps):
        if start is None:
            start = k
        if i + 1 == len(steps) or steps[i + 1] != k + 1:
            parts.append(f'{start}' if start == k else f'{start}-{k}')
            start = None
    return ', '.join(parts)


class Recording:
    """One recorded run, read-only.

    Opening reads the file's head (header, metadata, schemas, channels) and checks it is a
    ROS 2 MCAP (profile 'ros2', schemas 'ros2msg'/'ros2idl', messages 'cdr'); anything else
    raises RecordingError naming the file and what is wrong.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f'{self.path}: no such file')
        self.profile: str | None = None
        self.library: str = ''
        self.channels: dict[int, ChannelInfo] = {}
        self._schemas: dict[int, Schema] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.truncated: str | None = None     # why the last read stopped early, or None
        self.account: StepAccount | None = None
        self.message_count = 0
        self._scan_head_and_metadata()
        run = self.metadata.get('rths_run', {})
        self.dt_con_ns = int(run.get('dt_con_ns', 2_000_000))         # Δt_con [ns]
        self.exchange_every = int(run.get('exchange_every', 5))       # N [-]

    # -- the file's structure ---------------------------------------------------------------
    def _records(self, emit_chunks: bool) -> Iterator:
        """Records in file order; a read error ends the stream and sets self.truncated."""
        self.truncated = None
        try:
            with open(self.path, 'rb') as stream:
                reader = StreamReader(stream, skip_magic=False, emit_chunks=emit_chunks,
                                      validate_crcs=True)
                footer = False
                try:
                    for record in reader.records:
                        if isinstance(record, Footer):
                            footer = True
                        yield record
                except Exception as exc:   # noqa: BLE001  mcap raises many types on a bad file
                    self.truncated = f'{type(exc).__name__}: {exc}'.rstrip(': ') \
                        + f' after byte {stream.tell()}'
                    return
                if not footer:
                    self.truncated = 'no MCAP footer'
        except OSError as exc:
            raise RecordingError(f'cannot read {self.path}: {exc.strerror}') from None

    def _scan_head_and_metadata(self) -> None:
        first = True
        for record in self._records(emit_chunks=True):
            if first:
                first = False
                if not isinstance(record, Header):
                    raise RecordingError(f'{self.path}: not an MCAP file (no header record)')
                self.profile, self.library = record.profile, record.library
                if record.profile != PROFILE:
                    raise RecordingError(
                        f'{self.path}: MCAP profile is {record.profile!r}, not {PROFILE!r}: '
                        'not a ROS 2 recording (rths and rosbag2 write profile ros2)')
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, (Schema, Channel)):
                self._register(record)
        if first:
            raise RecordingError(f'{self.path}: not an MCAP file ({self.truncated})')
        if self.truncated and not self.channels:
            # channels live in the first chunk; read it to describe the file
            for record in self._records(emit_chunks=False):
                if isinstance(record, (Schema, Channel)):
                    self._register(record)
                elif isinstance(record, Message):
                    break

    def _register(self, record) -> None:
        if isinstance(record, Schema):
            self._schemas[record.id] = record
            return
        if record.id in self.channels:
            return
        schema = self._schemas.get(record.schema_id)
        if schema is None:
            raise RecordingError(f'{self.path}: channel {record.topic!r} refers to schema '
                                 f'{record.schema_id}, which the file does not define')
        if schema.encoding not in SCHEMA_ENCODINGS:
            raise RecordingError(
                f'{self.path}: channel {record.topic!r} has schema encoding '
                f'{schema.encoding!r}; a ROS 2 recording uses {" or ".join(SCHEMA_ENCODINGS)}')
        if record.message_encoding != MESSAGE_ENCODING:
            raise RecordingError(
                f'{self.path}: channel {record.topic!r} has message encoding '
                f'{record.message_encoding!r}; a ROS 2 recording uses {MESSAGE_ENCODING!r}')
        self.channels[record.id] = ChannelInfo(
            record.id, record.topic, schema.name, schema.encoding, record.message_encoding,
            schema.data.decode(errors='replace'), dict(record.metadata))

    def topic_types(self) -> dict[str, str]:
        """{topic: 'package/msg/Type'} of every channel."""
        return {c.topic: c.type_name for c in self.channels.values()}

    def channel(self, topic: str) -> ChannelInfo:
        for c in self.channels.values():
            if c.topic == topic:
                return c
        raise RecordingError(f'{self.path}: no topic {topic!r} (recorded topics: '
                             f'{", ".join(sorted(self.topic_types()))})')

    def check_topics(self, topics: Iterable[str] | None) -> list[str]:
        """The recorded topics named (all if None); an unknown name raises RecordingError."""
        if topics is None:
            return sorted(self.topic_types())
        return [self.channel(n).topic for n in topics]

    def message_type(self, topic: str):
        """The installed Python class for a topic, checked against the file's own schema.

        Raises RecordingError if the type is not installed here, or if the recorded ros2msg
        text differs from the installed definition (the bytes would decode wrongly)."""
        channel = self.channel(topic)
        try:
            cls = t.message_class(channel.type_name)
        except (ImportError, AttributeError, ValueError):
            raise RecordingError(
                f'{self.path}: topic {topic!r} has schema {channel.type_name!r}, whose message '
                'type is not installed here: cannot decode it (unknown schema)') from None
        if channel.schema_encoding == 'ros2msg':
            try:
                installed = message_definition(channel.type_name)
            except (OSError, LookupError, ValueError):
                installed = None
            if installed is not None and installed.strip() != channel.schema_text.strip():
                raise RecordingError(
                    f'{self.path}: topic {topic!r}: the recorded definition of '
                    f'{channel.type_name} differs from the installed one; the recording was '
                    'made with another version of the message')
        return cls

    # -- messages ---------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """Every message (of `topics`, default all) in file order.

        On a file cut short, stops at its last readable record and warns
        (TruncatedRecordingWarning) with the last complete step."""
        wanted = set(topics) if topics is not None else None
        self.account = StepAccount(self.exchange_every)
        channels: dict[int, ChannelInfo] = dict(self.channels)
        index = 0
        for record in self._records(emit_chunks=False):
            if isinstance(record, (Schema, Channel)):
                self._register(record)
                if isinstance(record, Channel):
                    channels[record.id] = self.channels[record.id]
                continue
            if not isinstance(record, Message):
                continue
            channel = channels.get(record.channel_id)
            if channel is None:
                continue
            try:
                _, step = stamp_and_step(record.data)
            except Exception:   # noqa: BLE001  not an rths message: its step from the time
                step = record.log_time // self.dt_con_ns
            self.account.add(channel.topic, step)
            index += 1
            if wanted is None or channel.topic in wanted:
                yield RecordedMessage(channel.topic, record.log_time, step, record.data, index)
        self.message_count = index
        if self.truncated:
            warnings.warn(self.truncation_message(), TruncatedRecordingWarning, stacklevel=2)

    def truncation_message(self) -> str:
        last = self.account.last_complete_step() if self.account else -1
        where = (f'the last complete step is {last} (t = {last * self.dt_con_ns / 1e9:.3f} s)'
                 if last >= 0 else 'no step is complete')
        return (f'{self.path}: recording ends early ({self.truncated}); using its readable '
                f'prefix of {self.message_count} messages: {where}')

    def steps(self, topics: Iterable[str] | None = None, window: int = REORDER_WINDOW
              ) -> Iterator[tuple[int, list[RecordedMessage]]]:
        """(k, messages of step k in file order) for every step, in step order.

        A graph recording holds messages in arrival order, which may interleave neighbouring
        steps; a bounded reorder buffer of `window` steps restores step order."""
        pending: dict[int, list[RecordedMessage]] = {}
        heap: list[int] = []
        newest, emitted, late = -1, -1, 0
        for msg in self.messages(topics):
            if msg.step <= emitted:
                late += 1
            if msg.step not in pending:
                pending[msg.step] = []
                heapq.heappush(heap, msg.step)
            pending[msg.step].append(msg)
            newest = max(newest, msg.step)
            while heap and heap[0] < newest - window:
                k = heapq.heappop(heap)
                emitted = max(emitted, k)
                yield k, pending.pop(k)
        while heap:
            k = heapq.heappop(heap)
            yield k, pending.pop(k)
        if late:
            log.warning('%s: %d messages arrived more than %d steps late and are out of step '
                        'order', self.path, late, window)

    def gap_report(self) -> dict[str, tuple[list[int], list[int]]]:
        """After a full read: {topic: (missing steps, repeated steps)} up to the last step."""
        if self.account is None:
            for _ in self.messages():
                pass
        return {n: self.account.gaps(n) for n in self.account.checked_topics()}


__all__ = ['ChannelInfo', 'PER_STEP_TOPICS', 'EXCHANGE_TOPICS', 'RecordedMessage', 'Recording',
           'RecordingError', 'StepAccount', 'TruncatedRecordingWarning', '_ranges']
