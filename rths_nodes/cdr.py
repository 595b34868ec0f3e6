"""Deterministic CDR serialization of the project's messages (little-endian, XCDR1 plain).

Why not rclpy.serialization: its buffers are not cleared, so alignment padding carries
whatever bytes were in memory, and the same message serializes to different bytes from one
call to the next.  The determinism contract is about bytes, so every node publishes the bytes
made here (rclpy publishes `bytes` as a serialized message unchanged), the engine records the
same bytes, and padding is always zero.  Payloads are padded with zeros to a multiple of 4
bytes, as they arrive from DDS.  It is also several times faster: one struct.pack
per message.

A layout is compiled once per message type and set of string lengths: the message's fields
in declaration order, each aligned to its size relative to the start of the CDR body.
"""
from __future__ import annotations

import struct
from functools import lru_cache
from operator import itemgetter

import numpy as np

from .topics import message_class

ENCAPSULATION = b'\x00\x01\x00\x00'          # CDR_LE, no options
_PRIMITIVES = {
    'boolean': ('?', 1), 'octet': ('B', 1), 'uint8': ('B', 1), 'int8': ('b', 1),
    'uint16': ('H', 2), 'int16': ('h', 2), 'uint32': ('I', 4), 'int32': ('i', 4),
    'uint64': ('Q', 8), 'int64': ('q', 8), 'float': ('f', 4), 'double': ('d', 8),
}


@lru_cache(maxsize=None)
def _fields(type_name: str) -> list[tuple[str, str]]:
    return list(message_class(type_name).get_fields_and_field_types().items())


def _nested_name(field_type: str) -> str:
    package, name = field_type.split('/')
    return f'{package}/msg/{name}'


class _LayoutBuilder:
    def __init__(self):
        self.fmt = ['<']
        self.offset = 0          # relative to the CDR body (after the encapsulation)
        self.strings = 0

    def align(self, size: int) -> None:
        pad = (-self.offset) % size
        if pad:
            self.fmt.append(f'{pad}x')
            self.offset += pad

    def primitive(self, code: str, size: int, count: int = 1) -> None:
        self.align(size)
        self.fmt.append(f'{count}{code}' if count > 1 else code)
        self.offset += size * count

    def string(self, length: int) -> None:
        self.primitive('I', 4)
        self.fmt.append(f'{length + 1}s')        # the bytes and their terminating NUL
        self.offset += length + 1

    def message(self, type_name: str, string_lengths: list[int]) -> None:
        for _, field_type in _fields(type_name):
            if field_type == 'string':
                self.string(string_lengths[self.strings])
                self.strings += 1
            elif '[' in field_type:
                base, count = field_type[:-1].split('[')
                code, size = _PRIMITIVES[base]
                self.primitive(code, size, int(count))
            elif field_type in _PRIMITIVES:
                self.primitive(*_PRIMITIVES[field_type])
            else:
                self.message(_nested_name(field_type), string_lengths)


@lru_cache(maxsize=None)
def layout(type_name: str, string_lengths: tuple[int, ...]) -> struct.Struct:
    """The struct layout of a message type whose strings have these lengths (in order)."""
    builder = _LayoutBuilder()
    builder.message(type_name, list(string_lengths))
    builder.align(4)            # DDS sends a payload padded to 4 bytes; so do we
    return struct.Struct(''.join(builder.fmt))


def _flatten(type_name: str, fields: dict, out: list, strings: list) -> None:
    for name, field_type in _fields(type_name):
        value = fields[name]
        if field_type == 'string':
            data = value.encode()
            out.append(len(data) + 1)
            out.append(data + b'\0')
            strings.append(value)
        elif '[' in field_type:
            array = np.asarray(value, dtype=float if 'double' in field_type else None)
            expected = int(field_type[:-1].split('[')[1])
            if array.shape != (expected,):
                raise ValueError(f'{type_name}.{name} needs {expected} values, got '
                                 f'shape {array.shape}')
            out.extend(array.tolist())
        elif field_type in _PRIMITIVES:
            out.append(value)
        else:
            _flatten(_nested_name(field_type), value, out, strings)


