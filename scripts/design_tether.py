#!/usr/bin/env python3
"""Unstretched tether length for a design pretension: the number in config/tether.moordyn.txt.

A vertical elastic line of axial stiffness EA and wet weight w per metre, anchor-to-fairlead
distance D, has fairlead tension T = EA (D − L)/L + w L/2; solved here for L by fixed-point
iteration.  The design pretension is the lab-scale net buoyancy of the body (config/default.yaml)
Froude-scaled to full scale.

    python scripts/design_tether.py [--pretension-lab 230]
"""
import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rths_nodes.config import CONFIG_DIR, load_config  # noqa: E402
from rths_nodes.moordyn_file import read_moordyn_input  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--pretension-lab', type=float, default=None,
                        help='[N]; default: the body net buoyancy of config/default.yaml')
    args = parser.parse_args()
    config = load_config()
    body = config.node('wec_body')
    net = (body['rho_lab'] * body['displaced_volume'] - body['mass']) * body['gravity']
    t_lab = args.pretension_lab or net
    t_full = float(config.froude().to_full(t_lab, 'force'))
    md = read_moordyn_input(CONFIG_DIR / 'tether.moordyn.txt')
    line = md.lines[1]
    ea = md.line_types[line['type']]['EA']
    w = md.wet_weight(line['type'])
    a, b = (md.points[line[end]]['position'] for end in ('a', 'b'))
    d = math.dist(a, b)
    length = d
    for _ in range(100):
        length = ea * d / (t_full - w * length / 2.0 + ea)
    print(f'pretension {t_lab:.3f} N lab = {t_full:.1f} N full; EA {ea:.4g} N, '
          f'w {w:.4f} N/m, D {d:.6f} m')
    print(f'UnstrLen = {length:.6f} m (file has {line["length"]:.6f} m)')


if __name__ == '__main__':
    main()
