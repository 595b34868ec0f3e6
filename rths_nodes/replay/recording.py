"""A run's MCAP file opened for reading only: the ROS 2 profile checked, channels and schemas
described, messages in file order or grouped by control step, and a file cut short (a killed
run, a partial copy) read up to its last readable record with the shared warning that names
the last complete step (rths_nodes.recording.reader).

Opening reads only the file's head, so arguments can be checked against its topics before
the one pass over the messages (`load`), which every later question reuses.  The file is
opened 'rb' and never written.  Nothing here imports rclpy: payloads stay bytes, and the
step index comes straight from the CDR.
"""
from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import numpy as np
import yaml

from .. import topics as t
from ..recording.reader import (ChannelRecord, McapContents, RecordingError, SchemaRecord,
                                TruncatedRecordingWarning, read_head, read_recording)
from ..recording.steps import EXCHANGE_TOPICS, PER_STEP_TOPICS, StepAccount

log = logging.getLogger(__name__)

PROFILE = 'ros2'
SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')
MESSAGE_ENCODING = 'cdr'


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


class RecordedMessage(NamedTuple):
    topic: str
    log_time: int                   # [ns], simulated time
    step: int                       # control step k
    data: bytes                     # CDR payload exactly as recorded
    index: int                      # position in the file, from 1 [-]
    row: int = -1                   # position among the messages of its topic, from 0 [-]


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
    raises RecordingError naming the file and what is wrong.  `load` reads the messages.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f'{self.path}: no such file')
        head = self._head = read_head(self.path)
        self.profile: str | None = head.profile
        self.library: str = head.library
        if head.profile != PROFILE:
            raise RecordingError(
                f'{self.path}: MCAP profile is {head.profile!r}, not {PROFILE!r}: '
                'not a ROS 2 recording (rths and rosbag2 write profile ros2)')
        self.channels: dict[int, ChannelInfo] = {}
        self._describe(head)
        self.metadata: dict[str, dict[str, str]] = head.metadata
        self.truncated: str | None = None     # why the read stopped early, or None
        self.account: StepAccount | None = None
        self.message_count = 0
        self.contents: McapContents | None = None
        run = self.metadata.get('rths_run', {})
        self.dt_con_ns = int(run.get('dt_con_ns', 2_000_000))         # Δt_con [ns]
        self.exchange_every = int(run.get('exchange_every', 5))       # N [-]

    # -- the file's structure ---------------------------------------------------------------
    def _describe(self, contents: McapContents) -> None:
        for cid, record in sorted(contents.channels.items()):
            if cid not in self.channels:
                self.channels[cid] = self._channel_info(record, contents.schemas)

    def _channel_info(self, record: ChannelRecord, schemas: dict[int, SchemaRecord]
                      ) -> ChannelInfo:
        schema = schemas.get(record.schema_id)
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
        return ChannelInfo(record.id, record.topic, schema.name, schema.encoding,
                           record.message_encoding, schema.data.decode(errors='replace'),
                           dict(record.metadata))

    def topic_types(self) -> dict[str, str]:
        """{topic: 'package/msg/Type'} of every channel."""
        return {c.topic: c.type_name for c in self.channels.values()}

    def channel(self, topic: str) -> ChannelInfo:
        """The channel of a topic; an unknown name raises RecordingError listing the topics."""
        return self.channels[(self.contents or self._head).channel(topic).id]

    def check_topics(self, topics: Iterable[str] | None) -> list[str]:
        """The recorded topics named (all if None); an unknown name raises RecordingError."""
        if topics is None:
            return sorted(self.topic_types())
        return [self.channel(n).topic for n in topics]

    def message_type(self, topic: str):
        """The installed Python class for a topic, checked against the file's own schema
        (McapContents.message_type)."""
        self.channel(topic)
        return (self.contents or self._head).message_type(topic)

    # -- messages ---------------------------------------------------------------------------
    def load(self, topics: Iterable[str] | None = None) -> McapContents:
        """Read the file (once): payloads of `topics` (default all) kept, every message's step
        counted.  A later call that needs more topics reads again; a cut file warns once
        (TruncatedRecordingWarning) with the last complete step."""
        wanted = None if topics is None else set(topics)
        have = self.contents
        if have is not None:
            kept = {n for n, d in have.topics.items() if d.kept}
            if have.topics and (wanted is None and kept == set(have.topics)
                                or wanted is not None and wanted <= kept | _absent(have)):
                return have
            if wanted is not None:
                wanted |= kept
        first = have is None
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', TruncatedRecordingWarning)
            contents = read_recording(self.path, wanted)
        self.contents = contents
        self._describe(contents)
        self.metadata = contents.metadata
        self.truncated = contents.truncated
        self.account = contents.account
        self.message_count = contents.message_count
        if contents.cut and first:
            warnings.warn(contents.warning, TruncatedRecordingWarning, stacklevel=3)
        return contents

    def truncation_message(self) -> str | None:
        return self.contents.warning if self.contents else None

    def columns(self, topic: str) -> dict[str, np.ndarray]:
        """{dotted field: values} of every message of `topic`, in file order (decoded in
        bulk; see rths_nodes.recording.bulk)."""
        self.message_type(topic)
        return self.load([topic]).topics[topic].columns()

    def decoded(self, topic: str) -> list:
        """Each message of `topic` decoded on its own (rths_nodes.cdr.Decoded)."""
        self.message_type(topic)
        return self.load([topic]).topics[topic].decoded()

    def _selected(self, topics: Iterable[str] | None):
        contents = self.load(topics)
        names = set(contents.topics) if topics is None else set(topics)
        data = [d for n, d in contents.topics.items() if n in names and len(d)]
        if not data:
            return []
        order = np.concatenate([d.order for d in data])
        step = np.concatenate([d.step for d in data])
        entries = [(d.topic, time_ns, k, payload, row) for d in data
                   for row, (time_ns, k, payload) in enumerate(zip(
                       d.log_time.tolist(), d.step.tolist(), d.payloads()))]
        return order, step, entries

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """Every message (of `topics`, default all) in file order."""
        selected = self._selected(topics)
        if not selected:
            return
        order, _, entries = selected
        for i in np.argsort(order, kind='stable').tolist():
            topic, time_ns, k, payload, row = entries[i]
            yield RecordedMessage(topic, time_ns, k, payload, int(order[i]) + 1, row)

    def steps(self, topics: Iterable[str] | None = None
              ) -> Iterator[tuple[int, list[RecordedMessage]]]:
        """(k, messages of step k in file order) for every step, in step order.

        A graph recording holds messages in arrival order, which may interleave neighbouring
        steps; they are put back in step order (a stable sort on k, then file position)."""
        selected = self._selected(topics)
        if not selected:
            return
        order, step, entries = selected
        index = np.lexsort((order, step))
        sorted_steps = step[index]
        bounds = np.flatnonzero(np.diff(sorted_steps)) + 1
        for group in np.split(index, bounds):
            batch = []
            for i in group.tolist():
                topic, time_ns, k, payload, row = entries[i]
                batch.append(RecordedMessage(topic, time_ns, k, payload, int(order[i]) + 1,
                                             row))
            yield batch[0].step, batch

    def gap_report(self) -> dict[str, tuple[list[int], list[int]]]:
        """{topic: (missing steps, repeated steps)} up to the last step."""
        if self.account is None:
            self.load(())
        return {n: self.account.gaps(n) for n in self.account.checked_topics()}


def _absent(contents: McapContents) -> set[str]:
    """Topics a file does not have (asking for them needs no second read)."""
    return set(t.TOPICS) - set(contents.topics)


__all__ = ['ChannelInfo', 'EXCHANGE_TOPICS', 'PER_STEP_TOPICS', 'RecordedMessage', 'Recording',
           'RecordingError', 'StepAccount', 'TruncatedRecordingWarning', '_ranges']
