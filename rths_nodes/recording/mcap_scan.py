"""One linear pass over an MCAP file's records (format version 0): definitions and metadata
registered, each chunk decompressed once and CRC-checked, its messages located in bulk (from
the message indexes that follow it when they account for every record), every message's
control step read from its CDR bytes, payloads gathered for the topics asked for.  The first
damage (a record cut short, an unknown opcode, a chunk that fails its check) ends the pass:
what came before is the readable prefix."""
from __future__ import annotations

import mmap
import struct
import zlib
from pathlib import Path
from typing import Callable

import numpy as np

from .contents import ChannelRecord, McapContents, RecordingError, SchemaRecord, TopicData
from .steps import StepAccount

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


def scan_file(path: str | Path, topics, head_only: bool) -> McapContents:
    """One pass over the file at `path`: payloads kept for `topics` (None: all); with
    head_only, only the definitions and metadata before the first chunk."""
    path = Path(path)
    if topics is None:
        def keep(_topic: str) -> bool:
            return True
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
