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
import mmap
import os
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Iterator

import numpy as np

from .. import cdr
from .bulk import decode_rows
from .steps import StepAccount

EXIT_CUT_SHORT = 1          # exit status of every command that read a cut file's prefix
MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END = 7, 12, 15
_OPCODES = {1: 'header', 2: 'footer', 3: 'schema', 4: 'channel', 5: 'message', 6: 'chunk',
            7: 'message index', 8: 'chunk index', 9: 'attachment', 10: 'attachment index',
            11: 'statistics', 12: 'metadata', 13: 'metadata index', 14: 'summary offset',
            15: 'data end'}
_RECORD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQ')            # channel, sequence, log time (publish time follows)
_MESSAGE_HEAD = 9 + 22                      # record header + message fields before the data
_CHUNK = struct.Struct('<QQQI')             # start, end, uncompressed size, CRC-32
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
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


def cut_warning(path, reason: str, messages: int, last_complete: int, dt_con_ns: int) -> str:
    where = (f'the last complete step is {last_complete} '
             f'(t = {last_complete * dt_con_ns / 1e9:.3f} s)'
             if last_complete >= 0 else 'no step is complete')
    return (f'{path}: recording ends early ({reason}); using its readable prefix of '
            f'{messages} messages: {where}')


# -- parsing ------------------------------------------------------------------------------
def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError('string runs past its record')
    return bytes(buf[pos + 4:end]).decode(), end


