"""Actuator proxy: force controller, winch motor, Dyneema line and load cell.

Each control step the controller runs `controller_substeps` times (0.4 ms at the paper's
settings).  In each substep:

    e      = f_cmd − f_meas                                  (load-cell feedback)
    θ̇_ref  = (ḟ_cmd / k_cable − ż_meas) / r                  (reel at the fairlead's rate)

ż_meas comes from the motion tracker's fairlead velocity, which lags the body by the
tracker's filter (about 10 ms by default).  With `controller.velocity_lead` = τ > 0 it is
extrapolated that far ahead, v + τ·a, with the acceleration a from the tracked velocity's
change over the last VELOCITY_LEAD_BASE steps (compensation of the measurement delay; see
docs/fidelity_study.md for what it does).
    τ_in   = r·f_cmd + r·k_motor·θ                           (static feed-forward, Eq. 3)
             + b·θ̇_ref + τ_c·tanh(θ̇_ref / ω_f)              (friction compensation)
             + r·(K_p·e + K_i·∫e dt)                          (force feedback)

With `controller.model_feedforward` the feed-forward inverts the whole model instead: it adds
the inertia I·θ̈_ref (θ̈_ref = −z̈_meas / r, the tracked acceleration), takes the friction at
θ̇_ref from every friction mechanism of the model (extra Coulomb level, Stribeck, quadratic,
extra viscous), takes the model's load-cell offset off the feedback, and leads the command
and the tracked velocity over the model's time delay.  On the nominal plant it changes
little (Eq. 3's inertia term is small, the tracked acceleration a noisy difference:
docs/fidelity_study.md); it pays when the model knows friction the nominal lacks.
The model is the actuator's own (`motor.*`, `mechanisms.*`) unless
`controller.feedforward_model: given`; then it is `feedforward.motor.*` (each defaulting to
`motor.*`) with `feedforward.mechanisms.*`, as `rths diagnose` writes them in
`feedforward.yaml`: the controller knows the model a diagnosis identified, the plant stays
what the rig really is.

and the motor/cable plant of Eq. 3 (rths_nodes.motor_model) advances with τ_in held, the far
end of the line at z = the change of the fairlead-to-floor-pulley distance.  The line force
f = k_cable·(z + r·θ) acts on the body at the fairlead along the line towards the pulley; its
mean over the step, as a wrench about the centre of gravity, is what the body holds over
the next step.  A model identified by `rths diagnose` may add mechanisms to the plant
(`actuator.mechanisms.*`: friction terms, cable damping, slack, a load-cell offset, ...);
they are simulated by rths_nodes.actuator_mechanisms, which is Eq. 3 exactly when none is
given.  The controller's feed-forward keeps using the nominal Eq. 3 parameters.

Interlock: a force command above the load cell's rating, a torque command above the motor's
limit, or a tracking error beyond its bound for `tracking_error_steps` steps trips a safe stop:
the applied torque is clamped to the limit, the step's output carries the reason, and the
run ends.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .actuator_mechanisms import (augmented_substep, friction_level, line_force,
                                  mechanism_vector, plant_tables, saturate)
from .motor_model import MotorCableParams
from .noise import NormalRows
from .rigid_body import rotate
from .timing import Schedule

FRICTION_COMPENSATION_SPEED = 0.05   # ω_f, smoothing of the compensation's sign [rad/s]
MAX_RECORDED_SUBSTEPS = 16           # substep torques ActuatorState holds (tau_substeps)
NO_ACCELERATION = np.zeros(3)        # what the feed-forward gets without lead or model [m/s²]
VELOCITY_LEAD_BASE = 5               # steps over which the lead's acceleration is taken [-]


class ActuatorOutput(NamedTuple):
    step: int
    f_command: float        # [N]
    tau_in: float           # last substep's torque command [N m]
    theta: float            # [rad]
    theta_dot: float        # [rad/s]
    f_out: float            # load-cell reading at the end of the step [N]
    z: float                # line length change at the fairlead at the end of the step [m]
    tracking_error: float   # f_command − f_out [N]
    wrench: np.ndarray      # (6,) line wrench on the body about G, held over the next step
    safe_stop: str          # '' or the interlock's reason
    # What a model needs to replay the step exactly (rths sysid, rths diagnose): the torque
    # commanded in each controller substep of the step, in order [N m] (the substep's plant
    # advance holds it), and the rate of the line length change over the step [m/s] (z moves
    # linearly within the step: substep i holds z − z_rate·(Δt_con − i·Δt_sub)).
    tau_substeps: np.ndarray | None = None
    z_rate: float = 0.0


@njit(cache=True)
def tracked_acceleration(ring, step, v, dt_con):
    """The tracked fairlead velocity v [m/s] of step k against the ring's entry of step
    k − VELOCITY_LEAD_BASE, as an acceleration [m/s²]; v replaces that entry.  Shared by
    Actuator.step and the engine's compiled loop."""
    slot = step % VELOCITY_LEAD_BASE                 # the ring's oldest entry: k − BASE
    acceleration = (v - ring[slot]) / (VELOCITY_LEAD_BASE * dt_con)
    ring[slot] = v
    return acceleration


