"""WEC body proxy: the lab-scale Sub-WEC in the flume, with its motion tracking.

Linear 6-DOF rigid body about the waterline reference point O (DOFs surge, sway, heave [m];
roll, pitch, yaw [rad]), Cummins' equation with the radiation as `wec_body.radiation` says:

    constant:     (M_rb + A(ω_ref)) ẍ = F_exc − B(ω_ref) ẋ − C x + F_visc + F_buoy + W_line
    state_space,  (M_rb + A∞) ẍ = F_exc − ∫₀ᵗ K(t − τ) ẋ(τ) dτ − C x + F_visc + F_buoy + W_line
    convolution:

K(t) from the BEM database's B(ω) (rths_nodes/hydro/radiation.py): state_space integrates the
fitted realisation ż = A_r z + B_r ẋ, F_rad = C_r z inside the same RK4 stages as the body
(z is part of the RK4 state); convolution evaluates the integral directly at every RK4 stage
by the trapezoidal rule over the velocity history at the steps and, over the part of the
step the stage has advanced, the stage's own velocity (K tabulated at half steps).
W_line, given about G, is moved to O with G where the body's attitude puts it (recordings made
before 2026-12-15 kept G fixed, which dropped the pretension's pitch and roll stiffness
T0·|z_G| = 115 N m/rad: docs/body_hydrodynamics.md).
F_visc = −B_lin ẋ − ½ρ C_d A |u_r| u_r per DOF (WEC-Sim's linearDamping and viscDrag), u_r
the body's velocity, or relative to the undisturbed flow at the body (deep-water orbital
velocity at `viscous.flow_depth`) if `viscous.relative_velocity`; the heave drag of the flat
bottom, ½ρ C_d,heave πR² |ż|ż, adds to heave as before.

M_rb is the rigid-body mass matrix about O with the centre of gravity at z_G; C the
hydrostatic and gravitational restoring matrix computed from the cylinder's geometry;
F_buoy = (ρgV − mg) ẑ the net buoyancy that the tether pretension balances; W_line the
actuator line's wrench (published about the centre of gravity, moved to O here), held over
the step (zero-order hold: the body at step k uses the wrench of step k−1).  RK4 at Δt_con.

The measured motion is the true motion plus Gaussian sensor noise, through the paper's moving
average and low-pass filter.
"""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from .config import CONFIG_DIR
from .filters import TrackingFilter, track
from .froude import FroudeScaling
from .hydro import database as hydro_database
from .hydro import fit_cache, radiation
from .noise import NormalRows
from .rigid_body import point_kinematics, rotate
from .timing import NS_PER_S, Schedule
from .waves import ExcitationTable, WaveExcitation, sea_from_params


class BodyOutput(NamedTuple):
    """Body state at the start of step k (lab scale, displacements from equilibrium)."""

    step: int
    position: np.ndarray              # (6,) [m, rad]
    velocity: np.ndarray              # (6,) [m/s, rad/s]
    measured_position: np.ndarray     # (6,)
    measured_velocity: np.ndarray     # (6,)
    fairlead_position: np.ndarray     # (3,) true [m]
    fairlead_velocity: np.ndarray     # (3,) true [m/s]
    measured_fairlead_position: np.ndarray  # (3,)
    measured_fairlead_velocity: np.ndarray  # (3,)
    wave_elevation: float             # [m]


def body_output(step: int, observed: np.ndarray, elevation: float) -> BodyOutput:
    """The BodyOutput of step k from what _observe wrote (OBSERVED,) and η [m]."""
    o = observed
    return BodyOutput(step, o[0:6], o[6:12], o[12:18], o[18:24], o[24:27], o[27:30],
                      o[30:33], o[33:36], float(elevation))


