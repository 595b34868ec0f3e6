"""The full-scale tether regenerated for a study point: water depth, axial stiffness EA and
mass per metre, with the unstretched length chosen so that the static fairlead tension is
the same design pretension as the default line's (the body's net buoyancy, Froude-scaled).

A vertical elastic line of axial stiffness EA [N] and wet weight w [N/m], anchor-to-fairlead
distance D [m], has the fairlead tension T = EA (D − L)/L + w L/2 (the relation
scripts/design_tether.py iterates); multiplied by L it is the quadratic
(w/2) L² − (T + EA) L + EA D = 0, whose smaller root, written without cancellation, is

    L = 2 EA D / ((T + EA) + sqrt((T + EA)² − 2 w EA D)).

The MoorDyn input text is rewritten row by row (anchor depth, water depth, line type, length
and segments); the segment count is scaled with the length so the segment length stays that
of the template.  Everything is text in and text out: no file is read or written here.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

from ..moordyn_file import MoorDynInput, read_moordyn_input

LINE_KEYS = ('water_depth', 'ea', 'mass')        # line.<key>: [m], [N], [kg/m] full scale


def design_pretension_full(config) -> float:
    """Static fairlead tension the line is designed for [N, full scale]: the body's net
    buoyancy at lab scale, (ρ_lab V − m) g, Froude-scaled."""
    body = config.node('wec_body')
    net = (body['rho_lab'] * body['displaced_volume'] - body['mass']) * body['gravity']
    return float(config.froude().to_full(net, 'force'))


def unstretched_length(ea: float, wet_weight: float, span: float, tension: float) -> float:
    """Unstretched length L [m] of a vertical line of axial stiffness `ea` [N] and wet weight
    `wet_weight` [N/m] spanning `span` [m] with fairlead tension `tension` [N]; ValueError
    when no length reaches that tension (the line's own weight is too large)."""
    if ea <= 0 or span <= 0 or tension <= 0:
        raise ValueError(f'line EA {ea} N, span {span} m and pretension {tension} N must be > 0')
    a = tension + ea
    disc = a * a - 2.0 * wet_weight * ea * span
    if disc < 0:
        raise ValueError(f'a line of wet weight {wet_weight:.4g} N/m and EA {ea:.4g} N cannot '
                         f'hold {tension:.4g} N of pretension over {span:.4g} m')
    length = 2.0 * ea * span / (a + math.sqrt(disc))
    if wet_weight * length >= tension:
        raise ValueError(f'the line weighs {wet_weight * length:.4g} N in water over '
                         f'{span:.4g} m, more than the {tension:.4g} N pretension')
    return length


def _parse(text: str) -> MoorDynInput:
    with tempfile.TemporaryDirectory(prefix='rths_tether_') as d:
        path = Path(d) / 'line.txt'
        path.write_text(text)
        return read_moordyn_input(path)


def _section_of(row: str, current: str) -> str:
    upper = row.upper()
    if not row.startswith('---'):
        return current
    for name in ('LINE TYPES', 'POINTS', 'LINES', 'OPTIONS'):
        if name in upper:
            return name
    return ''


def regenerate(text: str, pretension: float, water_depth: float | None = None,
               ea: float | None = None, mass: float | None = None) -> tuple[str, dict]:
    """The MoorDyn input `text` (one line, anchor Fixed, fairlead Coupled) for another water
    depth [m], EA [N] or mass [kg/m] (None: the template's), its unstretched length chosen for
    `pretension` [N]; returns the new text and the line's figures (unstretched length [m],
    segments, wet weight [N/m], span [m])."""
    md = _parse(text)
    if len(md.lines) != 1:
        raise ValueError(f'the tether template has {len(md.lines)} lines; studies regenerate '
                         'a single line')
    (line_id, line), = md.lines.items()
    ends = {md.points[line[e]]['attachment'].lower(): line[e] for e in ('a', 'b')}
    if set(ends) != {'fixed', 'coupled'}:
        raise ValueError('the tether template needs one Fixed (anchor) and one Coupled '
                         '(fairlead) end')
    anchor, fairlead = ends['fixed'], ends['coupled']
    depth = md.options.get('WtrDpth', -md.points[anchor]['position'][2]) \
        if water_depth is None else float(water_depth)
    fair_z = md.points[fairlead]['position'][2]
    span = depth + fair_z
    if span <= 0:
        raise ValueError(f'water depth {depth} m is not below the fairlead at {-fair_z} m')
    kind = md.line_types[line['type']]
    ea = kind['EA'] if ea is None else float(ea)
    mass = kind['mass'] if mass is None else float(mass)
    rho, g = md.options.get('WtrDnsty', 1025.0), md.options.get('g', 9.80665)
    w = (mass - rho * math.pi / 4.0 * kind['diameter'] ** 2) * g
    length = unstretched_length(ea, w, span, pretension)
    segments = max(4, round(line['segments'] * length / line['length']))
    out, section, header = [], '', 0
    for row in text.splitlines():
        new_section = _section_of(row.strip(), section)
        if new_section != section or row.strip().startswith('---'):
            section, header = new_section, 2
            out.append(row)
            continue
        f = row.split()
        if header and section != 'OPTIONS' and f:
            header -= 1
            out.append(row)
            continue
        if section == 'LINE TYPES' and f and f[0] == line['type']:
            f[2], f[3] = repr(mass), repr(ea)
            row = '    '.join(f)
        elif section == 'POINTS' and f and f[0] == str(anchor):
            f[4] = repr(-depth)
            row = '    '.join(f)
        elif section == 'LINES' and f and f[0] == str(line_id):
            f[4], f[5] = f'{length:.9f}', str(segments)
            row = '    '.join(f)
        elif section == 'OPTIONS' and len(f) > 1 and f[1] == 'WtrDpth':
            f[0] = repr(depth)
            row = '    '.join(f)
        out.append(row)
    return '\n'.join(out) + '\n', {'unstretched_length': length, 'segments': segments,
                                   'wet_weight': w, 'span': span}
