"""The body's BEM database (issue 11, points 1 and 5c).

5c: this project's Capytaine step (rths_nodes/hydro/capytaine_step.py, what
scripts/hydro_database.py runs) on WEC-Sim's cylinder mesh reproduces WEC-Sim's stored
Capytaine 2.3.1 results (data/wecsim_cylinder/cylinder_hydrodynamics.nc, read directly) within
2 % in added mass, radiation damping and excitation, heave, surge and pitch, at five
frequencies across the flume band.  The database in config/ is read back, its excitation
table is the CSV the body reads, and its A∞ agrees with A(ω) through the Ogilvie relation.
"""
import numpy as np
import pytest

from rths_nodes.config import CONFIG_DIR
from rths_nodes.data_files import data_file
from rths_nodes.hydro import database, radiation
from rths_nodes.waves import ExcitationTable

SURGE, HEAVE, PITCH = 0, 2, 4
ENTRIES = [(SURGE, SURGE), (HEAVE, HEAVE), (PITCH, PITCH), (SURGE, PITCH), (PITCH, SURGE)]


def _wecsim():
    return database.read(data_file('wecsim_cylinder', 'cylinder_hydrodynamics.nc'))


def _relative(ours, theirs, floor):
    return np.abs(ours - theirs) / np.maximum(np.abs(theirs), floor)


@pytest.fixture(scope='module')
def solved():
    capytaine_step = pytest.importorskip('rths_nodes.hydro.capytaine_step')
    stored = _wecsim()
    omega = np.array([1.52, 2.2, 3.88, 5.36, 6.8])     # on WEC-Sim's grid, below the
    #                                                   first irregular frequency (~8.2 rad/s)
    body = capytaine_step.load_body(data_file('wecsim_cylinder', 'cylinder.dat'))
    ds = capytaine_step.solve(body, omega, water_depth=stored.water_depth, rho=stored.rho,
                              g=stored.g, infinite_frequency=True, progress=False)
    return database.from_dataset(ds), stored


def test_capytaine_step_reproduces_wecsim_stored_results(solved):
    ours, stored = solved
    rows = [int(np.argmin(np.abs(stored.omega - w))) for w in ours.omega]
    assert np.allclose(stored.omega[rows], ours.omega)
    for name in ('added_mass', 'radiation_damping'):
        a, b = getattr(ours, name), getattr(stored, name)[rows]
        for i, j in ENTRIES:
            floor = 0.01 * np.abs(getattr(stored, name)[:, i, j]).max()
            err = _relative(a[:, i, j], b[:, i, j], floor)
            assert err.max() < 0.02, (name, i, j, err)
    for d in (SURGE, HEAVE, PITCH):
        floor = 0.01 * np.abs(stored.excitation[np.isfinite(stored.excitation[:, d]), d]).max()
        err = _relative(ours.excitation[:, d], stored.excitation[rows, d], floor)
        assert err.max() < 0.02, ('excitation', d, err)


def test_the_comparison_can_fail(solved):
    """A 3 % change in the stored heave damping is seen."""
    ours, stored = solved
    rows = [int(np.argmin(np.abs(stored.omega - w))) for w in ours.omega]
    moved = 1.03 * stored.radiation_damping[rows, HEAVE, HEAVE]
    assert _relative(ours.radiation_damping[:, HEAVE, HEAVE], moved, 0.0).max() > 0.02


def test_config_database_reads_back_and_agrees_with_wecsim():
    """config/cylinder.nc (Capytaine 3, written by scripts/hydro_database.py) against the
    stored Capytaine 2.3.1 file on every common frequency from 1 to 7.5 rad/s (above, the
    two versions part as the first irregular frequency, 8.21 rad/s, nears: 3.7 % of the
    heave damping's 1 % floor at 7.96 rad/s)."""
    ours, stored = database.read(CONFIG_DIR / 'cylinder.nc'), _wecsim()
    assert ours.added_mass.shape == (len(ours.omega), 6, 6)
    assert ours.added_mass_inf is not None and ours.omega.max() >= 20.0
    band = (ours.omega >= 1.0) & (ours.omega <= 7.5)
    rows = [int(np.argmin(np.abs(stored.omega - w))) for w in ours.omega[band]]
    for name in ('added_mass', 'radiation_damping'):
        for i, j in ENTRIES:
            ref = getattr(stored, name)[:, i, j]
            err = _relative(getattr(ours, name)[band, i, j], ref[rows], 0.01 * np.abs(ref).max())
            assert err.max() < 0.02, (name, i, j, err.max())


