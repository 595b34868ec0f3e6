"""A small, fast MCAP writer for run recordings (MCAP format version 0).

The general-purpose `mcap` writer costs about 20 µs a message in Python; a run writes ten
messages every 2 ms step, so the recorder and the engine write their own MCAP here: each
message is one struct.pack into the current chunk.  Layout:

    magic, Header, Schema*, Channel*, Metadata* (un-chunked, so a truncated file can be read
    as a stream from the start), then Chunk (zstd) + its MessageIndex records, repeated;
    DataEnd; summary: Schema*, Channel*, Statistics, MetadataIndex*, ChunkIndex*,
    SummaryOffset*; Footer, magic.

Each chunk carries the CRC-32 of its uncompressed records; the data-section and summary
CRCs are 0 ("not computed"), which the specification allows.  Interoperability with
the `mcap`, `mcap-ros2-support` and `rosbags` readers is tested.
"""
from __future__ import annotations

import queue
import struct
import threading
import zlib
from collections import defaultdict
from typing import BinaryIO

import numpy as np
import zstandard

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 7, 8, 11, 12
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 13, 14, 15

_MESSAGE = struct.Struct('<BQHIQQ')       # opcode, length, channel, sequence, log, publish
MESSAGE_HEADER = np.dtype([('opcode', 'u1'), ('length', '<u8'), ('channel', '<u2'),
                           ('sequence', '<u4'), ('log_time', '<u8'),
                           ('publish_time', '<u8')])      # _MESSAGE as a record array's
BACKLOG = 16         # chunks the background writer may lag (a 500-step block fills ~5)
CHANNEL_OFFSET, SEQUENCE_OFFSET = 9, 11      # where they sit in a message record [bytes]
_RECORD = struct.Struct('<BQ')
_NO_TIME = 2 ** 64                         # above any log time: "no message yet"


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack('<I', len(data)) + data


def _string_map(mapping: dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in mapping.items())
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, content: bytes) -> bytes:
    return _RECORD.pack(opcode, len(content)) + content


def _index_entries(entries: list, blocks: bool) -> np.ndarray:
    """A chunk's (log time, offset) pairs of one channel, flat: add_message appends them as
    two ints, add_message_block (blocks: it did, in this chunk) as an (n, 2) array."""
    if not blocks:
        return np.array(entries, dtype=np.int64)
    return np.concatenate([np.asarray(e, dtype=np.int64).ravel() if isinstance(e, np.ndarray)
                           else np.array([e], dtype=np.int64) for e in entries])