@njit(cache=True)
def _inner_loop(state, history, f_command, feedforward, z0, z_rate, noise, p, m, tables,
                kp, ki, dt_sub, lag, torque_limit, taus, stiffness_ff, offset_known):
    """The controller's substeps within one control step, each followed by one exact
    substep of the plant (Eq. 3 plus any identified mechanisms).

    state = [θ, θ̇, ∫e, e_v, history head] is updated in place; history holds past torque
    commands for a time delay of `lag` substeps.  Returns the last torque commanded, the
    mean true line force over the step [N] and the largest |torque| the controller asked
    for [N m]; the torque applied never exceeds torque_limit.  stiffness_ff = r·k_motor of
    the controller's model [N m/rad]; offset_known = the load-cell offset it takes off [N]."""
    table, relax = tables
    r = p[5]
    theta, theta_dot, integral, e_v = state[0], state[1], state[2], state[3]
    head = int(state[4])
    size = history.shape[0]
    force_sum, tau, requested = 0.0, 0.0, 0.0
    z_dot = z_rate
    n = noise.shape[0]
    for i in range(n):
        z = z0 + z_rate * i * dt_sub
        f_meas = line_force(theta, theta_dot, e_v, z, z_dot, p, m) + m[12] + noise[i]
        error = f_command - (f_meas - offset_known)
        integral += error * dt_sub
        tau = feedforward + stiffness_ff * theta + r * (kp * error + ki * integral)
        if not np.isfinite(tau):
            tau, requested = 0.0, np.inf
        requested = max(requested, abs(tau))
        tau = max(-torque_limit, min(torque_limit, tau))
        taus[i] = tau
        head = (head + 1) % size
        history[head] = tau
        whole = int(lag)
        frac = lag - whole
        late = history[(head - whole) % size]
        later = history[(head - whole - 1) % size]
        motor_tau = saturate((1.0 - frac) * late + frac * later, m)
        theta, theta_dot, e_v = augmented_substep(theta, theta_dot, e_v, motor_tau, z, z_dot,
                                                  p, m, table, relax)
        force_sum += line_force(theta, theta_dot, e_v, z + z_rate * dt_sub, z_dot, p, m)
    state[0], state[1], state[2], state[3], state[4] = theta, theta_dot, integral, e_v, head
    return tau, force_sum / n, requested


