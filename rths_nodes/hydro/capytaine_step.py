"""The Capytaine step that makes the body's BEM database (radiation, diffraction, A∞).

One function, `solve`, used both by scripts/hydro_database.py (the body's database) and by
test/test_hydro_database.py (the same step on WEC-Sim's cylinder mesh against WEC-Sim's stored
results).  Capytaine conventions throughout: exp(−iωt), rigid-body DOFs Surge..Yaw about the
rotation centre, added mass [kg, kg m, kg m²], radiation damping [N s/m, N s, N m s],
excitation per unit wave amplitude [N/m, N m/m].  Capytaine is imported here only.
"""
from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np
import xarray as xr


def load_body(mesh_path: str | Path, rotation_center=(0.0, 0.0, 0.0),
              center_of_mass=None, lid: bool = False):
    """A 6-DOF rigid FloatingBody from a mesh file (Nemoh .dat or any Capytaine reads).

    lid: close the waterplane with a lid just below the free surface (Capytaine's
    generate_lid), which removes the irregular frequencies of a surface-piercing body (for
    the cylinder at 8.2, 10.4 and 14.0 rad/s, where B and the excitation are otherwise
    spurious: 25 % of B11's peak at 10.36 rad/s between two Capytaine versions)."""
    import capytaine as cpt
    path = Path(mesh_path)
    fmt = 'nemoh' if path.suffix == '.dat' else None
    mesh = cpt.load_mesh(str(path), file_format=fmt)
    lid_mesh = mesh.generate_lid(z=mesh.lowest_lid_position(omega_max=40.0)) if lid else None
    return cpt.FloatingBody(mesh=mesh, lid_mesh=lid_mesh,
                            dofs=cpt.rigid_body_dofs(rotation_center=rotation_center),
                            center_of_mass=center_of_mass, name=path.stem)


def solve(body, omega, *, water_depth: float = np.inf, rho: float = 1000.0,
          g: float = 9.81, wave_direction: float = 0.0, infinite_frequency: bool = True,
          diffraction: bool = True, progress: bool | None = None) -> xr.Dataset:
    """Radiation and diffraction at the wave frequencies `omega` [rad/s] (one heading
    [rad]; none if not `diffraction`), plus the infinite-frequency added mass A∞ as variable
    `added_mass_inf`.

    A∞ is Capytaine's ω = ∞ radiation solve (free surface φ = 0); Capytaine solves it in
    infinite depth only, which at ω = ∞ is the same problem up to the sea bed's image, of
    order (draft/depth)³ for a floating body (4e-6 for the cylinder in 50 m).  A progress
    bar shows the solve when `progress` is true (default: only on a terminal).
    """
    import capytaine as cpt
    if progress is None:
        progress = sys.stderr.isatty()
    logging.getLogger('capytaine').setLevel(logging.ERROR)
    solver = cpt.BEMSolver()
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    problems = [cpt.RadiationProblem(body=body, radiating_dof=dof, omega=w,
                                     water_depth=water_depth, rho=rho, g=g)
                for w in omega for dof in body.dofs]
    if diffraction:
        problems += [cpt.DiffractionProblem(body=body, wave_direction=wave_direction,
                                            omega=w, water_depth=water_depth, rho=rho, g=g)
                     for w in omega]
    results = _solve_all(solver, problems, progress)
    ds = cpt.assemble_dataset(results)
    if infinite_frequency:
        inf = [cpt.RadiationProblem(body=body, radiating_dof=dof, omega=np.inf,
                                    water_depth=np.inf, rho=rho, g=g) for dof in body.dofs]
        a_inf = cpt.assemble_dataset(_solve_all(solver, inf, False))['added_mass']
        ds['added_mass_inf'] = a_inf.squeeze('omega', drop=True).drop_vars(
            [c for c in a_inf.coords if c not in ('radiating_dof', 'influenced_dof')],
            errors='ignore')
    ds = ds.merge(cpt.compute_hydrostatics_dataset(body) if _has_mass(body) else xr.Dataset(),
                  compat='override')
    return ds


def irregular_frequencies(radius: float, draft: float, omega_max: float,
                          g: float = 9.81) -> np.ndarray:
    """Irregular frequencies [rad/s] of a truncated vertical cylinder below omega_max: the
    interior Dirichlet eigenvalues k = j_mn/R with ω² = g k coth(k T), for the azimuthal
    orders m = 0 (heave, yaw) and 1 (surge, sway, roll, pitch) that rigid-body motions
    radiate (8.21, 10.36, 12.44, 14.02 ... rad/s for R 0.35 m, T 0.63 m)."""
    from scipy.special import jn_zeros
    out = []
    for m in (0, 1):
        for j in jn_zeros(m, 40):
            k = j / radius
            w = np.sqrt(g * k / np.tanh(k * draft))
            if w <= omega_max:
                out.append(w)
    return np.sort(np.array(out))


def drop_near(ds: xr.Dataset, frequencies: np.ndarray, width: float) -> xr.Dataset:
    """ds without the frequencies within ±width [rad/s] of any of `frequencies`."""
    omega = ds['omega'].values
    keep = np.ones(len(omega), dtype=bool)
    for w in frequencies:
        keep &= np.abs(omega - w) > width
    return ds.isel(omega=np.flatnonzero(keep))


def mesh_radius_and_draft(body) -> tuple[float, float]:
    """Largest horizontal radius and depth of a body's mesh [m]."""
    v = np.asarray(body.mesh.vertices)
    return float(np.hypot(v[:, 0], v[:, 1]).max()), float(-v[:, 2].min())


def _has_mass(body) -> bool:
    return getattr(body, 'center_of_mass', None) is not None


def _solve_all(solver, problems, progress: bool):
    """Solve problem by problem with a tqdm bar on the terminal."""
    if progress:
        from tqdm import tqdm
        problems = tqdm(problems, desc='Capytaine', unit='problem')
    return [solver.solve(p, keep_details=False) for p in problems]