def pack(type_name: str, fields: dict) -> bytes:
    """Serialize a message from {field: value}; nested messages as nested dicts."""
    values: list = []
    strings: list = []
    _flatten(type_name, fields, values, strings)
    lengths = tuple(len(s.encode()) for s in strings)
    return ENCAPSULATION + layout(type_name, lengths).pack(*values)


def text(value: str) -> tuple[int, bytes]:
    """A string field as the two struct values its layout takes: length + 1, bytes + NUL."""
    data = value.encode()
    return len(data) + 1, data + b'\0'


def encode(type_name: str, string_lengths: tuple[int, ...], values) -> bytes:
    """Serialize from values already flattened in declaration order (strings via `text`).

    The fast path of the hot messages (rths_nodes.messages); `pack` is the general one and
    the tests check that both give the same bytes."""
    return ENCAPSULATION + layout(type_name, string_lengths).pack(*values)


# -- decoding (the nodes' inputs arrive as raw bytes: no Python message objects) ----------

@lru_cache(maxsize=None)
def _plan(type_name: str) -> tuple:
    """The message's leaf fields in order: (dotted name, kind, code, size, count), with
    kind 'fixed' or 'string'."""
    leaves = []

    def walk(name: str, prefix: str):
        for field, field_type in _fields(name):
            dotted = prefix + field
            if field_type == 'string':
                leaves.append((dotted, 'string', 'I', 4, 1))
            elif '[' in field_type:
                base, count = field_type[:-1].split('[')
                leaves.append((dotted, 'fixed', *_PRIMITIVES[base], int(count)))
            elif field_type in _PRIMITIVES:
                leaves.append((dotted, 'fixed', *_PRIMITIVES[field_type], 1))
            else:
                walk(_nested_name(field_type), dotted + '.')
    walk(type_name, '')
    return tuple(leaves)


_U32 = struct.Struct('<I')


STRING = None                  # a segment that is one string, in _segments


def _run_size(type_name: str, first: int, last: int, start_mod: int) -> int:
    """Bytes taken by the fixed leaves first..last-1 starting at an offset ≡ start_mod (mod 8),
    alignment padding included."""
    builder = _LayoutBuilder()
    builder.offset = start_mod
    for _, _, code, size, count in _plan(type_name)[first:last]:
        builder.primitive(code, size, count)
    return builder.offset - start_mod


@lru_cache(maxsize=None)
def _segments(type_name: str) -> tuple:
    """The plan cut into single strings (STRING) and runs of fixed leaves, each run given as
    its size in bytes for each start offset mod 8."""
    plan = _plan(type_name)
    segments = []
    i = 0
    while i < len(plan):
        if plan[i][1] == 'string':
            segments.append(STRING)
            i += 1
            continue
        j = i
        while j < len(plan) and plan[j][1] == 'fixed':
            j += 1
        segments.append(tuple(_run_size(type_name, i, j, mod) for mod in range(8)))
        i = j
    return tuple(segments)


def _string_lengths(type_name: str, payload: bytes) -> tuple[int, ...]:
    """The lengths (without NUL) of a serialized message's strings, in order."""
    lengths = []
    offset = 0                                   # relative to the CDR body
    for sizes in _segments(type_name):
        if sizes is STRING:
            offset += (-offset) % 4
            (length,) = _U32.unpack_from(payload, 4 + offset)
            if length == 0:
                raise ValueError(f'{type_name}: string without its terminating NUL')
            lengths.append(length - 1)
            offset += 4 + length
        else:
            offset += sizes[offset % 8]
    return tuple(lengths)