def rigid_body_mass(mass: float, z_g: float, inertia_g: np.ndarray) -> np.ndarray:
    """6×6 mass matrix about O for a body with its centre of gravity at (0, 0, z_G) [m] and
    principal inertias about G [kg m²]."""
    m = np.zeros((6, 6))
    m[0:3, 0:3] = mass * np.eye(3)
    m[0, 4] = m[4, 0] = mass * z_g
    m[1, 3] = m[3, 1] = -mass * z_g
    m[3, 3] = inertia_g[0] + mass * z_g ** 2
    m[4, 4] = inertia_g[1] + mass * z_g ** 2
    m[5, 5] = inertia_g[2]
    return m


def hydrostatic_stiffness(rho: float, g: float, radius: float, draft: float, volume: float,
                          mass: float, z_g: float) -> np.ndarray:
    """Restoring matrix of a floating vertical cylinder about its waterline centre.

    C33 = ρ g π R², C44 = C55 = ρ g (π R⁴/4 + V z_B) − m g z_G with z_B = −draft/2.
    """
    c = np.zeros((6, 6))
    c[2, 2] = rho * g * np.pi * radius ** 2
    z_b = -draft / 2.0
    c[3, 3] = c[4, 4] = rho * g * (np.pi * radius ** 4 / 4.0 + volume * z_b) - mass * g * z_g
    return c


NO_MEMORY = (np.zeros(0), np.zeros((0, 0)), np.zeros((0, 4), dtype=np.int64), np.zeros((0, 2)))
#            z, A_r, index, gain: constant coefficients as a memory of order 0
EXCITATION_BLOCK = 256       # half steps of wave excitation computed at a time: ~0.3 ms
#                             of work every 128 steps, inside a 2 ms real-time slot


@njit(cache=True)
def _wave_block(t0, dt_half, n, omega, phase, amplitude, re, im, ramp_time):
    """Excitation F (n, 6) [N, N m] and elevation η (n,) [m] at t0 + j·dt_half [s].

    cos/sin of ω_i t + φ_i are exact at t0 and advanced by the rotation e^{i ω_i dt_half}
    (relative error ~1e-16 per half step, re-anchored every block); sums in fixed order."""
    m = omega.shape[0]
    c = np.cos(omega * t0 + phase)
    s = np.sin(omega * t0 + phase)
    rc = np.cos(omega * dt_half)
    rs = np.sin(omega * dt_half)
    force = np.zeros((n, 6))
    eta = np.zeros(n)
    re0, re1, re2, re3, re4, re5 = re[0], re[1], re[2], re[3], re[4], re[5]
    im0, im1, im2, im3, im4, im5 = im[0], im[1], im[2], im[3], im[4], im[5]
    for j in range(n):
        t = t0 + j * dt_half
        ramp = 1.0
        if ramp_time > 0.0 and t < ramp_time:
            ramp = 0.5 * (1.0 - np.cos(np.pi * t / ramp_time))
        # the sums in scalars (registers): the same order as into force[j, d], faster
        f0 = f1 = f2 = f3 = f4 = f5 = e = 0.0
        for i in range(m):
            ci, si = c[i], s[i]
            f0 += re0[i] * ci + im0[i] * si
            f1 += re1[i] * ci + im1[i] * si
            f2 += re2[i] * ci + im2[i] * si
            f3 += re3[i] * ci + im3[i] * si
            f4 += re4[i] * ci + im4[i] * si
            f5 += re5[i] * ci + im5[i] * si
            e += amplitude[i] * ci
            c[i], s[i] = ci * rc[i] - si * rs[i], si * rc[i] + ci * rs[i]
        force[j, 0], force[j, 1], force[j, 2] = f0 * ramp, f1 * ramp, f2 * ramp
        force[j, 3], force[j, 4], force[j, 5] = f3 * ramp, f4 * ramp, f5 * ramp
        eta[j] = e * ramp
    return force, eta


OBSERVED = 36      # what _observe writes: x, v, measured x, v (6 each), fp, fv, mfp, mfv (3 each)