@njit(cache=True)
def _control_step(state, history, f_command, f_rate, disp, vel, mvel, macc, angles, noise, p,
                  m, tables, pc, mc, gains, pulley, fairlead, rest_length, arm_g, dt_con,
                  dt_sub, lag, torque_limit, velocity_feedforward, friction_compensation,
                  model_feedforward, taus):
    """One control step from the line geometry to the wrench (see the module docstring).
    p, m: the plant; pc, mc: the controller's model of it; mvel, macc: the tracked fairlead
    velocity [m/s] and acceleration [m/s²]; gains = (K_p, K_i); taus receives the substeps'
    torques.  Returns (τ_in, f_out, z_end, requested |τ|, wrench (6,), ż [m/s])."""
    r, k_cable, inertia = pc[5], pc[3], pc[0]
    to_pulley = pulley - (fairlead + disp)
    length = np.sqrt(to_pulley[0] ** 2 + to_pulley[1] ** 2 + to_pulley[2] ** 2)
    direction = to_pulley / length
    z0 = length - rest_length
    z_rate = -(direction[0] * vel[0] + direction[1] * vel[1] + direction[2] * vel[2])
    z_rate_measured = -(direction[0] * mvel[0] + direction[1] * mvel[1]
                        + direction[2] * mvel[2])
    z_acc_measured = -(direction[0] * macc[0] + direction[1] * macc[1]
                       + direction[2] * macc[2])
    lead = mc[10] if model_feedforward else 0.0        # the model's time delay [s]
    f_led = f_command + lead * f_rate
    z_rate_led = z_rate_measured + lead * z_acc_measured
    theta_dot_ref = (f_rate / k_cable - z_rate_led) / r if velocity_feedforward else 0.0
    feedforward = r * f_led
    if friction_compensation:
        b, level = pc[1], pc[2]
        if model_feedforward:
            b, level = pc[1] + mc[3], friction_level(theta_dot_ref, pc, mc)
        feedforward += b * theta_dot_ref + level * np.tanh(
            theta_dot_ref / FRICTION_COMPENSATION_SPEED)
    if model_feedforward and velocity_feedforward:
        feedforward -= inertia * z_acc_measured / r
    offset_known = mc[12] if model_feedforward else 0.0
    tau, mean_force, requested = _inner_loop(state, history, f_command, feedforward, z0,
                                             z_rate, noise, p, m, tables, gains[0], gains[1],
                                             dt_sub, lag, torque_limit, taus, r * pc[4],
                                             offset_known)
    z_end = z0 + z_rate * dt_con
    f_out = line_force(state[0], state[1], state[3], z_end, z_rate, p, m) + m[12] + noise[-1]
    force = max(mean_force, 0.0) * direction            # a line only pulls
    arm = rotate(angles[0], angles[1], angles[2], arm_g)
    wrench = np.array([force[0], force[1], force[2],
                       arm[1] * force[2] - arm[2] * force[1],
                       arm[2] * force[0] - arm[0] * force[2],
                       arm[0] * force[1] - arm[1] * force[0]])
    return tau, f_out, z_end, requested, wrench, z_rate


def mechanisms_from(params: dict) -> dict[str, dict[str, float]]:
    """`mechanisms.<name>.<parameter>` keys -> {name: {parameter: value}}."""
    found: dict[str, dict[str, float]] = {}
    for key, value in params.items():
        if key.startswith('mechanisms.'):
            _, name, parameter = key.split('.', 2)
            found.setdefault(name, {})[parameter] = value
    return found


def motor_params_from(params: dict, prefix: str = 'motor.') -> MotorCableParams:
    """Eq. 3's parameters from `<prefix>inertia` ... keys; a `feedforward.motor.` key that is
    not given falls back to the plant's `motor.` key."""
    def value(name):
        return params.get(prefix + name, params['motor.' + name])
    return MotorCableParams(value('inertia'), value('viscous_damping'),
                            value('coulomb_friction'), value('cable_stiffness'),
                            value('motor_stiffness'), value('pulley_radius'))


def controller_model_from(params: dict) -> tuple[MotorCableParams, dict]:
    """The model the controller's feed-forward inverts: the plant's own (`motor.*`,
    `mechanisms.*`), or with `controller.feedforward_model: given` the `feedforward.motor.*`
    and `feedforward.mechanisms.*` keys (see the module docstring)."""
    if params.get('controller.feedforward_model', 'plant') == 'plant':
        return motor_params_from(params), mechanisms_from(params)
    given = {k[len('feedforward.'):]: v for k, v in params.items()
             if k.startswith('feedforward.mechanisms.')}
    return motor_params_from(params, 'feedforward.motor.'), mechanisms_from(given)


def feedforward_document(model: dict) -> dict | None:
    """A parameter document that gives the controller `model` (an actuator parameter
    document, as `rths diagnose` writes model.yaml) as the model its feed-forward inverts,
    leaving the plant as it is; None when `model` has no actuator section."""
    params = ((model or {}).get('actuator') or {}).get('ros__parameters')
    if not params:
        return None
    given = {k: params[k] for k in ('motor', 'mechanisms') if params.get(k)}
    return {'actuator': {'ros__parameters': {
        'controller': {'model_feedforward': True, 'feedforward_model': 'given'},
        'feedforward': given}}}


