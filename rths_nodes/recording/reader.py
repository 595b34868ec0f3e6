"""Reading an MCAP recording: one linear pass, in bulk, tolerant of a cut (truncated) file.

Every command that reads a recording (`rths inspect`, `rths replay`, the run summary, the
bench readers of `rths sysid` and `rths diagnose`) reads it here:

    contents = read_recording(path, topics=[...])     # one pass over the file
    contents.topics['target/actuator_state'].columns()  # numpy columns, decoded in bulk
    contents.cut                                      # True if the file was cut short

The file is mapped read-only and never written.  Each chunk is decompressed once and its
CRC checked; the step index k of every message comes straight from its CDR bytes, for all
messages at once; payloads are kept only for the topics asked for.

A file cut short (a killed run, a partial copy, a damaged tail) is read up to its last whole
chunk: the result holds that readable prefix, `cut` is True, and one warning
(TruncatedRecordingWarning, text `cut_warning`) names the file, why it stops and the last
complete control step.  A command that used such a prefix exits with EXIT_CUT_SHORT; wrap
its entry point in `reports_cut_files` for that.
"""
from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Iterator

import numpy as np

from .contents import (DEFAULT_DT_CON_NS, DEFAULT_EXCHANGE_EVERY, ChannelRecord,
                       McapContents, RecordingError, SchemaRecord, TopicData,
                       TruncatedRecordingWarning, cut_warning)
from .mcap_scan import scan_file

__all__ = ['ChannelRecord', 'DEFAULT_DT_CON_NS', 'DEFAULT_EXCHANGE_EVERY', 'EXIT_CUT_SHORT',
           'McapContents', 'RecordingError', 'Ros2Message', 'SchemaRecord', 'TopicData',
           'TruncatedRecordingWarning', 'cut_warning', 'read_head', 'read_messages',
           'read_metadata', 'read_recording', 'read_ros2_messages', 'reports_cut_files',
           'run_end']

EXIT_CUT_SHORT = 1          # exit status of every command that read a cut file's prefix


def run_end(metadata: dict[str, dict[str, str]], cut: bool, events: list) -> str:
    """How a run ended, from its recording: stopped by a signal (the recorder's rths_run_end
    record names it), else its last `end` event, else the end_reason of rths_run_end, else
    why there is no end record: a cut file, or a run interrupted without saying how."""
    end = metadata.get('rths_run_end', {})
    if end.get('signal'):
        return f'interrupted by {end["signal"]} after {end.get("steps", "?")} steps'
    ends = [e for e in events if e.kind == 'end']
    if ends:
        return ends[-1].reason
    if end.get('end_reason'):
        return end['end_reason']
    if cut:
        return 'incomplete recording (the file is cut short; no end record)'
    return 'interrupted (no end record)'


# -- the API ------------------------------------------------------------------------------
def read_head(path: str | Path) -> McapContents:
    """Header, schemas, channels and the metadata written before the first chunk, without
    reading the messages (cheap: for checking arguments before a long read)."""
    return scan_file(path, None, head_only=True)


def read_recording(path: str | Path, topics: Iterable[str] | None = None,
                   warn: bool = True) -> McapContents:
    """Read the whole file once; payloads of `topics` (default all) are kept, the step index
    of every message is counted.  A cut file gives its readable prefix, `cut` True and one
    TruncatedRecordingWarning (unless warn is False)."""
    contents = scan_file(path, topics, head_only=False)
    if contents.cut:
        _note_cut(contents)
        if warn:
            warnings.warn(contents.warning, TruncatedRecordingWarning, stacklevel=2)
    return contents


def read_messages(path: str | Path, topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log_time [ns], serialized payload) for every message of `topics` (default
    all), in file order."""
    contents = read_recording(path, topics)
    wanted = [d for d in contents.topics.values() if d.kept and len(d)]
    if not wanted:
        return
    order = np.concatenate([d.order for d in wanted])
    entries = [(d.topic, t, p) for d in wanted
               for t, p in zip(d.log_time.tolist(), d.payloads())]
    for i in np.argsort(order, kind='stable').tolist():
        yield entries[i]


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The file's metadata records (a killed run has those written at its start)."""
    return read_recording(path, topics=(), warn=False).metadata


