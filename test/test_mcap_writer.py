"""The MCAP writer's block and background paths give the file that one add_message per
message, written in the caller's thread, gives; a failing disk is reported, not lost."""
import io

import numpy as np
import pytest

from rths_nodes.recording.mcap_file import MESSAGE_HEADER, OP_MESSAGE, McapFileWriter

CHANNELS = (1, 2, 3)


def _messages(n=700, seed=4):
    """(channel, sequence, log time, payload) of n messages of varied sizes."""
    rng = np.random.default_rng(seed)
    sequence = {c: 0 for c in CHANNELS}
    out = []
    for i in range(n):
        channel = CHANNELS[int(rng.integers(len(CHANNELS)))]
        sequence[channel] += 1
        payload = rng.integers(0, 256, int(rng.integers(8, 300)), dtype=np.uint8).tobytes()
        out.append((channel, sequence[channel], 1000 * i, payload))
    return out


def _writer(stream, background=False):
    writer = McapFileWriter(stream, 'ros2', 'test', chunk_size=4096, background=background)
    writer.register_schema(1, 'a/msg/B', 'ros2msg', b'float64 x')
    for channel in CHANNELS:
        writer.register_channel(channel, 1, f'/t{channel}', 'cdr', {})
    return writer


def _one_by_one(messages, background=False) -> tuple[bytes, int]:
    """The file and its number of chunks."""
    stream = io.BytesIO()
    writer = _writer(stream, background)
    for channel, sequence, time, payload in messages:
        writer.add_message(channel, sequence, time, time, payload)
    writer.add_metadata('end', {'k': 'v'})
    writer.finish()
    return stream.getvalue(), writer._chunk_count


def _as_blocks(messages, sizes) -> bytes:
    stream = io.BytesIO()
    writer = _writer(stream, background=True)
    start = 0
    for size in sizes:
        part = messages[start:start + size]
        start += size
        records, offsets, at = [], [], 0
        for channel, sequence, time, payload in part:
            header = np.zeros(1, MESSAGE_HEADER)
            header['opcode'], header['length'] = OP_MESSAGE, MESSAGE_HEADER.itemsize - 9 + \
                len(payload)
            header['channel'], header['sequence'] = channel, sequence
            header['log_time'] = header['publish_time'] = time
            records.append(header.tobytes() + payload)
            offsets.append(at)
            at += len(records[-1])
        writer.add_message_block(np.frombuffer(b''.join(records), dtype=np.uint8).copy(),
                                 np.array(offsets), np.array([m[0] for m in part]),
                                 np.array([m[2] for m in part]))
    writer.add_metadata('end', {'k': 'v'})
    writer.finish()
    return stream.getvalue()


def test_blocks_and_the_background_thread_write_the_same_file_as_one_message_at_a_time():
    messages = _messages()
    reference, chunks = _one_by_one(messages)
    assert chunks >= 10
    assert _one_by_one(messages, background=True) == (reference, chunks)
    # blocks that start mid-chunk, span several chunks, or hold a single message
    assert _as_blocks(messages, [1, 37, 300, 2, 360]) == reference


class _FailingDisk(io.BytesIO):
    def __init__(self, fail_after):
        super().__init__()
        self.fail_after = fail_after

    def write(self, data):
        if self.tell() + len(data) > self.fail_after:
            raise OSError(28, 'No space left on device')
        return super().write(data)


def test_a_failing_disk_under_the_background_writer_is_raised_in_the_callers_thread():
    writer = _writer(_FailingDisk(20_000), background=True)
    with pytest.raises(OSError, match='No space left on device'):
        for channel, sequence, time, payload in _messages(3000):
            writer.add_message(channel, sequence, time, time, payload)
        writer.finish()