def _string_map(buf, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end, pos, out = pos + 4 + n, pos + 4, {}
    while pos < end:
        key, pos = _string(buf, pos)
        out[key], pos = _string(buf, pos)
    return out, end


class _Damage(Exception):
    """The file cannot be read on from here; the message says why."""


class _Scan:
    """One pass over the records of a file."""

    def __init__(self, path: Path, keep: Callable[[str], bool] | None, head_only: bool):
        self.out = McapContents(path)
        self.keep = keep
        self.head_only = head_only
        self.footer = False
        self.parts: dict[int, list[tuple]] = {}     # channel -> [(log, step, order, lengths,
        #                                              payload bytes or None), ...]

    # records of any section
    def record(self, op: int, buf, start: int, end: int) -> None:
        if op == OP_SCHEMA:
            (sid,) = _U16.unpack_from(buf, start)
            name, p = _string(buf, start + 2)
            encoding, p = _string(buf, p)
            (n,) = _U32.unpack_from(buf, p)
            self.out.schemas.setdefault(sid, SchemaRecord(sid, name, encoding,
                                                          bytes(buf[p + 4:p + 4 + n])))
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from('<HH', buf, start)
            topic, p = _string(buf, start + 4)
            encoding, p = _string(buf, p)
            meta, _ = _string_map(buf, p)
            self.out.channels.setdefault(cid, ChannelRecord(cid, sid, topic, encoding, meta))
        elif op == OP_METADATA:
            name, p = _string(buf, start)
            self.out.metadata[name], _ = _string_map(buf, p)
        elif op == OP_HEADER:
            self.out.profile, p = _string(buf, start)
            self.out.library, _ = _string(buf, p)

    def records(self, buf, begin: int, end: int, where: str) -> list[tuple[int, int, int, int]]:
        """Walk the records of buf[begin:end]; handle definitions, return the messages as
        (channel, log time, payload start, payload end)."""
        found = []
        pos = begin
        while pos < end:
            if pos + 9 > end:
                raise _Damage(f'a record header is cut short at byte {pos}{where}')
            op, length = _RECORD.unpack_from(buf, pos)
            stop = pos + 9 + length
            if op == 0 or 0x10 <= op < 0x80:
                raise _Damage(f'unknown record (opcode {op}) at byte {pos}{where}')
            if stop > end:
                raise _Damage(f'the {_OPCODES.get(op, f"opcode {op}")} record at byte {pos}'
                              f'{where} needs {length} bytes, only {end - pos - 9} follow')
            if op == OP_MESSAGE:
                channel, _, log_time = _MESSAGE.unpack_from(buf, pos + 9)
                found.append((channel, log_time, pos + _MESSAGE_HEAD, stop))
            elif op in (OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_HEADER):
                try:
                    self.record(op, buf, pos + 9, stop)
                except (struct.error, ValueError, UnicodeDecodeError) as exc:
                    raise _Damage(f'a bad {_OPCODES[op]} record at byte {pos}{where} '
                                  f'({exc})') from None
            pos = stop
        return found

    def chunk(self, buf, start: int, end: int, at: int, offsets: np.ndarray | None) -> None:
        """Decompress and check one chunk, then count its messages: located from the message
        indexes that follow it when they account for every record, else record by record."""
        try:
            _, _, size, crc = _CHUNK.unpack_from(buf, start)
            compression, p = _string(buf, start + _CHUNK.size)
            (n,) = _U64.unpack_from(buf, p)
            data = buf[p + 8:p + 8 + n]
            if compression == '':
                raw = bytes(data)
            elif compression == 'zstd':
                import zstandard
                raw = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
            elif compression == 'lz4':
                import lz4.frame
                raw = lz4.frame.decompress(data)
            else:
                raise _Damage(f'the chunk at byte {at} uses compression {compression!r}')
        except _Damage:
            raise
        except Exception as exc:   # noqa: BLE001  the decompressors raise their own types
            raise _Damage(f'the chunk at byte {at} does not decompress '
                          f'({type(exc).__name__}: {exc})') from None
        if len(raw) != size or (crc and zlib.crc32(raw) != crc):
            raise _Damage(f'the chunk at byte {at} fails its CRC check')
        data = np.frombuffer(raw, dtype=np.uint8)
        found = _indexed_messages(data, offsets) if offsets is not None else None
        if found is None:          # walk the records: definitions inside, or no index
            found = self.records(raw, 0, len(raw), f' of the chunk at byte {at}')
        self.messages(data, found)

    def messages(self, data: np.ndarray, found) -> None:
        """Count (and keep) messages given as [(channel, log time, payload start, payload
        end)] or as those four arrays."""
        if not len(found) or self.head_only:
            return
        if isinstance(found, list):
            table = np.array(found, dtype=np.uint64).astype(np.int64)
            found = table[:, 0], table[:, 1], table[:, 2], table[:, 3] - table[:, 2]
        channel, log_time, starts, lengths = found
        order = self.out.message_count + np.arange(len(channel), dtype=np.int64)
        self.out.message_count += len(channel)
        steps = message_steps(data, starts, lengths, log_time, self.out.dt_con_ns)
        for cid in np.unique(channel).tolist():
            sel = np.flatnonzero(channel == cid)
            topic = self.out.channels[cid].topic if cid in self.out.channels else None
            payload = None
            if topic is not None and self.keep is not None and self.keep(topic):
                payload = data[_ranges(starts[sel], lengths[sel])]
            self.parts.setdefault(cid, []).append(
                (log_time[sel], steps[sel], order[sel], lengths[sel], payload))

    def run(self, buf) -> None:
        if len(buf) < len(MAGIC) or bytes(buf[:len(MAGIC)]) != MAGIC:
            raise RecordingError(f'{self.out.path}: not an MCAP file (no MCAP magic)')
        pos, end = len(MAGIC), len(buf)
        first = True
        try:
            while pos < end:
                if pos + 9 > end:
                    raise _Damage(f'a record header is cut short at byte {pos}')
                op, length = _RECORD.unpack_from(buf, pos)
                if first and op != OP_HEADER:
                    raise RecordingError(f'{self.out.path}: not an MCAP file (no header '
                                         'record)')
                first = False
                stop = pos + 9 + length
                if op == OP_CHUNK and stop <= end:
                    if self.head_only:
                        return
                    self.chunk(buf, pos + 9, stop, pos, _index_offsets(buf, stop, end))
                elif op == OP_FOOTER and stop <= end:
                    self.footer = True
                    return
                elif op == OP_DATA_END and stop <= end and self.head_only:
                    return
                else:
                    found = self.records(buf, pos, min(stop, end), '')
                    if found:               # a message outside any chunk
                        self.messages(np.frombuffer(bytes(buf[pos:stop]), dtype=np.uint8), [
                            (c, t, s - pos, e - pos) for c, t, s, e in found])
                pos = stop
            raise _Damage('no MCAP footer')
        except _Damage as exc:
            if first:
                raise RecordingError(f'{self.out.path}: not an MCAP file ({exc})') from None
            self.out.truncated = str(exc)

    def finish(self) -> McapContents:
        out = self.out
        schemas = out.schemas
        for cid, channel in sorted(out.channels.items()):
            parts = self.parts.get(cid, [])
            schema = schemas.get(channel.schema_id)

            def cat(i, dtype=np.int64):
                return np.concatenate([p[i] for p in parts]) if parts else np.zeros(0, dtype)
            kept = self.keep is not None and self.keep(channel.topic)
            data = TopicData(channel.topic, schema.name if schema else '', cat(0), cat(1),
                             cat(2))
            if kept:
                data.lengths = cat(3)
                data.buffer = cat(4, np.uint8)
            if channel.topic in out.topics:          # a second channel of the same topic
                data = _merge(out.topics[channel.topic], data)
            out.topics[channel.topic] = data
        out.account = StepAccount.from_steps(out.exchange_every,
                                             {n: d.step for n, d in out.topics.items()})
        return out


def _merge(a: TopicData, b: TopicData) -> TopicData:
    both = TopicData(a.topic, a.type_name or b.type_name,
                     *(np.concatenate((x, y)) for x, y in ((a.log_time, b.log_time),
                                                            (a.step, b.step),
                                                            (a.order, b.order))))
    if a.kept and b.kept:
        payloads = a.payloads() + b.payloads()
        index = np.argsort(both.order, kind='stable')
        payloads = [payloads[i] for i in index]
        both.lengths = np.array([len(p) for p in payloads], dtype=np.int64)
        both.buffer = np.frombuffer(b''.join(payloads), dtype=np.uint8)
    else:
        index = np.argsort(both.order, kind='stable')
    both.log_time, both.step, both.order = both.log_time[index], both.step[index], \
        both.order[index]
    return both


def _index_offsets(buf, pos: int, end: int) -> np.ndarray | None:
    """Offsets [bytes] of the messages in a chunk's records, from the MessageIndex records
    that follow the chunk at `pos` (None if there are none or they are malformed)."""
    parts = []
    while pos + 15 <= end:
        op, length = _RECORD.unpack_from(buf, pos)
        stop = pos + 9 + length
        if op != OP_MESSAGE_INDEX or stop > end:
            break
        (n,) = _U32.unpack_from(buf, pos + 11)
        if n % 16 or 6 + n != length:
            return None
        pairs = np.frombuffer(buf, dtype='<u8', count=n // 8, offset=pos + 15).copy()
        parts.append(pairs[1::2])                       # (log time, offset) pairs
        pos = stop
    if not parts:
        return None
    return np.sort(np.concatenate(parts)).astype(np.int64)


def _indexed_messages(data: np.ndarray, offsets: np.ndarray):
    """(channel, log time, payload start, payload length) of every message of a chunk's
    records `data` at `offsets`, or None unless those messages are all its records, back to
    back (then nothing else, no schema or channel, is in the chunk)."""
    if not offsets.size or offsets[0] != 0 or offsets[-1] + _MESSAGE_HEAD > len(data):
        return None
    if np.any(data[offsets] != OP_MESSAGE):
        return None
    ends = offsets + 9 + _gather(data, offsets + 1, 8, '<u8').astype(np.int64)
    if ends[-1] != len(data) or np.any(ends[:-1] != offsets[1:]) or \
            np.any(ends - offsets < _MESSAGE_HEAD):
        return None
    channel = _gather(data, offsets + 9, 2, '<u2').astype(np.int64)
    log_time = _gather(data, offsets + 15, 8, '<u8').astype(np.int64)
    starts = offsets + _MESSAGE_HEAD
    return channel, log_time, starts, ends - starts


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Indices of the concatenated ranges [start, start + length) [-]."""
    total = int(lengths.sum())
    if not total:
        return np.zeros(0, dtype=np.int64)
    shift = np.repeat(starts - np.concatenate(([0], np.cumsum(lengths)[:-1])), lengths)
    return np.arange(total, dtype=np.int64) + shift


def _gather(data: np.ndarray, at: np.ndarray, size: int, dtype: str) -> np.ndarray:
    return data[at[:, None] + np.arange(size)].copy().view(dtype).reshape(len(at))


def message_steps(data: np.ndarray, starts: np.ndarray, lengths: np.ndarray,
                  log_time: np.ndarray, dt_con_ns: int) -> np.ndarray:
    """Control step k of each message: the uint64 after its std_msgs/Header in the CDR bytes
    (every rths message starts so), or log time // Δt_con for a message that is not one."""
    steps = log_time // dt_con_ns
    ok = (lengths >= 16) & (data[np.minimum(starts + 1, len(data) - 1)] == 1)
    if not ok.any():
        return steps
    at = starts[ok]
    frame = _gather(data, at + 12, 4, '<u4').astype(np.int64)
    offset = 12 + 4 + frame                          # relative to the CDR body
    offset += (-offset) % 8
    fits = offset + 8 <= lengths[ok] - 4
    where = np.flatnonzero(ok)[fits]
    if where.size:
        steps[where] = _gather(data, starts[where] + 4 + offset[fits], 8, '<u8').astype(
            np.int64)
    return steps


# -- the API ------------------------------------------------------------------------------
def _scan(path: str | Path, topics, head_only: bool) -> McapContents:
    path = Path(path)
    if topics is None:
        keep = (lambda _: True)
    else:
        wanted = set(topics)
        keep = wanted.__contains__
    scan = _Scan(path, None if head_only else keep, head_only)
    try:
        with open(path, 'rb') as stream:
            size = path.stat().st_size
            if size < len(MAGIC):
                raise RecordingError(f'{path}: not an MCAP file ({size} bytes)')
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                scan.run(buf)
                if head_only and not scan.out.channels:
                    _summary_definitions(scan, buf)
    except OSError as exc:
        raise RecordingError(f'cannot read {path}: {exc.strerror or exc}') from None
    return scan.finish()


def _summary_definitions(scan: _Scan, buf) -> None:
    """Schemas and channels from the summary section (a writer that keeps its channels in
    the chunks), else from the first chunks."""
    end = len(buf) - len(MAGIC) - 29
    if end > 0 and bytes(buf[-len(MAGIC):]) == MAGIC and buf[end] == OP_FOOTER:
        (summary,) = _U64.unpack_from(buf, end + 9)
        if 0 < summary < end:
            try:
                scan.records(buf, summary, end, ' of the summary')
            except _Damage:
                pass
    if not scan.out.channels:
        scan.head_only = False
        scan.keep = (lambda _: False)
        truncated, scan.out.truncated = scan.out.truncated, None
        scan.run(buf)
        scan.out.truncated = truncated
        scan.parts.clear()
        scan.out.message_count = 0


def read_head(path: str | Path) -> McapContents:
    """Header, schemas, channels and the metadata written before the first chunk, without
    reading the messages (cheap: for checking arguments before a long read)."""
    return _scan(path, None, head_only=True)


def read_recording(path: str | Path, topics: Iterable[str] | None = None,
                   warn: bool = True) -> McapContents:
    """Read the whole file once; payloads of `topics` (default all) are kept, the step index
    of every message is counted.  A cut file gives its readable prefix, `cut` True and one
    TruncatedRecordingWarning (unless warn is False)."""
    contents = _scan(path, topics, head_only=False)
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