@njit(cache=True)
def _observe(x, v, normals, sigma, ring, count, y, alpha, fairlead, out):
    """Motion tracking: true state + noise through the filters, and the fairlead's true and
    measured kinematics, written to out (OBSERVED,): x, v, measured x, measured v, fp, fv,
    mfp, mfv."""
    noisy = np.empty(12)
    noisy[:6] = x
    noisy[6:] = v
    noisy += normals * sigma
    measured = track(noisy, ring, count, y, alpha)
    fp, fv = point_kinematics(x, v, fairlead)
    mfp, mfv = point_kinematics(measured[:6], measured[6:], fairlead)
    out[0:6] = x
    out[6:12] = v
    out[12:24] = measured
    out[24:27] = fp
    out[27:30] = fv
    out[30:33] = mfp
    out[33:36] = mfv


@njit(cache=True)
def _wrench_about_o(w, cg):
    """A wrench about G [N, N m] moved to the waterline origin O (G at cg from O)."""
    return np.array([w[0], w[1], w[2], w[3] + cg[1] * w[2] - cg[2] * w[1],
                     w[4] + cg[2] * w[0] - cg[0] * w[2], w[5] + cg[0] * w[1] - cg[1] * w[0]])


@njit(cache=True)
def _flow_block(t0, dt_half, n, omega, phase, amplitude, decay, ramp_time):
    """Undisturbed flow velocity at the body (n, 6) [m/s] at t0 + j·dt_half [s]: the
    deep-water orbital velocity of η = Σ a cos(ωt + φ) (waves along +x) at the depth where
    decay = e^{kz}: surge u = Σ aω e^{kz} cos(·), heave w = −Σ aω e^{kz} sin(·); zero in
    the other DOFs."""
    flow = np.zeros((n, 6))
    for j in range(n):
        t = t0 + j * dt_half
        ramp = 1.0
        if ramp_time > 0.0 and t < ramp_time:
            ramp = 0.5 * (1.0 - np.cos(np.pi * t / ramp_time))
        for i in range(omega.shape[0]):
            arg = omega[i] * t + phase[i]
            speed = amplitude[i] * omega[i] * decay[i] * ramp
            flow[j, 0] += speed * np.cos(arg)
            flow[j, 2] -= speed * np.sin(arg)
    return flow


@njit(cache=True)
def _acceleration_into(out, f_exc, x, v, f_rad, u_flow, w_o, inv_mass, damping, stiffness,
                       net_buoyancy, quadratic, force):
    """out = (M + A∞)⁻¹ [F_exc − F_rad − B_lin v − C x + W − quadratic |v − u|(v − u)]
    + buoyancy, written into out (6,) with force (6,) as scratch; the sums in index order
    (small_linalg.matvec's), without allocating."""
    for i in range(6):
        damped = 0.0
        restored = 0.0
        for j in range(6):
            damped += damping[i, j] * v[j]
        for j in range(6):
            restored += stiffness[i, j] * x[j]
        force[i] = f_exc[i] - f_rad[i] - damped - restored + w_o[i]
    force[2] += net_buoyancy
    for d in range(6):
        u = v[d] - u_flow[d]
        force[d] -= quadratic[d] * abs(u) * u
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += inv_mass[i, j] * force[j]
        out[i] = acc


@njit(cache=True)
def _memory_acceleration(f_exc, x, v, f_rad, u_flow, w_o, inv_mass, damping, stiffness,
                         net_buoyancy, quadratic):
    """(M + A∞)⁻¹ [F_exc − F_rad − B_lin v − C x + W − quadratic |v − u|(v − u)] + buoyancy."""
    out = np.empty(6)
    _acceleration_into(out, f_exc, x, v, f_rad, u_flow, w_o, inv_mass, damping, stiffness,
                       net_buoyancy, quadratic, np.empty(6))
    return out


@njit(cache=True)
def _line_about_o(w, cg, x):
    """The line wrench about G moved to O with G where the body's attitude x[3:6] puts it
    (the actuator's moment arm rotates with the body, so must G's: with a fixed G the
    pretension's pitch stiffness T0·|z_G| = 115 N m/rad is lost)."""
    return _wrench_about_o(w, rotate(x[3], x[4], x[5], cg))