class McapFileWriter:
    """Chunked MCAP writer; schemas and channels must be registered before messages."""

    def __init__(self, stream: BinaryIO, profile: str, library: str, chunk_size: int = 65536,
                 background: bool = False):
        """background: compress and write the chunks on a thread of their own (zstd and the
        file write release the GIL, so a second core takes them), at most BACKLOG chunks
        behind; the file's bytes are the same."""
        self._out = stream
        self._offset = 0
        self._chunk_size = chunk_size
        self._compressor = zstandard.ZstdCompressor(level=1)
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._metadata_index: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._chunk_count = 0
        self._new_chunk()
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))
        self._tasks: queue.Queue | None = None
        self._failure: BaseException | None = None
        if background:
            self._tasks = queue.Queue(maxsize=BACKLOG)
            self._worker = threading.Thread(target=self._work, name='mcap-writer', daemon=True)
            self._worker.start()

    def _work(self) -> None:
        """The background thread: the queued writes in order; after a failure, the rest are
        dropped (the failure is raised in the caller's thread)."""
        while True:
            task = self._tasks.get()
            if task is None:
                return
            if self._failure is None:
                try:
                    task[0](*task[1])
                except BaseException as exc:       # raised again by _do or finish
                    self._failure = exc

    def _do(self, function, *args) -> None:
        """function(*args) now, or queued for the background thread."""
        if self._failure is not None:
            raise OSError(f'MCAP writer: {self._failure}') from self._failure
        if self._tasks is None:
            function(*args)
        else:
            self._tasks.put((function, args))

    def _write(self, data: bytes) -> None:
        self._out.write(data)
        self._offset += len(data)

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        # per channel: log time and offset of each of its messages, flat
        self._chunk_index: dict[int, list[int]] = defaultdict(list)
        self._chunk_blocks = False       # add_message_block put index entries in it
        self._chunk_start = _NO_TIME
        self._chunk_end = 0

    # -- definitions ----------------------------------------------------------------------
    def register_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        record = _record(OP_SCHEMA, struct.pack('<H', schema_id) + _string(name)
                         + _string(encoding) + struct.pack('<I', len(data)) + data)
        self._schemas.append(record)
        self._do(self._write, record)

    def register_channel(self, channel_id: int, schema_id: int, topic: str, encoding: str,
                         metadata: dict[str, str]) -> None:
        record = _record(OP_CHANNEL, struct.pack('<HH', channel_id, schema_id) + _string(topic)
                         + _string(encoding) + _string_map(metadata))
        self._channels.append(record)
        self._do(self._write, record)

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        """A metadata record (written between chunks, indexed in the summary)."""
        self.flush_chunk()
        self._do(self._write_metadata, name, _record(OP_METADATA, _string(name)
                                                    + _string_map(metadata)))

    def _write_metadata(self, name: str, record: bytes) -> None:
        self._metadata_index.append(_record(OP_METADATA_INDEX, struct.pack(
            '<QQ', self._offset, len(record)) + _string(name)))
        self._write(record)

    # -- messages -------------------------------------------------------------------------
    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int,
                    data: bytes) -> None:
        chunk = self._chunk
        self._chunk_index[channel_id] += (log_time, len(chunk))
        chunk += _MESSAGE.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                               publish_time)
        chunk += data
        if log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        if len(chunk) >= self._chunk_size:
            self.flush_chunk()

    def add_message_block(self, block: np.ndarray, offsets: np.ndarray, channels: np.ndarray,
                          log_times: np.ndarray) -> None:
        """Message records already serialised back to back in `block` (uint8), as
        add_message would write them: record i at offsets[i] with its channel and log time.
        The chunks, their indexes and their boundaries come out as from add_message called
        once per record in order."""
        count = offsets.shape[0]
        ends = np.append(offsets[1:], block.shape[0])
        pieces = []       # per chunk this block fills: (first, last record, offset shift)
        first, filled = 0, len(self._chunk)
        while first < count:
            base = int(offsets[first])
            # the first record after which the chunk reaches its size, as add_message checks
            last = int(np.searchsorted(ends, base + self._chunk_size - filled, 'left'))
            last = min(last, count - 1)
            pieces.append((first, last, filled - base))
            filled = 0
            first = last + 1
        piece_of = np.searchsorted([last for _, last, _ in pieces], np.arange(count))
        entries = np.empty((count, 2), dtype=np.int64)      # (log time, offset in its chunk)
        entries[:, 0] = log_times
        entries[:, 1] = offsets + np.array([shift for _, _, shift in pieces])[piece_of]
        firsts = [first for first, _, _ in pieces]
        lasts = [last for _, last, _ in pieces]
        by_channel = []
        for channel in np.unique(channels):
            records = np.flatnonzero(channels == channel)
            by_channel.append((int(channel), entries[records], np.searchsorted(records, firsts),
                               np.searchsorted(records, lasts, 'right')))
        for p, (first, last, _) in enumerate(pieces):
            for channel, mine, low, high in by_channel:
                if high[p] > low[p]:
                    self._chunk_index[channel].append(mine[low[p]:high[p]])
                    self._chunk_blocks = True
            times = log_times[first:last + 1]
            self._chunk_start = min(self._chunk_start, int(times.min()))
            self._chunk_end = max(self._chunk_end, int(times.max()))
            self._chunk += block[int(offsets[first]):int(ends[last])].tobytes()
            if len(self._chunk) >= self._chunk_size:
                self.flush_chunk()

    def flush_chunk(self) -> None:
        """Compress and write the current chunk with its message indexes."""
        if not self._chunk:
            return
        start, end = self._chunk_start, self._chunk_end
        for channel_id, entries in self._chunk_index.items():
            count = len(entries) // 2 if not self._chunk_blocks else \
                sum(e.shape[0] if isinstance(e, np.ndarray) else 0.5 for e in entries)
            count = int(count)
            self._channel_counts[channel_id] += count
            self._message_count += count
        self._start_time = start if self._start_time is None else min(self._start_time, start)
        self._end_time = max(self._end_time, end)
        self._chunk_count += 1
        self._do(self._write_chunk, bytes(self._chunk), self._chunk_index, self._chunk_blocks,
                 start, end)
        self._new_chunk()

    def _write_chunk(self, raw: bytes, chunk_index: dict, blocks: bool, start: int,
                     end: int) -> None:
        compressed = self._compressor.compress(raw)
        content = struct.pack('<QQQI', start, end, len(raw), zlib.crc32(raw)) + _string('zstd') + \
            struct.pack('<Q', len(compressed)) + compressed
        chunk_offset = self._offset
        self._write(_record(OP_CHUNK, content))
        chunk_length = self._offset - chunk_offset
        index_offsets = {}
        index_start = self._offset
        for channel_id, entries in sorted(chunk_index.items()):
            index_offsets[channel_id] = self._offset
            body = _index_entries(entries, blocks).astype('<u8').tobytes()
            self._write(_record(OP_MESSAGE_INDEX, struct.pack('<HI', channel_id, len(body))
                                + body))
        offsets = b''.join(struct.pack('<HQ', c, o) for c, o in index_offsets.items())
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQ', start, end, chunk_offset, chunk_length) + struct.pack('<I', len(offsets))
            + offsets + struct.pack('<Q', self._offset - index_start) + _string('zstd')
            + struct.pack('<QQ', len(compressed), len(raw))))
        self._out.flush()

    # -- end ------------------------------------------------------------------------------
    def finish(self) -> None:
        self.flush_chunk()
        if self._tasks is not None:
            self._tasks.put(None)
            self._worker.join()
            self._tasks = None
            if self._failure is not None:
                raise OSError(f'MCAP writer: {self._failure}') from self._failure
        self._write(_record(OP_DATA_END, struct.pack('<I', 0)))
        summary_start = self._offset
        groups = []

        def group(opcode, records):
            if records:
                groups.append((opcode, self._offset, sum(len(r) for r in records)))
                for r in records:
                    self._write(r)

        group(OP_SCHEMA, self._schemas)
        group(OP_CHANNEL, self._channels)
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in sorted(self._channel_counts.items()))
        statistics = _record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQ', self._message_count, len(self._schemas), len(self._channels), 0,
            len(self._metadata_index), self._chunk_count, self._start_time or 0,
            self._end_time) + struct.pack('<I', len(counts)) + counts)
        group(OP_STATISTICS, [statistics])
        group(OP_METADATA_INDEX, self._metadata_index)
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        summary_offset_start = self._offset
        for opcode, start, length in groups:
            self._write(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', opcode, start, length)))
        self._write(_record(OP_FOOTER, struct.pack('<QQI', summary_start,
                                                   summary_offset_start, 0)))
        self._write(MAGIC)
        self._out.flush()
