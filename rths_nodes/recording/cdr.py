"""Reading the two fields every rths message starts with straight from its CDR bytes:
std_msgs/Header (stamp, frame_id) then uint64 step.  Lets the recorder stamp and account
for raw messages without deserializing them."""
from __future__ import annotations

import struct

_ENCAPSULATION = 4


def stamp_and_step(payload: bytes) -> tuple[int, int]:
    """(header stamp [ns], step) of a serialized rths_interfaces message (little-endian CDR)."""
    if len(payload) < _ENCAPSULATION + 12 or payload[1] != 1:
        raise ValueError('not a little-endian CDR message with a std_msgs/Header')
    sec, nanosec, length = struct.unpack_from('<iII', payload, _ENCAPSULATION)
    offset = 12 + length                     # relative to the CDR body
    offset += (-offset) % 8                  # uint64 alignment
    try:
        (step,) = struct.unpack_from('<Q', payload, _ENCAPSULATION + offset)
    except struct.error:
        raise ValueError(f'a frame_id of {length} bytes runs past the end of the '
                         f'{len(payload)}-byte message') from None
    return sec * 1_000_000_000 + nanosec, step