@njit(cache=True)
def _memory_rate_into(rate, z, v, a_r, index, gain):
    """rate = ż = A_r z + B_r ẋ of the radiation states, A_r block diagonal and B_r one
    entry per state (index, gain as StateSpaceRadiation.per_state gives them)."""
    for s in range(z.shape[0]):
        acc = 0.0
        for t in range(index[s, 0], index[s, 1]):
            acc += a_r[s, t] * z[t]
        rate[s] = acc + gain[s, 0] * v[index[s, 2]]


@njit(cache=True)
def _memory_force_into(force, z, index, gain):
    """force = F_rad = C_r z [N, N m], C_r one entry per state."""
    force[:] = 0.0
    for s in range(z.shape[0]):
        force[index[s, 3]] += gain[s, 1] * z[s]


@njit(cache=True)
def _step_rows(f, u, row):
    """Excitation and flow at the start, middle and end of the step whose start is row."""
    return f[row], f[row + 1], f[row + 2], u[row], u[row + 1], u[row + 2]


@njit(cache=True)
def _stage(dt_stage, x, v, z, dx, dv, dz, xs, vs, zs):
    """xs, vs, zs = x + dt_stage·dx, v + dt_stage·dv, z + dt_stage·dz (an RK4 stage's
    state)."""
    for i in range(6):
        xs[i] = x[i] + dt_stage * dx[i]
        vs[i] = v[i] + dt_stage * dv[i]
    for i in range(z.shape[0]):
        zs[i] = z[i] + dt_stage * dz[i]


@njit(cache=True)
def _rk4_state_space(dt, x, v, z, line_wrench_g, cg, f, u, row, inv_mass, damping, stiffness,
                     net_buoyancy, quadratic, a_r, index, gain):
    """One RK4 step of body and radiation states together (ż = A_r z + B_r v); x, v, z
    advanced in place.  f, u: excitation and flow at half steps, rows row .. row + 2 the
    step's start, middle and end.  Two scratch allocations per step (this runs 500 times
    per second of lab time, and small arrays cost more to allocate than to fill)."""
    f_start, f_mid, f_end, u_start, u_mid, u_end = _step_rows(f, u, row)
    w = np.empty((14, 6))      # stage x, v (2..4), accelerations (1..4), F_rad, W_O, force
    xs, vs = w[0:3], w[3:6]
    acc, f_rad, w_o, force = w[6:10], w[10], w[11], w[12]
    nz = z.shape[0]
    m = np.empty((5, nz))      # stage z (2..4), then k1..k4 in rows 0..3 of m[1:]
    zs, k = m[0:1], m[1:5]
    stage_x, stage_v, stage_z = x, v, z
    f_stage = (f_start, f_mid, f_mid, f_end)
    u_stage = (u_start, u_mid, u_mid, u_end)
    for n in range(4):
        if n > 0:
            _stage((0.5 if n < 3 else 1.0) * dt, x, v, z, stage_v, acc[n - 1], k[n - 1],
                   xs[n - 1], vs[n - 1], zs[0])
            stage_x, stage_v, stage_z = xs[n - 1], vs[n - 1], zs[0]
        _memory_force_into(f_rad, stage_z, index, gain)
        w_o[:] = _line_about_o(line_wrench_g, cg, stage_x)
        _acceleration_into(acc[n], f_stage[n], stage_x, stage_v, f_rad, u_stage[n], w_o,
                           inv_mass, damping, stiffness, net_buoyancy, quadratic, force)
        _memory_rate_into(k[n], stage_z, stage_v, a_r, index, gain)
    sixth = dt / 6.0
    for i in range(6):
        x_new = x[i] + sixth * (v[i] + 2.0 * vs[0, i] + 2.0 * vs[1, i] + vs[2, i])
        v[i] = v[i] + sixth * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
        x[i] = x_new
    for i in range(nz):
        z[i] = z[i] + sixth * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


