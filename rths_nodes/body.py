"""WEC body proxy: the lab-scale Sub-WEC in the flume, with its motion tracking.

Linear 6-DOF rigid body about the waterline reference point O (DOFs surge, sway, heave [m];
roll, pitch, yaw [rad]), frequency-independent hydrodynamics (Cummins' equation with the
radiation kernel replaced by A(ω_ref), B(ω_ref)):

    (M_rb + A) ẍ = F_exc(t) − B ẋ − C x − F_drag(ż) + F_buoy + W_line

M_rb is the rigid-body mass matrix about O with the centre of gravity at z_G; C the
hydrostatic and gravitational restoring matrix computed from the cylinder's geometry;
F_buoy = (ρgV − mg) ẑ the net buoyancy that the tether pretension balances; W_line the
actuator line's wrench (published about the centre of gravity, moved to O here), held over
the step (zero-order hold: the body at step k uses the wrench of step k−1).  RK4 at Δt_con.

The measured motion is the true motion plus Gaussian sensor noise, through the paper's moving
average and low-pass filter.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .filters import TrackingFilter, track
from .rigid_body import point_kinematics
from .timing import NS_PER_S, Schedule
from .waves import ExcitationTable, WaveComponents, WaveExcitation


@dataclass(frozen=True)
class BodyOutput:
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
    for j in range(n):
        t = t0 + j * dt_half
        ramp = 1.0
        if ramp_time > 0.0 and t < ramp_time:
            ramp = 0.5 * (1.0 - np.cos(np.pi * t / ramp_time))
        for i in range(m):
            for d in range(6):
                force[j, d] += re[d, i] * c[i] + im[d, i] * s[i]
            eta[j] += amplitude[i] * c[i]
            c[i], s[i] = c[i] * rc[i] - s[i] * rs[i], s[i] * rc[i] + c[i] * rs[i]
        for d in range(6):
            force[j, d] *= ramp
        eta[j] *= ramp
    return force, eta


@njit(cache=True)
def _observe(x, v, normals, sigma, ring, count, y, alpha, fairlead):
    """Motion tracking: true state + noise through the filters, and the fairlead's true and
    measured kinematics.  Returns (measured 12-vector, fp, fv, mfp, mfv)."""
    noisy = np.empty(12)
    noisy[:6] = x
    noisy[6:] = v
    noisy += normals * sigma
    measured = track(noisy, ring, count, y, alpha)
    fp, fv = point_kinematics(x, v, fairlead)
    mfp, mfv = point_kinematics(measured[:6], measured[6:], fairlead)
    return measured, fp, fv, mfp, mfv


@njit(cache=True)
def _wrench_about_o(w, cg):
    """A wrench about G [N, N m] moved to the waterline origin O (G at cg from O)."""
    return np.array([w[0], w[1], w[2], w[3] + cg[1] * w[2] - cg[2] * w[1],
                     w[4] + cg[2] * w[0] - cg[0] * w[2], w[5] + cg[0] * w[1] - cg[1] * w[0]])


@njit(cache=True)
def _acceleration(f_exc, x, v, w_o, inv_mass, damping, stiffness, net_buoyancy, drag):
    force = f_exc - damping @ v - stiffness @ x + w_o
    force[2] += net_buoyancy - drag * abs(v[2]) * v[2]
    return inv_mass @ force


@njit(cache=True)
def _rk4(dt, x, v, line_wrench_g, cg, f_start, f_mid, f_end, inv_mass, damping, stiffness,
         net_buoyancy, drag):
    """One classical Runge-Kutta step of the body with the line wrench about G held and the
    wave excitation at the start, middle and end of the step."""
    w_o = _wrench_about_o(line_wrench_g, cg)
    a1 = _acceleration(f_start, x, v, w_o, inv_mass, damping, stiffness, net_buoyancy, drag)
    x2, v2 = x + 0.5 * dt * v, v + 0.5 * dt * a1
    a2 = _acceleration(f_mid, x2, v2, w_o, inv_mass, damping, stiffness, net_buoyancy, drag)
    x3, v3 = x + 0.5 * dt * v2, v + 0.5 * dt * a2
    a3 = _acceleration(f_mid, x3, v3, w_o, inv_mass, damping, stiffness, net_buoyancy, drag)
    x4, v4 = x + dt * v3, v + dt * a3
    a4 = _acceleration(f_end, x4, v4, w_o, inv_mass, damping, stiffness, net_buoyancy, drag)
    return (x + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))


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
        added = np.array(params['added_mass']).reshape(6, 6)
        damping = np.array(params['radiation_damping']).reshape(6, 6)
        self.total_mass = rigid_body_mass(self.mass, self.z_g, inertia) + 0.5 * (added + added.T)
        self.inverse_mass = np.linalg.inv(self.total_mass)
        self.damping = 0.5 * (damping + damping.T)
        self.stiffness = hydrostatic_stiffness(rho, g, params['radius'], params['draft'],
                                               params['displaced_volume'], self.mass, self.z_g)
        self.net_buoyancy = rho * g * params['displaced_volume'] - self.mass * g   # [N]
        self.drag = 0.5 * rho * params['heave_drag_coefficient'] * np.pi * params['radius'] ** 2

        seeds = np.random.SeedSequence(params['seed']).spawn(2)
        wave_rng, self.noise_rng = (np.random.Generator(np.random.PCG64(s)) for s in seeds)
        spectrum = params['waves.spectrum']
        if spectrum == 'jonswap':
            sea = WaveComponents.irregular(
                params['waves.significant_height'], params['waves.peak_period'],
                params['waves.gamma'], params['waves.components'],
                params['waves.min_frequency'], params['waves.max_frequency'], wave_rng)
        elif spectrum == 'regular':
            sea = WaveComponents.regular(params['waves.significant_height'],
                                         params['waves.peak_period'])
        else:
            sea = WaveComponents.calm()
        self.excitation = WaveExcitation(sea, excitation_table, params['waves.ramp_time'])
        self.noise_sigma = np.array([params['sensor.position_noise']] * 3
                                    + [params['sensor.angle_noise']] * 3
                                    + [params['sensor.velocity_noise']] * 3
                                    + [params['sensor.angular_velocity_noise']] * 3)

        self.x = np.zeros(6)
        self.x[2] = params['initial_heave']
        self.v = np.zeros(6)
        self.filter = TrackingFilter(params['sensor.moving_average_window'],
                                     params['sensor.lowpass_cutoff'], self.dt,
                                     np.concatenate([self.x, self.v]))
        self.last_step: int | None = None
        self._block_index = -1                  # which block of wave excitation is cached
        self._wave_force = self._wave_elevation = None

    @classmethod
    def from_config(cls, config) -> 'WecBody':
        params = config.node('wec_body')
        table = ExcitationTable.from_csv(config.resolve_path(params['excitation_file']))
        return cls(params, config.schedule(), table)

    def static_line_wrench(self) -> np.ndarray:
        """The line wrench about G that holds the body at rest in calm water [N, N m]."""
        return np.array([0.0, 0.0, -self.net_buoyancy, 0.0, 0.0, 0.0])

    def _wave(self, half_step: int) -> int:
        """Make sure the cached block of wave excitation and elevation covers half steps
        half_step .. half_step + 2 (lab time h·Δt_con/2, from integer nanoseconds); returns
        the row of half_step in it.  Blocks hold EXCITATION_BLOCK + 3 half steps, so one
        step never straddles two."""
        block = half_step // EXCITATION_BLOCK
        if block != self._block_index:
            e = self.excitation
            first = block * EXCITATION_BLOCK
            self._wave_force, self._wave_elevation = _wave_block(
                (first * self.schedule.dt_con_ns) / (2 * NS_PER_S),
                self.schedule.dt_con_ns / (2 * NS_PER_S), EXCITATION_BLOCK + 3, e.sea.omega,
                e.sea.phase, e.sea.amplitude, e.re, e.im, e.ramp_time)
            self._block_index = block
        return half_step - block * EXCITATION_BLOCK

    def advance(self, line_wrench_g: np.ndarray, step: int) -> None:
        """Integrate one Δt_con from step k−1 to step k with the line wrench about G held."""
        row = self._wave(2 * (step - 1))
        f = self._wave_force
        self.x, self.v = _rk4(self.dt, self.x, self.v, np.asarray(line_wrench_g, dtype=float),
                              self.centre_of_gravity, f[row], f[row + 1], f[row + 2],
                              self.inverse_mass, self.damping, self.stiffness,
                              self.net_buoyancy, self.drag)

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
        measured, fp, fv, mfp, mfv = _observe(
            self.x, self.v, self.noise_rng.standard_normal(12), self.noise_sigma, tracker.ring,
            tracker.count, tracker.y, tracker.alpha, self.fairlead)
        tracker.count += 1
        row = self._wave(2 * step)
        return BodyOutput(step, self.x.copy(), self.v.copy(), measured[:6], measured[6:],
                          fp, fv, mfp, mfv, float(self._wave_elevation[row]))
