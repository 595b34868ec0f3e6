"""The public real recordings in data/ prepared for `rths diagnose` where the file alone is
not enough: the Silverbox benchmark (data/silverbox/SNLS80mV.mat) has no time variable.

Silverbox (Wigren & Schoukens, nonlinearbenchmark.org): an electronic circuit realising
m·ÿ + d·ẏ + k(y)·y = u with a hardening spring k(y) = a + b·y², sampled at 610.35 Hz.  V1 is
the input voltage u [V], V2 the output y [V].  SNLS80mV.mat holds first an "arrow" of filtered
Gaussian noise of growing amplitude (the benchmark's test part), then ten periods of an odd
random-phase multisine, each preceded by a stretch of zero input in which the circuit comes to
rest (its lightly damped ringing decays over the ~90 samples).  `silverbox_blocks` finds those
stretches in the data; `write_silverbox` writes chosen blocks as MAT files with t [s], V1, V2
(the source file untouched), each starting at the end of a rest stretch.
"""
from __future__ import annotations

import os

import numpy as np
import scipy.io

from rths_nodes.data_files import data_file

SILVERBOX_FS = 610.35      # sample rate [Hz] (Wigren & Schoukens 2013)
QUIET_V = 0.003            # |V1 − its zero level| [V] taken as "no input"
QUIET_SAMPLES = 60         # a rest stretch is at least this long [samples]
MIN_BLOCK = 1000           # shorter active stretches are the arrow's lead-in [samples]


def silverbox_signals(path=None):
    """(V1, V2) of SNLS80mV.mat [V]."""
    table = scipy.io.loadmat(os.fspath(path or data_file('silverbox', 'SNLS80mV.mat')))
    return table['V1'].ravel().astype(float), table['V2'].ravel().astype(float)


def silverbox_blocks(v1: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) sample ranges of the multisine periods, each from the end of the
    zero-input stretch before it (the circuit nearly at rest) to the start of the next."""
    zero = float(np.median(v1[-2000:]))          # the input's zero level (its offset)
    quiet = np.abs(v1 - zero) < QUIET_V
    edges = np.flatnonzero(np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]])))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= QUIET_SAMPLES]
    # from the last quiet sample of one rest stretch (the ringing of the previous period has
    # decayed most there) to the start of the next
    spans = [(b - 1, a) for (_, b), (a, _) in zip(runs[:-1], runs[1:]) if a - b > MIN_BLOCK]
    arrow = max(spans, key=lambda s: s[1] - s[0])   # the long arrow comes first
    return [s for s in spans if s[0] > arrow[0]]


def write_silverbox(directory: str, blocks=(0, 1), samples: int | None = None, path=None
                    ) -> list[str]:
    """Write the chosen multisine blocks (0-based) as MAT files in `directory`, each cut to
    its first `samples` samples if given; returns the paths.  Each has t [s] (from 0), V1 and
    V2 [V] exactly as recorded."""
    v1, v2 = silverbox_signals(path)
    spans = silverbox_blocks(v1)
    os.makedirs(directory, exist_ok=True)
    out = []
    for k in blocks:
        if not 0 <= k < len(spans):
            raise ValueError(f'Silverbox block {k}: the record has blocks 0…{len(spans) - 1}')
        a, b = spans[k]
        if samples is not None:
            b = min(b, a + int(samples))
        name = os.path.join(directory, f'silverbox_block{k}.mat')
        scipy.io.savemat(name, {'t': np.arange(b - a) / SILVERBOX_FS, 'V1': v1[a:b],
                                'V2': v2[a:b]})
        out.append(name)
    return out
