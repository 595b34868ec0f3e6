"""A reader for the parts of a MoorDyn v2 input file this project checks against: line
types, points, lines and options.  Used to compute hand values (static pretension) and to
check that the body's and the mooring's fairlead are the same point at the two scales."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class MoorDynInput:
    line_types: dict[str, dict[str, float]]   # name -> Diam, Mass/m, EA [m, kg/m, N]
    points: dict[int, dict]                   # id -> {'attachment', 'position' (3,) [m]}
    lines: dict[int, dict]                    # id -> {'type', 'a', 'b', 'length' [m], 'segments'}
    options: dict[str, float]

    def wet_weight(self, line_type: str, rho: float | None = None,
                   g: float | None = None) -> float:
        """Weight in water per unit length [N/m] of a line type."""
        import math
        rho = self.options.get('WtrDnsty', 1025.0) if rho is None else rho
        g = self.options.get('g', 9.80665) if g is None else g
        lt = self.line_types[line_type]
        return (lt['mass'] - rho * math.pi / 4.0 * lt['diameter'] ** 2) * g


def _section(name: str) -> str:
    upper = name.upper()
    for key in ('LINE TYPES', 'POINTS', 'LINES', 'OPTIONS'):
        if key in upper and not ('LINE TYPES' in upper and key == 'LINES'):
            return key
    return ''


def read_moordyn_input(path: str | Path) -> MoorDynInput:
    """Parse a MoorDyn v2 input file (errors name the file and line)."""
    path = Path(path)
    section, header_rows = '', 0
    line_types, points, lines, options = {}, {}, {}, {}
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        text = raw.strip()
        if text.startswith('---'):
            section, header_rows = _section(text), 2
            continue
        if not text or not section:
            continue
        if header_rows and section != 'OPTIONS':
            header_rows -= 1
            continue
        f = text.split()
        try:
            if section == 'LINE TYPES':
                line_types[f[0]] = {'diameter': float(f[1]), 'mass': float(f[2]), 'EA': float(f[3])}
            elif section == 'POINTS':
                points[int(f[0])] = {'attachment': f[1],
                                     'position': tuple(float(x) for x in f[2:5])}
            elif section == 'LINES':
                lines[int(f[0])] = {'type': f[1], 'a': int(f[2]), 'b': int(f[3]),
                                    'length': float(f[4]), 'segments': int(f[5])}
            elif section == 'OPTIONS':
                options[f[1]] = float(f[0])
        except (IndexError, ValueError) as exc:
            raise ValueError(f'{path}:{number}: cannot read {section} entry {text!r}: {exc}') \
                from None
    return MoorDynInput(line_types, points, lines, options)