@njit(cache=True)
def _convolution_past(dt, history, head, count, kvals, pi, pj, length, c):
    """dt · trapezoid of K(t_n + c·dt/2 − t_m) v_m over the stored steps m ≤ n
    (history[:, head] = v_n, older ones behind it in the ring; count samples stored, at most
    length + 1).  The oldest sample's weight is ½ only if it is the start of the run."""
    f = np.zeros(6)
    if count < 2:
        return f
    size = history.shape[1]
    oldest = head - count + 1
    if oldest < 0:
        oldest += size
    for p in range(pi.shape[0]):
        k = kvals[c, p]
        v = history[pj[p]]
        acc = 0.0
        first = min(count, head + 1)           # lags 0 .. head without wrapping
        for lag in range(first):
            acc += k[lag] * v[head - lag]
        for lag in range(first, count):
            acc += k[lag] * v[head - lag + size]
        acc -= 0.5 * k[0] * v[head]
        if count <= length:
            acc -= 0.5 * k[count - 1] * v[oldest]
        f[pi[p]] += acc
    return f * dt


@njit(cache=True)
def _convolution_stage(dt, past, v_n, v_stage, kvals, pi, pj, c):
    """The radiation force at t_n + c·dt/2 with the stage velocity v_stage: the past plus
    the trapezoid over [t_n, t_n + c·dt/2]."""
    f = past.copy()
    if c > 0:
        width = 0.25 * c * dt
        for p in range(pi.shape[0]):
            f[pi[p]] += width * (kvals[c, p, 0] * v_n[pj[p]] + kvals[0, p, 0] * v_stage[pj[p]])
    return f


@njit(cache=True)
def _rk4_convolution(dt, x, v, line_wrench_g, cg, f, u, row, inv_mass, damping, stiffness,
                     net_buoyancy, quadratic, history, head, count, kvals, pi, pj, length):
    """One RK4 step with the radiation force as the direct convolution at every stage (f,
    u, row as for _rk4_state_space)."""
    f_start, f_mid, f_end, u_start, u_mid, u_end = _step_rows(f, u, row)
    p0 = _convolution_past(dt, history, head, count, kvals, pi, pj, length, 0)
    p1 = _convolution_past(dt, history, head, count, kvals, pi, pj, length, 1)
    p2 = _convolution_past(dt, history, head, count, kvals, pi, pj, length, 2)
    a1 = _memory_acceleration(f_start, x, v, p0, u_start, _line_about_o(line_wrench_g, cg, x),
                              inv_mass, damping, stiffness, net_buoyancy, quadratic)
    x2, v2 = x + 0.5 * dt * v, v + 0.5 * dt * a1
    a2 = _memory_acceleration(f_mid, x2, v2, _convolution_stage(dt, p1, v, v2, kvals, pi, pj, 1),
                              u_mid, _line_about_o(line_wrench_g, cg, x2), inv_mass, damping,
                              stiffness, net_buoyancy, quadratic)
    x3, v3 = x + 0.5 * dt * v2, v + 0.5 * dt * a2
    a3 = _memory_acceleration(f_mid, x3, v3, _convolution_stage(dt, p1, v, v3, kvals, pi, pj, 1),
                              u_mid, _line_about_o(line_wrench_g, cg, x3), inv_mass, damping,
                              stiffness, net_buoyancy, quadratic)
    x4, v4 = x + dt * v3, v + dt * a3
    a4 = _memory_acceleration(f_end, x4, v4, _convolution_stage(dt, p2, v, v4, kvals, pi, pj, 2),
                              u_end, _line_about_o(line_wrench_g, cg, x4), inv_mass, damping,
                              stiffness, net_buoyancy, quadratic)
    return (x + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))


_FITS: dict = {}


def _config_file(value: str) -> Path:
    """A file a body parameter names: absolute, or relative to config/."""
    path = Path(value)
    return path if path.is_absolute() else CONFIG_DIR / path