class Ros2Message:
    """One message as mcap_ros2.reader.read_ros2_messages yields it: schema, channel,
    log_time_ns [ns], data (CDR bytes) and ros_msg, decoded with the file's own schema (as
    mcap_ros2 does, so an older message layout still reads) when first asked for."""

    __slots__ = ('schema', 'channel', 'log_time_ns', 'data', '_decode', '_msg')

    def __init__(self, schema: SchemaRecord | None, channel: ChannelRecord, log_time_ns: int,
                 data: bytes, decode: Callable[[bytes], object]):
        self.schema, self.channel = schema, channel
        self.log_time_ns, self.data = log_time_ns, data
        self._decode, self._msg = decode, None

    @property
    def ros_msg(self):
        if self._msg is None:
            self._msg = self._decode(self.data)
        return self._msg


class _SchemaDecoder:
    """bytes -> message object of one channel, built (once) from the file's own schema."""

    def __init__(self, schema: SchemaRecord | None, channel: ChannelRecord):
        self.schema, self.channel, self.decoder = schema, channel, None

    def __call__(self, data: bytes):
        if self.decoder is None:
            self.decoder = self._build()
        return self.decoder(data)

    def _build(self):
        schema, channel = self.schema, self.channel
        if schema is None:
            raise RecordingError(f'{channel.topic}: the channel has no schema to decode it')
        with warnings.catch_warnings():   # mcap_ros2's import warns about its ROS 1 twin
            warnings.simplefilter('ignore', DeprecationWarning)
            from mcap.records import Schema
            from mcap_ros2.decoder import DecoderFactory
        found = DecoderFactory().decoder_for(channel.message_encoding, Schema(
            id=schema.id, name=schema.name, encoding=schema.encoding, data=schema.data))
        if found is None:
            raise RecordingError(f'{channel.topic}: cannot decode {schema.encoding!r} schema '
                                 f'{schema.name!r} with message encoding '
                                 f'{channel.message_encoding!r}')
        return found


def read_ros2_messages(source: str | Path | BinaryIO, topics: Iterable[str] | None = None
                       ) -> Iterator[Ros2Message]:
    """Drop-in for mcap_ros2.reader.read_ros2_messages (path or binary file, optional topics)
    that reads a cut file to its readable prefix with the shared warning instead of raising.

    Messages come in file order."""
    path = source if isinstance(source, (str, os.PathLike)) else source.name
    contents = read_recording(path, topics)
    by_topic = {c.topic: c for c in contents.channels.values()}
    items = []
    for data in contents.topics.values():
        if not data.kept:
            continue
        channel = by_topic[data.topic]
        schema = contents.schemas.get(channel.schema_id)
        decode = _SchemaDecoder(schema, channel)
        for order, log_time, payload in zip(data.order.tolist(), data.log_time.tolist(),
                                            data.payloads()):
            items.append((order, schema, channel, log_time, payload, decode))
    items.sort(key=lambda item: item[0])
    for _, schema, channel, log_time, payload, decode in items:
        yield Ros2Message(schema, channel, log_time, payload, decode)


# -- exit status --------------------------------------------------------------------------
_trackers: list[list[str]] = []


def _note_cut(contents: McapContents) -> None:
    for tracker in _trackers:
        tracker.append(str(contents.path))


def reports_cut_files(run: Callable[..., int]) -> Callable[..., int]:
    """Decorate a command's entry point: warnings print as one 'rths: warning: ...' line,
    and if it read a cut file and would exit 0, it exits EXIT_CUT_SHORT instead (any other
    status is kept)."""
    @functools.wraps(run)
    def wrapped(*args, **kwargs):
        from ..cli import warning_line
        cut: list[str] = []
        _trackers.append(cut)
        saved, warnings.formatwarning = warnings.formatwarning, warning_line
        try:
            code = int(run(*args, **kwargs) or 0)
        finally:
            warnings.formatwarning = saved
            _trackers.remove(cut)
        return EXIT_CUT_SHORT if cut and code == 0 else code
    return wrapped
