"""Reading a run's MCAP: messages in file order, tolerant of a truncated (killed) file."""
from __future__ import annotations

import logging
import warnings
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Metadata

log = logging.getLogger(__name__)


class RecordingError(ValueError):
    """A file that is not a readable rths/ROS 2 MCAP recording."""


def read_messages(path: str | Path, topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log_time [ns], serialized payload) for every message, in file order.

    Reads the file as a stream, record by record, so a file cut short by a killed run
    yields every message of its complete chunks and then a warning.
    """
    path = Path(path)
    wanted = set(topics) if topics is not None else None
    channels: dict[int, Channel] = {}
    try:
        with open(path, 'rb') as stream:
            reader = StreamReader(stream, skip_magic=False, emit_chunks=False)
            try:
                for record in reader.records:
                    if isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels.get(record.channel_id)
                        if channel is None:
                            continue
                        if wanted is None or channel.topic in wanted:
                            yield channel.topic, record.log_time, record.data
            except (McapError, EOFError, ValueError) as exc:
                if not channels:
                    raise RecordingError(f'{path}: not an MCAP recording ({exc})') from None
                warnings.warn(f'{path}: recording ends early ({exc}); using its readable prefix',
                              stacklevel=2)
    except OSError as exc:
        raise RecordingError(f'cannot read {path}: {exc.strerror}') from None


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The file's metadata records (written at the start of a run, so a killed run has them)."""
    found = {}
    try:
        with open(path, 'rb') as stream:
            for record in StreamReader(stream, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Metadata):
                    found[record.name] = dict(record.metadata)
    except (McapError, EOFError, ValueError):
        pass
    except OSError as exc:
        raise RecordingError(f'cannot read {path}: {exc.strerror}') from None
    return found