class Actuator:
    """The numerical core of the `actuator` node (no ROS)."""

    def __init__(self, params: dict, schedule: Schedule):
        self.schedule = schedule
        self.motor = motor_params_from(params)
        self._p = self.motor.as_array()
        self.substeps = schedule.controller_substeps
        if self.substeps > MAX_RECORDED_SUBSTEPS:
            raise ValueError(f'controller_substeps = {self.substeps}: at most '
                             f'{MAX_RECORDED_SUBSTEPS}, the substep torques a recording holds')
        self.dt_sub = schedule.dt_con / self.substeps
        self.mechanisms = mechanisms_from(params)
        self._m = mechanism_vector(self.mechanisms)
        self._tables = plant_tables(self._p, self._m, self.dt_sub)
        self._lag = self._m[10] / self.dt_sub           # time delay [substeps]
        self._history = np.zeros(int(self._lag) + 3)     # torque commands, for the delay
        self._state = np.zeros(5)                        # θ, θ̇, ∫e, e_v, history head
        self.kp = params['controller.feedback_gain']
        self.ki = params['controller.integral_gain']
        self._gains = np.array([self.kp, self.ki])
        self.friction_compensation = params['controller.friction_compensation']
        self.velocity_feedforward = params['controller.velocity_feedforward']
        self.velocity_lead = params['controller.velocity_lead']
        self.model_feedforward = params.get('controller.model_feedforward', False)
        model_motor, model_mechanisms = controller_model_from(params)
        self._pc = model_motor.as_array()
        self._mc = mechanism_vector(model_mechanisms)
        self._tracked = None       # ring of the last VELOCITY_LEAD_BASE tracked velocities
        self.load_cell_rating = params['limits.load_cell_rating']
        self.torque_limit = params['limits.torque_limit']
        self.tracking_limit = params['limits.tracking_error']
        self.tracking_steps = params['limits.tracking_error_steps']
        self.noise = params['load_cell_noise']
        self.pulley = np.array(params['pulley_position'])
        self.fairlead = np.array(params['fairlead'])
        self.fairlead_from_g = self.fairlead - np.array([0.0, 0.0, params['centre_of_gravity_z']])
        self.rest_length = float(np.linalg.norm(self.pulley - self.fairlead))
        self.load_cell = NormalRows(np.random.Generator(np.random.PCG64(
            np.random.SeedSequence([params['seed'], 2]))), self.substeps, scale=self.noise)
        self.previous_command: float | None = None     # None until the first step
        self.over_limit_steps = 0
        self.last_step: int | None = None

    @classmethod
    def from_config(cls, config) -> 'Actuator':
        return cls(config.node('actuator'), config.schedule())

    def line_geometry(self, fairlead_displacement: np.ndarray):
        """Line length change z [m] and unit direction fairlead -> pulley."""
        to_pulley = self.pulley - (self.fairlead + fairlead_displacement)
        length = math.sqrt(to_pulley[0] ** 2 + to_pulley[1] ** 2 + to_pulley[2] ** 2)
        return length - self.rest_length, to_pulley / length

    def interlock_reason(self, f_command: float, requested: float) -> str:
        """Why the interlock trips on a step that commanded f_command [N] and asked for
        |τ| = requested [N m], the tracking error's count already updated; '' if it does
        not."""
        return self._interlock(f_command, requested,
                               self.over_limit_steps >= self.tracking_steps)

    def _interlock(self, f_cmd: float, tau: float, error_tripped: bool) -> str:
        if not math.isfinite(f_cmd):
            return f'force command {f_cmd} is not finite'
        if f_cmd > self.load_cell_rating:
            return (f'force command {f_cmd:.1f} N exceeds the load cell rating '
                    f'{self.load_cell_rating:.1f} N')
        if abs(tau) > self.torque_limit:
            return (f'torque command {abs(tau):.2f} N m exceeds the motor limit '
                    f'{self.torque_limit:.2f} N m')
        if error_tripped:
            return (f'force tracking error beyond {self.tracking_limit:.1f} N for '
                    f'{self.tracking_steps} control steps')
        return ''

    def _tracked_acceleration(self, v: np.ndarray) -> np.ndarray:
        """The tracked fairlead velocity's change over the last VELOCITY_LEAD_BASE steps, as
        an acceleration [m/s²] (zero until that many steps have been seen)."""
        if self._tracked is None:
            self._tracked = np.tile(v, (VELOCITY_LEAD_BASE, 1))
        return tracked_acceleration(self._tracked, self.last_step, v, self.schedule.dt_con)

    def loop_arrays(self) -> tuple:
        """The arrays and constants rths_nodes.engine_loop's C(k) works on (the state, the
        torque history and the tracked-velocity ring are advanced in place), after the first
        step (which sets the start)."""
        if self.previous_command is None:
            raise ValueError('actuator: the compiled loop starts after step 0')
        track = bool(self.velocity_lead > 0 or self.model_feedforward)
        if self._tracked is None:
            self._tracked = np.zeros((VELOCITY_LEAD_BASE, 3))
        return (self._state, self._history, self._p, self._m, self._tables, self._pc, self._mc,
                self._gains, self.pulley, self.fairlead, self.rest_length, self.fairlead_from_g,
                self.schedule.dt_con, self.dt_sub, self._lag, self.torque_limit,
                bool(self.velocity_feedforward), bool(self.friction_compensation),
                bool(self.model_feedforward), float(self.velocity_lead), self._tracked, track)

    def loop_limits(self) -> tuple:
        """(load-cell rating [N], tracking-error bound [N], steps it may last [-])."""
        return (float(self.load_cell_rating), float(self.tracking_limit),
                int(self.tracking_steps))

    def loop_carried(self) -> np.ndarray:
        """[previous command [N], steps over the tracking bound], for engine_loop."""
        return np.array([self.previous_command, float(self.over_limit_steps)])

    def after_loop(self, last_step: int, carried: np.ndarray) -> None:
        """Take back what engine_loop carried after commanding up to last_step."""
        self.previous_command = float(carried[0])
        self.over_limit_steps = int(carried[1])
        self.last_step = last_step

    def output(self, step: int, f_command: float, row: np.ndarray, taus: np.ndarray,
               reason: str) -> ActuatorOutput:
        """The ActuatorOutput of a step engine_loop ran, from its actuator_out row."""
        return ActuatorOutput(step, f_command, row[0], row[1], row[2], row[3], row[4], row[5],
                              row[6:12], reason, taus, row[12])

    def step(self, step: int, f_command: float, fairlead_displacement: np.ndarray,
             fairlead_velocity: np.ndarray, measured_fairlead_velocity: np.ndarray,
             body_angles: np.ndarray) -> ActuatorOutput:
        """One control step: f_command [N] for step k, the true fairlead displacement [m]
        and velocity [m/s] (the line's physical end), the tracked fairlead velocity used
        for feed-forward, and the body's roll/pitch/yaw [rad] for the wrench's lever arm."""
        expected = 0 if self.last_step is None else self.last_step + 1
        if step != expected:
            raise ValueError(f'actuator: asked for step {step}, expected {expected}')
        self.last_step = step
        m = self.motor
        disp = np.asarray(fairlead_displacement, dtype=float)
        tracked = np.asarray(measured_fairlead_velocity, dtype=float)
        acceleration = NO_ACCELERATION
        if self.velocity_lead > 0 or self.model_feedforward:
            acceleration = self._tracked_acceleration(tracked)
            tracked = tracked + self.velocity_lead * acceleration
        if self.previous_command is None:     # start at rest, carrying the first command
            z0, _ = self.line_geometry(disp)
            self._state[0] = m.equilibrium_angle(f_command, z0)
            self._history[:] = m.static_torque(f_command, z0)
            self.previous_command = f_command
        f_rate = (f_command - self.previous_command) / self.schedule.dt_con
        self.previous_command = f_command
        noise = self.load_cell.next()
        taus = np.empty(self.substeps)
        tau, f_out, z_end, requested, wrench, z_rate = _control_step(
            self._state, self._history, f_command, f_rate, disp,
            np.asarray(fairlead_velocity, dtype=float), tracked, acceleration,
            np.asarray(body_angles, dtype=float), noise, self._p, self._m, self._tables,
            self._pc, self._mc, self._gains, self.pulley, self.fairlead, self.rest_length,
            self.fairlead_from_g, self.schedule.dt_con, self.dt_sub, self._lag,
            self.torque_limit, self.velocity_feedforward, self.friction_compensation,
            self.model_feedforward, taus)
        theta, theta_dot = self._state[0], self._state[1]
        error = f_command - f_out
        self.over_limit_steps = self.over_limit_steps + 1 if abs(error) > self.tracking_limit \
            else 0
        reason = self.interlock_reason(f_command, requested)
        return ActuatorOutput(step, f_command, tau, theta, theta_dot, f_out, z_end, error,
                              wrench, reason, taus, z_rate)
