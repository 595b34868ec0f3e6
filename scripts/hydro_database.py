#!/usr/bin/env python3
"""Regenerate the body's BEM database with Capytaine: all 6 DOFs, A∞, excitation.

Solves radiation (6 DOFs) and diffraction (heading 0) on the body's mesh over an equally
spaced frequency grid wide enough for the radiation memory kernel (default 0.04-21 rad/s by
0.04, WEC-Sim's grid for this cylinder: K(t) is resolved to 0.15 s and aliases after
π/Δω = 78 s), plus the infinite-frequency added mass.  The frequencies within ±0.25 rad/s
of the cylinder's irregular frequencies (closed form: 8.21, 10.36, 12.44, 14.02 ... rad/s),
where the BEM answer is spurious (B11 off by 25 % of its peak at 10.36), are left out; the
kernel interpolates across them.  Writes config/cylinder.nc (Capytaine
NetCDF, complex values split re/im) and derives config/cylinder_excitation.csv from it (the
body's excitation table, up to 12 rad/s).  A progress bar shows the solve on a terminal.
About 20 min on these 2-core machines (21 min measured under load).

    python scripts/hydro_database.py [--mesh data/wecsim_cylinder/cylinder.dat] [--out ...]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rths_nodes.hydro import capytaine_step, database  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--mesh', default=str(ROOT / 'data' / 'wecsim_cylinder' / 'cylinder.dat'),
                        help='body mesh (Nemoh .dat or any format Capytaine reads), lab scale')
    parser.add_argument('--omega-min', type=float, default=0.08,
                        help='[rad/s] (Capytaine 3 refuses kh < 0.1 in finite depth: 0.04 in 50 m)')
    parser.add_argument('--omega-max', type=float, default=21.0, help='[rad/s]')
    parser.add_argument('--d-omega', type=float, default=0.04, help='[rad/s]')
    parser.add_argument('--water-depth', type=float, default=50.0,
                        help='[m] (WEC-Sim\'s 50 m: deep water for this body above 0.9 rad/s)')
    parser.add_argument('--rho', type=float, default=1000.0, help='[kg/m^3]')
    parser.add_argument('--gravity', type=float, default=9.81, help='[m/s^2]')
    parser.add_argument('--lid', action='store_true',
                        help='close the waterplane with a lid (Capytaine\'s generate_lid) '
                        'instead of leaving the irregular frequencies out; on this mesh it '
                        'leaves spurious B above 13 rad/s')
    parser.add_argument('--irregular-width', type=float, default=0.25,
                        help='[rad/s] frequencies this close to a closed-form irregular '
                        'frequency of the cylinder are left out (0 keeps them)')
    parser.add_argument('--out', default=str(ROOT / 'config' / 'cylinder.nc'))
    parser.add_argument('--csv', default=str(ROOT / 'config' / 'cylinder_excitation.csv'),
                        help="excitation table derived from the database ('' = none)")
    parser.add_argument('--csv-omega-max', type=float, default=12.0, help='[rad/s]')
    args = parser.parse_args(argv)
    if not (0 < args.omega_min < args.omega_max and args.d_omega > 0):
        parser.error('need 0 < --omega-min < --omega-max and --d-omega > 0')
    n = int(round((args.omega_max - args.omega_min) / args.d_omega)) + 1
    omega = args.omega_min + args.d_omega * np.arange(n)
    body = capytaine_step.load_body(args.mesh, lid=args.lid)
    start = time.perf_counter()
    ds = capytaine_step.solve(body, omega, water_depth=args.water_depth, rho=args.rho,
                              g=args.gravity)
    if args.irregular_width > 0 and not args.lid:
        radius, draft = capytaine_step.mesh_radius_and_draft(body)
        irregular = capytaine_step.irregular_frequencies(radius, draft, omega[-1], args.gravity)
        ds = capytaine_step.drop_near(ds, irregular, args.irregular_width)
        if ds.sizes['omega'] == 0:
            parser.error('every frequency asked is within --irregular-width of an irregular '
                         'frequency')
        ds.attrs['irregular_frequencies_left_out'] = ' '.join(f'{w:.3f}' for w in irregular)
        ds.attrs['irregular_width'] = args.irregular_width
    ds.attrs['mesh'] = str(Path(args.mesh).name)
    ds.attrs['lid'] = int(args.lid)
    ds.attrs['written_by'] = 'scripts/hydro_database.py'
    database.write(ds, args.out)
    db = database.read(args.out)
    print(f'wrote {args.out}: {len(db.omega)} frequencies {omega[0]:g}-{omega[-1]:g} rad/s '
          '+ A_inf, '
          f'{time.perf_counter() - start:.0f} s')
    if args.csv:
        rows = database.write_excitation_csv(db, args.csv, args.csv_omega_max)
        print(f'wrote {args.csv} ({rows} frequencies up to {args.csv_omega_max} rad/s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
