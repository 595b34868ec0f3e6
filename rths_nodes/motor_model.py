"""Motor and cable proxy: Eq. 3 of the paper.

    I θ̈ = τ_in − r·k_cable·(z + x) − r·k_motor·θ − (τ_c·sgn θ̇ + b·θ̇),   x = r·θ
    f_out = k_cable·(z + x)                                  (load-cell force)

θ [rad] is the motor angle (θ = 0 where the line is just taut, so pretension is θ > 0),
z [m] the displacement of the line's far end (the test-bed carriage on the bench, the fairlead
in the flume) that stretches the line, τ_in [N m] the command torque.

Integration.  The linear part (inertia, viscous damping, the two springs) is integrated
exactly over a substep with the input held constant (zero-order hold), so the step size never
limits stability.  Coulomb friction is set-valued, not smoothed: a motor at rest stays at rest
while the net static torque is within ±τ_c (stick); otherwise friction is τ_c opposing the
motion, and a substep whose speed would change sign ends at rest instead.  This is the
time-stepping treatment of dry friction used by multibody codes; it has no regularisation
speed to tune and no stiffness that would force tiny steps.

Everything here is compiled with numba so that the system-identification fit can simulate
whole recordings thousands of times.  The same compiled substep runs in the actuator node.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit


@dataclass(frozen=True)
class MotorCableParams:
    """Parameters of Eq. 3 (Table 1 of the paper by default)."""

    inertia: float = 0.0403            # I, motor + drum [kg m^2]
    viscous_damping: float = 20.033    # b [N m s/rad]
    coulomb_friction: float = 0.401    # τ_c [N m]
    cable_stiffness: float = 369282.43  # k_cable, effective (dynamic) [N/m]
    motor_stiffness: float = 0.974     # k_motor [N/rad] (as printed in Table 1)
    pulley_radius: float = 0.1143      # r [m]

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value):
                raise ValueError(f'motor parameter {f.name} = {value} is not finite')
        for name in ('inertia', 'cable_stiffness', 'pulley_radius'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'motor parameter {name} must be > 0, got {getattr(self, name)}')
        for name in ('viscous_damping', 'coulomb_friction', 'motor_stiffness'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'motor parameter {name} must be >= 0, got {getattr(self, name)}')

    @property
    def rotational_stiffness(self) -> float:
        """K_θ = r²·k_cable + r·k_motor, the torque per radian of both springs [N m/rad]."""
        r = self.pulley_radius
        return r * r * self.cable_stiffness + r * self.motor_stiffness

    def as_array(self) -> np.ndarray:
        """(I, b, τ_c, k_cable, k_motor, r) as float64, the order the kernels take."""
        return np.array([self.inertia, self.viscous_damping, self.coulomb_friction,
                         self.cable_stiffness, self.motor_stiffness, self.pulley_radius])

    def equilibrium_angle(self, f_out: float, z: float = 0.0) -> float:
        """Motor angle θ [rad] at which the line carries f_out [N] with the far end at z [m]."""
        return (f_out / self.cable_stiffness - z) / self.pulley_radius

    def static_torque(self, f_out: float, z: float = 0.0) -> float:
        """Torque τ_in [N m] that holds f_out [N] at rest (no friction)."""
        theta = self.equilibrium_angle(f_out, z)
        return self.pulley_radius * f_out + self.pulley_radius * self.motor_stiffness * theta


@njit(cache=True)
def zoh_matrices(p: np.ndarray, dt: float) -> np.ndarray:
    """Exact zero-order-hold discretisation of the linear part of Eq. 3.

    State s = (θ, θ̇), ṡ = A s + B u with A = [[0, 1], [−K/I, −b/I]], B = [0, 1/I] and
    u the net torque held over dt [s].  Returns a (2, 3) array [Φ | Γ].
    """
    inertia, b, _, k_cable, k_motor, r = p[0], p[1], p[2], p[3], p[4], p[5]
    k = r * r * k_cable + r * k_motor
    a = np.array([[0.0, 1.0], [-k / inertia, -b / inertia]])
    # Matrix exponential of [[A, B], [0, 0]]·dt by scaling and squaring of a Taylor series.
    m = np.zeros((3, 3))
    m[0:2, 0:2] = a * dt
    m[1, 2] = dt / inertia
    norm = np.abs(m).sum()
    squarings = 0
    while norm > 0.5:
        norm *= 0.5
        squarings += 1
    m = m / (2.0 ** squarings)
    e = np.eye(3)
    term = np.eye(3)
    for n in range(1, 18):
        term = term @ m / n
        e = e + term
    for _ in range(squarings):
        e = e @ e
    out = np.empty((2, 3))
    out[:, :] = e[0:2, :]
    return out


@njit(cache=True)
def substep(theta: float, theta_dot: float, tau_in: float, z: float,
            p: np.ndarray, phi_gamma: np.ndarray):
    """Advance Eq. 3 by one substep (the dt phi_gamma was made for) with τ_in, z held.

    Returns (θ, θ̇) at the end of the substep.
    """
    g = phi_gamma
    return substep_of(theta, theta_dot, tau_in, z, p[3], p[4], p[5], g[0, 0], g[0, 1], g[0, 2],
                      g[1, 0], g[1, 1], g[1, 2], p[2])


@njit(cache=True, inline='always', error_model='numpy')
def substep_of(theta, theta_dot, tau_in, z, k_cable, k_motor, r, g00, g01, g02, g10, g11, g12,
               tau_c):
    """`substep` on scalars: cable stiffness k_cable [N/m], motor stiffness k_motor [N],
    pulley radius r [m], the ZOH coefficients [Φ | Γ] = [[g00, g01, g02], [g10, g11, g12]]
    and the Coulomb friction level τ_c [N m].  Scalars, so that a kernel choosing between
    plant tables (taut or slack line) or friction levels per substep selects numbers, not
    arrays (numba reference-counts an array picked in a branch, which made each substep
    several times slower)."""
    drive = tau_in - r * k_cable * z   # every torque but the springs on θ, damping, friction
    k = r * r * k_cable + r * k_motor
    if theta_dot == 0.0:
        static = drive - k * theta
        if abs(static) <= tau_c:
            return theta, 0.0          # stick
        friction = tau_c if static > 0.0 else -tau_c
    else:
        friction = tau_c if theta_dot > 0.0 else -tau_c
    u = drive - friction
    theta_new = g00 * theta + g01 * theta_dot + g02 * u
    theta_dot_new = g10 * theta + g11 * theta_dot + g12 * u
    moving = theta_dot if theta_dot != 0.0 else friction
    if theta_dot_new * moving < 0.0:
        theta_dot_new = 0.0            # friction stops the motor inside this substep
    return theta_new, theta_dot_new


@njit(cache=True)
def simulate(tau_in: np.ndarray, z: np.ndarray, dt: float, substeps: int,
             p: np.ndarray, theta0: float, theta_dot0: float):
    """Simulate Eq. 3 over a sampled record.

    tau_in [N m] and z [m] are samples at spacing dt [s], each held over its interval and
    integrated in `substeps` equal substeps.  Returns (θ, θ̇, f_out) sampled at the same
    instants as the inputs: element n is the state at the start of interval n.
    """
    n = tau_in.shape[0]
    theta = np.empty(n)
    theta_dot = np.empty(n)
    f_out = np.empty(n)
    phi_gamma = zoh_matrices(p, dt / substeps)
    th, w = theta0, theta_dot0
    k_cable, r = p[3], p[5]
    for i in range(n):
        theta[i] = th
        theta_dot[i] = w
        f_out[i] = k_cable * (z[i] + r * th)
        for _ in range(substeps):
            th, w = substep(th, w, tau_in[i], z[i], p, phi_gamma)
    return theta, theta_dot, f_out


def simulate_force(params: MotorCableParams, tau_in: np.ndarray, dt: float,
                   z: np.ndarray | None = None, substeps: int = 5,
                   f_initial: float | None = None):
    """Convenience wrapper: load-cell force [N] (and θ, θ̇) for a torque record.

    The motor starts at rest at the angle that carries f_initial [N] (default: the static
    force of the first torque sample).
    """
    tau_in = np.ascontiguousarray(tau_in, dtype=np.float64)
    z = np.zeros_like(tau_in) if z is None else np.ascontiguousarray(z, dtype=np.float64)
    if z.shape != tau_in.shape:
        raise ValueError(f'z has shape {z.shape}, tau_in {tau_in.shape}')
    if f_initial is None:
        f_initial = (tau_in[0]) / params.pulley_radius
    theta0 = params.equilibrium_angle(f_initial, float(z[0]))
    theta, theta_dot, f_out = simulate(tau_in, z, float(dt), int(substeps), params.as_array(),
                                       theta0, 0.0)
    return f_out, theta, theta_dot
