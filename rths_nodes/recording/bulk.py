"""Decoding many CDR messages of one type at once: the payloads as rows of a uint8 array,
viewed through a numpy structured dtype with the message's layout (little-endian CDR,
alignment relative to the body after the 4-byte encapsulation, as rths_nodes.cdr writes it).

Every message of an rths data topic has the same length and the same strings (its
`header.frame_id`), so a topic decodes in one view instead of one call per message.
"""
from __future__ import annotations

import numpy as np

from .. import cdr

_NUMPY = {'?': '?', 'B': 'u1', 'b': 'i1', 'H': '<u2', 'h': '<i2', 'I': '<u4', 'i': '<i4',
          'Q': '<u8', 'q': '<i8', 'f': '<f4', 'd': '<f8'}
_ENCAPSULATION = 4


def layout_dtype(type_name: str, string_lengths: tuple[int, ...], itemsize: int) -> np.dtype:
    """Structured dtype of one serialized message (encapsulation included) whose strings have
    these lengths [bytes, without NUL]; a string `s` is two fields, `s#length` and `s`."""
    names, formats, offsets = [], [], []
    offset, strings = 0, iter(string_lengths)

    def put(name: str, fmt: str, size: int, align: int) -> None:
        nonlocal offset
        offset += (-offset) % align
        names.append(name)
        formats.append(fmt)
        offsets.append(_ENCAPSULATION + offset)
        offset += size

    for name, kind, code, size, count in cdr._plan(type_name):
        if kind == 'string':
            length = next(strings) + 1                       # with its NUL
            put(f'{name}#length', '<u4', 4, 4)
            put(name, f'S{length}', length, 1)
        else:
            put(name, _NUMPY[code] if count == 1 else (_NUMPY[code], (count,)), size * count,
                size)
    if _ENCAPSULATION + offset > itemsize:
        raise ValueError(f'{type_name}: payloads of {itemsize} bytes are shorter than the '
                         f'layout ({_ENCAPSULATION + offset} bytes)')
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                     'itemsize': itemsize})


def decode_rows(type_name: str, rows: np.ndarray) -> dict[str, np.ndarray]:
    """{dotted field: values} of n messages given as an (n, L) uint8 array of payloads of one
    length L with equal string lengths; arrays come as (n, count), strings as bytes.

    Raises ValueError if the payloads are not little-endian CDR or their strings differ in
    length (decode those one by one with rths_nodes.cdr.decode)."""
    if rows.ndim != 2 or rows.dtype != np.uint8:
        raise ValueError('payload rows must be a 2-D uint8 array')
    if not len(rows):
        return {}
    if np.any(rows[:, 1] != 1):
        raise ValueError(f'{type_name}: not little-endian CDR payloads')
    lengths = cdr._string_lengths(type_name, rows[0].tobytes())
    dtype = layout_dtype(type_name, lengths, rows.shape[1])
    view = np.ascontiguousarray(rows).view(dtype).reshape(len(rows))
    out = {}
    for name in dtype.names:
        if name.endswith('#length'):
            if np.any(view[name] != view[name][0]):
                raise ValueError(f'{type_name}: strings of different lengths')
            continue
        out[name] = np.array(view[name])                 # aligned, native copy
    return out