def _spike(omega, b, peak):
    """|B(ω₁) − mean of B(ω₀), B(ω₂)| relative to the peak, on three frequencies."""
    return abs(b[1] - 0.5 * (b[0] + b[2])) / peak


def test_irregular_frequencies_are_where_the_bem_fails_and_are_left_out():
    """The closed-form irregular frequency 10.36 rad/s (k = j_11/R, ω² = g k coth kT) is where
    Capytaine's surge damping jumps by more than 5 % of its peak against its neighbours ±0.2
    rad/s (it is smooth within 1 % at 9.4 rad/s); config/cylinder.nc holds no frequency within
    0.25 rad/s of any irregular frequency below 21 rad/s."""
    capytaine_step = pytest.importorskip('rths_nodes.hydro.capytaine_step')
    body = capytaine_step.load_body(data_file('wecsim_cylinder', 'cylinder.dat'))
    radius, draft = capytaine_step.mesh_radius_and_draft(body)
    irregular = capytaine_step.irregular_frequencies(radius, draft, 21.0)
    assert irregular[:4] == pytest.approx([8.211, 10.363, 12.439, 14.023], abs=2e-3)
    surge = body.__class__(mesh=body.mesh, dofs={'Surge': body.dofs['Surge']}, name='surge')
    peak = np.abs(_wecsim().radiation_damping[:, SURGE, SURGE]).max()
    spikes = []
    for centre in (irregular[1], 9.4):
        omega = centre + np.array([-0.2, 0.0, 0.2])
        ds = capytaine_step.solve(surge, omega, water_depth=50.0, infinite_frequency=False,
                                  diffraction=False, progress=False)
        b = ds['radiation_damping'].values[:, 0, 0]
        spikes.append(abs(b[1] - 0.5 * (b[0] + b[2])) / peak)
    assert spikes[0] > 0.05 and spikes[1] < 0.01, spikes
    ours = database.read(CONFIG_DIR / 'cylinder.nc')
    assert np.abs(ours.omega[:, None] - irregular[None, :]).min() > 0.25


def test_excitation_table_is_derived_from_the_database():
    db = database.read(CONFIG_DIR / 'cylinder.nc')
    table = ExcitationTable.from_csv(CONFIG_DIR / 'cylinder_excitation.csv')
    x = table.at(table.omega)
    direct = np.array([[np.interp(w, db.omega, db.excitation[:, d].real)
                        + 1j * np.interp(w, db.omega, db.excitation[:, d].imag)
                        for d in range(6)] for w in table.omega])
    assert np.abs(x - direct).max() < 1e-6 * np.abs(direct).max()


def test_infinite_frequency_added_mass_agrees_with_ogilvie():
    """A(ω) = A∞ − (1/ω) ∫ K(t) sin ωt dt with K from B(ω) alone: the ω = ∞ solve and the
    finite-frequency A(ω) must agree within 2 % of A(ω) in heave, surge and pitch."""
    db = database.read(CONFIG_DIR / 'cylinder.nc')
    t = np.arange(0.0, 30.0, 0.005)
    kernel = radiation.impulse_response(db.omega, db.radiation_damping, t)
    omega = np.array([2.0, 3.0, 4.0, 5.0, 6.0, 8.0])
    k_hat = radiation.frequency_response(t, kernel, omega)
    for i, j in ENTRIES[:3]:
        ogilvie = db.added_mass_inf[i, j] + k_hat[:, i, j].imag / omega
        bem = np.array([db.at(w)[0][i, j] for w in omega])
        assert np.abs(ogilvie - bem).max() < 0.02 * np.abs(bem).max(), (i, j, ogilvie, bem)
