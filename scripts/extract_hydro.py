#!/usr/bin/env python3
"""Derive the body proxy's hydrodynamic numbers from the Capytaine run of WEC-Sim's cylinder.

Source: data/wecsim_cylinder/cylinder_hydrodynamics.nc (Capytaine 2.3.1, WEC-Sim
examples/BEMIO/CAPYTAINE/cylinder, R = 0.35 m, draft 0.628 m, rho = 1000 kg/m^3, 50 m depth,
heading 0, exp(-i omega t) convention).  Writes config/cylinder_excitation.csv (excitation
force per unit wave amplitude, surge..yaw, real and imaginary parts) and prints the added mass
and radiation damping at the reference frequency, to be copied into config/default.yaml.

    python scripts/extract_hydro.py [--omega-ref 3.9] [--nc PATH]
"""
import argparse
from pathlib import Path

import numpy as np
from scipy.io import netcdf_file

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_NC = ROOT / 'data' / 'wecsim_cylinder' / 'cylinder_hydrodynamics.nc'
DOFS = ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--nc', default=str(DEFAULT_NC))
    parser.add_argument('--omega-ref', type=float, default=3.9, help='[rad/s]')
    parser.add_argument('--omega-max', type=float, default=12.0, help='[rad/s]')
    args = parser.parse_args()
    with netcdf_file(args.nc, mmap=False) as nc:
        omega = nc.variables['omega'][:].copy()
        added = nc.variables['added_mass'][:].copy()
        damping = nc.variables['radiation_damping'][:].copy()
        exc = nc.variables['excitation_force'][:].copy()   # (re/im, omega, heading, dof)
    finite = np.isfinite(exc).all(axis=(0, 2, 3))
    keep = (omega <= args.omega_max) & finite
    rows = np.column_stack([omega[keep]] + [exc[0, keep, 0, d] for d in range(6)]
                           + [exc[1, keep, 0, d] for d in range(6)])
    header = ','.join(['omega'] + [f'{d}_re' for d in DOFS] + [f'{d}_im' for d in DOFS])
    out = ROOT / 'config' / 'cylinder_excitation.csv'
    np.savetxt(out, rows, delimiter=',', header=header, comments='', fmt='%.10g')
    print(f'wrote {out} ({keep.sum()} frequencies up to {args.omega_max} rad/s)')
    i = int(np.argmin(np.abs(omega - args.omega_ref)))
    print(f'# at omega = {omega[i]:.4f} rad/s')
    for name, m in (('added_mass', added[i]), ('radiation_damping', damping[i])):
        m = np.where(np.abs(m) < 1e-6 * np.abs(m).max(), 0.0, m)
        print(f'    {name}:')
        for row in m:
            print('      - [' + ', '.join(f'{x:.6g}' for x in row) + ']')


if __name__ == '__main__':
    main()