def radiation_model(path, mode: str, dt: float, kernel_length: float, tolerance: float):
    """(database, state-space realisation or convolution kernel) for a database file, cached
    by the file's content per process (a node's warm-up and its run fit once; so does a study
    worker whose every point brings its own copy of the file) and on disk between processes
    (hydro.fit_cache)."""
    path = Path(path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    key = (digest, mode, dt, kernel_length, tolerance)
    if key not in _FITS:
        _FITS[key] = fit_cache.load(key) or _radiation_model(path, mode, dt, kernel_length,
                                                             tolerance, key)
    return _FITS[key]


def _radiation_model(path: Path, mode: str, dt: float, kernel_length: float,
                     tolerance: float, key: tuple):
    """radiation_model's read and fit, stored in the disk cache (hydro.fit_cache)."""
    db = hydro_database.read(path)
    if db.added_mass_inf is None:
        raise ValueError(f'{path}: no infinite-frequency added mass (added_mass_inf); '
                         'regenerate it with scripts/hydro_database.py')
    if mode == 'state_space':
        memory = radiation.fit_state_space(db.omega, db.radiation_damping,
                                           tolerance=tolerance, t_end=kernel_length, dt=dt)
    else:
        memory = radiation.convolution_kernel(db.omega, db.radiation_damping, dt,
                                              kernel_length)
    fit_cache.store(key, (db, memory))
    return db, memory


class WecBody:
    """The numerical core of the `wec_body` node (no ROS)."""

    def __init__(self, params: dict, schedule: Schedule, excitation_table: ExcitationTable):
        self.schedule = schedule
        self.dt = schedule.dt_con
        rho, g = params['rho_lab'], params['gravity']
        self.mass = params['mass']
        self.z_g = params['centre_of_gravity_z']
        self.centre_of_gravity = np.array([0.0, 0.0, self.z_g])
        self.fairlead = np.array(params['fairlead'])
        inertia = np.array(params['inertia'])
        self.rigid_mass = rigid_body_mass(self.mass, self.z_g, inertia)
        self.radiation = params['radiation']
        self.stiffness = hydrostatic_stiffness(rho, g, params['radius'], params['draft'],
                                               params['displaced_volume'], self.mass, self.z_g)
        self.net_buoyancy = rho * g * params['displaced_volume'] - self.mass * g   # [N]
        self.drag = 0.5 * rho * params['heave_drag_coefficient'] * np.pi * params['radius'] ** 2
        # WEC-Sim's viscDrag (½ρ C_d A per DOF) and linearDamping (6×6)
        self.quadratic = 0.5 * rho * np.array(params['viscous.drag_coefficient']) \
            * np.array(params['viscous.characteristic_area'])
        self.quadratic[2] += self.drag
        self.linear_damping = np.array(params['viscous.linear_damping']).reshape(6, 6)
        self.relative_velocity = params['viscous.relative_velocity']
        self.database = None
        if self.radiation == 'constant':
            added = np.array(params['added_mass']).reshape(6, 6)
            damping = np.array(params['radiation_damping']).reshape(6, 6)
            self.total_mass = self.rigid_mass + 0.5 * (added + added.T)
            self.damping = 0.5 * (damping + damping.T) + self.linear_damping
        else:
            path = _config_file(params['hydro_database'])
            self.database, self.memory = radiation_model(
                path, self.radiation, self.dt, params['radiation_kernel_length'],
                params['radiation_fit_tolerance'])
            a_inf = self.database.added_mass_inf
            self.total_mass = self.rigid_mass + 0.5 * (a_inf + a_inf.T)
            self.damping = self.linear_damping.copy()
        self.inverse_mass = np.linalg.inv(self.total_mass)

        seeds = np.random.SeedSequence(params['seed']).spawn(2)
        wave_rng, noise_rng = (np.random.Generator(np.random.PCG64(s)) for s in seeds)
        self.noise = NormalRows(noise_rng, 12)         # the tracker's 12 channels per step
        if params['waves.spectrum'] == 'elevation_file':
            params = {**params,
                      'waves.elevation_file': str(_config_file(params['waves.elevation_file']))}
        froude = FroudeScaling(params['scale'], params['rho_full'], params['rho_lab'])
        sea = sea_from_params(params, wave_rng, froude)
        ramp = params['waves.ramp_time'] / (froude.factor('time')
                                            if params['waves.scale'] == 'full' else 1.0)
        self.excitation = WaveExcitation(sea, excitation_table, ramp)
        k = sea.omega ** 2 / g                              # deep water
        self._flow_decay = np.exp(k * params['viscous.flow_depth'])
        self.noise_sigma = np.array([params['sensor.position_noise']] * 3
                                    + [params['sensor.angle_noise']] * 3
                                    + [params['sensor.velocity_noise']] * 3
                                    + [params['sensor.angular_velocity_noise']] * 3)

        self.x = np.zeros(6)
        self.x[2] = params['initial_heave']
        self.v = np.zeros(6)
        if self.radiation == 'state_space':
            self.z = np.zeros(self.memory.order)
            self._per_state = self.memory.per_state()
        elif self.radiation == 'convolution':
            self.history = np.zeros((6, self.memory.length + 1))   # ring of ẋ at the steps
            self._head = 0
            self._count = 1                   # v_0 stored
            self.history[:, 0] = self.v
        self.filter = TrackingFilter(params['sensor.moving_average_window'],
                                     params['sensor.lowpass_cutoff'], self.dt,
                                     np.concatenate([self.x, self.v]))
        self.last_step: int | None = None
        self._blocks: dict = {}                 # wave_block's cache

    @classmethod
    def from_config(cls, config) -> 'WecBody':
        params = config.node('wec_body')
        for key in ('hydro_database', 'waves.elevation_file'):
            if params[key]:
                params[key] = str(config.resolve_path(params[key]))
        table = ExcitationTable.from_csv(config.resolve_path(params['excitation_file']))
        return cls(params, config.schedule(), table)

    def static_line_wrench(self) -> np.ndarray:
        """The line wrench about G that holds the body at rest in calm water [N, N m]."""
        return np.array([0.0, 0.0, -self.net_buoyancy, 0.0, 0.0, 0.0])

    def wave_block(self, block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wave excitation F (EXCITATION_BLOCK + 3, 6) [N, N m], elevation η [m] and flow
        (rows, 6) [m/s] at half steps block·EXCITATION_BLOCK + j (lab time h·Δt_con/2, from
        integer nanoseconds).  Blocks hold EXCITATION_BLOCK + 3 half steps, so one step never
        straddles two; the last two blocks asked for are kept."""
        cached = self._blocks.get(block)
        if cached is None:
            e = self.excitation
            first = block * EXCITATION_BLOCK
            t0 = (first * self.schedule.dt_con_ns) / (2 * NS_PER_S)
            dt_half = self.schedule.dt_con_ns / (2 * NS_PER_S)
            force, eta = _wave_block(t0, dt_half, EXCITATION_BLOCK + 3, e.sea.omega,
                                     e.sea.phase, e.sea.amplitude, e.re, e.im, e.ramp_time)
            if self.relative_velocity:
                flow = _flow_block(t0, dt_half, EXCITATION_BLOCK + 3, e.sea.omega,
                                   e.sea.phase, e.sea.amplitude, self._flow_decay,
                                   e.ramp_time)
            else:
                flow = np.zeros((EXCITATION_BLOCK + 3, 6))
            self._blocks = {k: v for k, v in self._blocks.items() if k == block - 1}
            cached = self._blocks[block] = (force, eta, flow)
        return cached

    def _wave(self, half_step: int):
        """(row of half_step, F, η, flow) of the block that holds half steps half_step ..
        half_step + 2."""
        block = half_step // EXCITATION_BLOCK
        return (half_step - block * EXCITATION_BLOCK, *self.wave_block(block))

    def advance(self, line_wrench_g: np.ndarray, step: int) -> None:
        """Integrate one Δt_con from step k−1 to step k with the line wrench about G held."""
        row, f, _, u = self._wave(2 * (step - 1))
        w = np.asarray(line_wrench_g, dtype=float)
        common = (w, self.centre_of_gravity, f, u, row, self.inverse_mass, self.damping,
                  self.stiffness, self.net_buoyancy, self.quadratic)
        if self.radiation == 'state_space':
            _rk4_state_space(self.dt, self.x, self.v, self.z, *common, self.memory.a,
                             *self._per_state)
        elif self.radiation == 'convolution':
            k = self.memory
            self.x, self.v = _rk4_convolution(self.dt, self.x, self.v, *common, self.history,
                                              self._head, self._count, k.values, k.i, k.j,
                                              k.length)
            self._head = (self._head + 1) % self.history.shape[1]
            self.history[:, self._head] = self.v
            self._count = min(self._count + 1, self.history.shape[1])
        else:                                   # constant: a memory of order 0
            _rk4_state_space(self.dt, self.x, self.v, NO_MEMORY[0], *common, *NO_MEMORY[1:])

    @property
    def compiled(self) -> bool:
        """Whether rths_nodes.engine_loop can step this body (all but the convolution)."""
        return self.radiation != 'convolution'

    def loop_arrays(self) -> tuple:
        """The arrays and constants engine_loop's B(k) works on, this body's own state
        included (x, v, z and the tracker's ring and output are advanced in place; the
        tracker's sample count is the 1-element array `count`, read back by
        `after_loop`)."""
        tracker = self.filter
        if self.radiation == 'state_space':
            memory = (self.z, self.memory.a, *self._per_state)
        else:
            memory = NO_MEMORY
        self._loop_count = np.array([tracker.count], dtype=np.int64)
        return (self.dt, self.x, self.v, memory[0], self.centre_of_gravity, self.inverse_mass,
                self.damping, self.stiffness, self.net_buoyancy, self.quadratic, *memory[1:],
                self.noise_sigma, tracker.ring, self._loop_count, tracker.y, tracker.alpha,
                self.fairlead)

    def after_loop(self, last_step: int) -> None:
        """Take back the tracker's count after engine_loop stepped the body to last_step."""
        self.filter.count = int(self._loop_count[0])
        self.last_step = last_step

    def radiation_force(self) -> np.ndarray:
        """The radiation memory force ∫K(t − τ)ẋ(τ)dτ at the current state [N, N m] (for
        constant coefficients B(ω_ref) ẋ), the force the body's equation subtracts."""
        if self.radiation == 'state_space':
            return self.memory.c @ self.z
        if self.radiation == 'convolution':
            k = self.memory
            return _convolution_past(self.dt, self.history, self._head, self._count, k.values,
                                     k.i, k.j, k.length, 0)
        return (self.damping - self.linear_damping) @ self.v

    def step(self, step: int, line_wrench_g: np.ndarray | None) -> BodyOutput:
        """Produce the state of step k.  For k > 0 the body first advances from t_{k−1} with
        the line wrench of step k−1; at k = 0 it reports its initial state."""
        expected = 0 if self.last_step is None else self.last_step + 1
        if step != expected:
            raise ValueError(f'wec_body: asked for step {step}, expected {expected}')
        if step > 0:
            if line_wrench_g is None:
                raise ValueError(f'wec_body: step {step} needs the line wrench of step {step - 1}')
            self.advance(line_wrench_g, step)
        self.last_step = step
        tracker = self.filter
        o = np.empty(OBSERVED)
        _observe(self.x, self.v, self.noise.next(), self.noise_sigma,
                 tracker.ring, tracker.count, tracker.y, tracker.alpha, self.fairlead, o)
        tracker.count += 1
        row, _, eta, _ = self._wave(2 * step)
        return body_output(step, o, eta[row])