@lru_cache(maxsize=1024)       # keyed by string lengths too: an event's reason varies
def _decoder(type_name: str, string_lengths: tuple[int, ...]):
    """(struct without the trailing padding, scalars [(name, index)], arrays
    [(name, first, last)], strings [(name, index of its bytes)], the type's Decoded class)
    for these string lengths."""
    builder = _LayoutBuilder()
    builder.message(type_name, list(string_lengths))
    scalars, arrays, strings = [], [], []
    index = 0
    for name, kind, _, _, count in _plan(type_name):
        if kind == 'string':
            strings.append((name, index + 1))      # (length + 1, bytes + NUL)
            index += 2
        elif count == 1:
            scalars.append((name, index))
            index += 1
        else:
            arrays.append((name, index, index + count))
            index += count
    return (struct.Struct(''.join(builder.fmt)), tuple(scalars), tuple(arrays), tuple(strings),
            _decoded_class(type_name))


class Decoded(dict):
    """A decoded message: {dotted leaf name: value}, the top-level fields also as
    attributes (msg.step, msg.wrench)."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f'decoded message has no field {name!r}') from None

    def __reduce__(self):
        return Decoded, (dict(self),)        # a plain Decoded: the subclasses are made here


@lru_cache(maxsize=None)
def _decoded_class(type_name: str) -> type:
    """Decoded with the message's top-level leaf fields as properties: reading msg.step is
    then one dict lookup (~50 ns), not a failed attribute lookup and __getattr__ (~0.5 µs),
    and the nodes read some 20 fields a control step.  A field named like a dict method
    stays an item only, as in Decoded."""
    fields = {name: property(itemgetter(name)) for name, *_ in _plan(type_name)
              if '.' not in name and not hasattr(Decoded, name)}
    return type(type_name.rsplit('/', 1)[-1], (Decoded,), fields)


@lru_cache(maxsize=None)
def _only_string_at(type_name: str) -> int | None:
    """Payload offset of the length field of the message's one string, when it has exactly
    one and only fixed fields before it (every rths data message: header.frame_id); else
    None.  Its length then gives the layout without scanning the payload."""
    kinds = [leaf[1] for leaf in _plan(type_name)]
    if kinds.count('string') != 1:
        return None
    offset = _run_size(type_name, 0, kinds.index('string'), 0)
    return len(ENCAPSULATION) + offset + (-offset) % 4


def decode(type_name: str, payload: bytes) -> Decoded:
    """{dotted leaf name: value} of a serialized message; arrays as tuples."""
    if payload[:2] != ENCAPSULATION[:2]:
        raise ValueError(f'{type_name}: not a little-endian CDR payload')
    try:
        at = _only_string_at(type_name)
        if at is not None:
            (length,) = _U32.unpack_from(payload, at)
            if length == 0:
                raise ValueError(f'{type_name}: string without its terminating NUL')
            lengths = (length - 1,)
        else:
            lengths = _string_lengths(type_name, payload)
        layout_, scalars, arrays, strings, decoded = _decoder(type_name, lengths)
        values = layout_.unpack_from(payload, 4)
    except struct.error as exc:
        raise ValueError(f'{type_name}: payload of {len(payload)} bytes is too short '
                         f'({exc})') from None
    out = decoded({name: values[i] for name, i in scalars})
    for name, first, last in arrays:
        out[name] = values[first:last]
    for name, i in strings:
        out[name] = values[i][:-1].decode()
    return out


_last_decoded: list = [None, None, None]   # what decode_once decoded last: type, payload, message


def decode_once(type_name: str, payload: bytes) -> Decoded:
    """`decode`, once per payload: the intra-process bus hands the same bytes object to each
    subscriber of a topic in turn (target/body_state: the rate transition, then the actuator;
    the mooring's answer: the rate transition, then the clock's report check), so the second
    is given the message the first got (~4 µs a body state).  The message is shared: read
    it, never change it."""
    if payload is not _last_decoded[1] or type_name != _last_decoded[0]:
        _last_decoded[:] = type_name, payload, decode(type_name, payload)
    return _last_decoded[2]
