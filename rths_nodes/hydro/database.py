"""The body's BEM database: Capytaine NetCDF (complex values split re/im) read back.

Written by scripts/hydro_database.py (config/cylinder.nc); WEC-Sim's stored Capytaine results
(data/wecsim_cylinder/cylinder_hydrodynamics.nc) read the same way.  Arrays are indexed
[omega, influenced DOF i, radiating DOF j] whatever order the file stores them in, DOFs
surge, sway, heave [m] and roll, pitch, yaw [rad] about the rotation centre:

    added_mass A_ij(ω) [kg, kg m, kg m²]      radiation_damping B_ij(ω) [N s/m, N s, N m s]
    added_mass_inf A∞_ij                      excitation X_i(ω) per unit amplitude [N/m, N m/m]

exp(−iωt) convention: F_i(t) = Re[X_i a e^{−iωt}] for a wave η = a cos ωt at the origin.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

DOFS = ('Surge', 'Sway', 'Heave', 'Roll', 'Pitch', 'Yaw')


@dataclass(frozen=True)
class HydroDatabase:
    omega: np.ndarray               # (n,) [rad/s]
    added_mass: np.ndarray          # (n, 6, 6)
    radiation_damping: np.ndarray   # (n, 6, 6)
    excitation: np.ndarray          # (n, 6) complex, first wave direction
    added_mass_inf: np.ndarray | None   # (6, 6), None if the file has none
    water_depth: float              # [m]
    rho: float                      # [kg/m^3]
    g: float                        # [m/s^2]
    wave_direction: float           # [rad]

    def at(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """A(ω), B(ω) linearly interpolated [(6, 6), (6, 6)]."""
        a = np.empty((6, 6))
        b = np.empty((6, 6))
        for i in range(6):
            for j in range(6):
                a[i, j] = np.interp(omega, self.omega, self.added_mass[:, i, j])
                b[i, j] = np.interp(omega, self.omega, self.radiation_damping[:, i, j])
        return a, b


def _complex(da: xr.DataArray) -> xr.DataArray:
    if 'complex' in da.dims:
        return da.sel(complex='re') + 1j * da.sel(complex='im')
    return da


def _ordered(da: xr.DataArray, dims: tuple[str, ...]) -> np.ndarray:
    da = da.assign_coords({d: [str(v) for v in da[d].values] for d in da.dims
                           if d in ('radiating_dof', 'influenced_dof')})
    sel = {d: list(DOFS) for d in da.dims if d in ('radiating_dof', 'influenced_dof')}
    return np.asarray(da.sel(sel).transpose(*dims).values)


def from_dataset(ds: xr.Dataset) -> HydroDatabase:
    """A HydroDatabase from a Capytaine dataset (complex merged or split)."""
    order = ('omega', 'influenced_dof', 'radiating_dof')
    omega = np.asarray(ds['omega'].values, dtype=float)
    added = _ordered(ds['added_mass'], order).astype(float)
    damping = _ordered(ds['radiation_damping'], order).astype(float)
    finite = np.isfinite(added).all(axis=(1, 2)) & np.isfinite(damping).all(axis=(1, 2))
    sort = np.argsort(omega)
    sort = sort[finite[sort]]              # frequencies the BEM solved (WEC-Sim's 0.04: NaN)
    exc = _complex(ds['excitation_force'])
    exc = exc.isel(wave_direction=0) if 'wave_direction' in exc.dims else exc
    excitation = _ordered(exc, ('omega', 'influenced_dof'))
    a_inf = None
    if 'added_mass_inf' in ds:
        a_inf = _ordered(ds['added_mass_inf'], order[1:]).astype(float)
    direction = float(np.atleast_1d(ds['wave_direction'].values)[0]) \
        if 'wave_direction' in ds.coords else 0.0
    return HydroDatabase(omega[sort], added[sort], damping[sort],
                         excitation[sort].astype(complex), a_inf,
                         float(ds['water_depth'].values), float(ds['rho'].values),
                         float(ds['g'].values), direction)


def read(path: str | Path) -> HydroDatabase:
    """Read a Capytaine NetCDF file (NetCDF3 through scipy, no HDF5 library needed)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'{path}: no such hydrodynamic database '
                                '(scripts/hydro_database.py writes it)')
    import xarray as xr          # here: every node imports this module, one reads a file
    with xr.open_dataset(path, engine='scipy') as ds:
        return from_dataset(ds.load())


def write(ds: xr.Dataset, path: str | Path) -> None:
    """Write a Capytaine dataset as NetCDF3 with complex values split as Capytaine does
    (a leading 'complex' dimension, 're' and 'im')."""
    from capytaine.io.xarray import separate_complex_values
    out = separate_complex_values(ds)
    for name in list(out.variables):
        if out[name].dtype.kind in 'UO':
            out[name] = out[name].astype(str)
    out.attrs = {k: (str(v) if isinstance(v, (bool, np.bool_)) else v)
                 for k, v in out.attrs.items()}
    out.to_netcdf(path, engine='scipy')


def write_excitation_csv(db: HydroDatabase, path: str | Path, omega_max: float) -> int:
    """The excitation table the body reads (columns omega, <dof>_re, <dof>_im, DOFs in
    lower case), up to omega_max [rad/s]; returns the number of rows."""
    keep = (db.omega <= omega_max) & np.isfinite(db.excitation).all(axis=1) & (db.omega > 0)
    x = db.excitation[keep]
    rows = np.column_stack([db.omega[keep]] + [x[:, d].real for d in range(6)]
                           + [x[:, d].imag for d in range(6)])
    names = [d.lower() for d in DOFS]
    header = ','.join(['omega'] + [f'{d}_re' for d in names] + [f'{d}_im' for d in names])
    np.savetxt(path, rows, delimiter=',', header=header, comments='', fmt='%.10g')
    return int(keep.sum())
