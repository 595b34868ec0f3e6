"""The engine's compiled loop: many control steps, host exchanges included, in one call.

`run_chunk` steps the engine from step `first` to `stop` − 1 with the very kernels the nodes
call one step at a time (body._rk4_state_space and body._observe, predictor.command_at,
actuator._control_step), in the graph's order and on the cores' own state arrays, and calls
MoorDyn's C step itself at each exchange (rths_nodes.moordyn_c) with the doubles the mooring
core would pass, so the numbers — and the recorded bytes — are the graph's.  Each step k:

    B(k)   the body advances from k − 1 with the wrench of k − 1, and is tracked;
    X(k)   on an exchange step: the tracked fairlead motion (led by `motion_lead`) at full
           scale to MoorDyn, its answer queued for the step it enters at (DESIGN §2);
    C(k)   the answers entering at k join the predictor's targets; the command; the
           actuator's control step; its wrench held for B(k + 1).

Step 0 (MoorDyn's initialisation, the actuator's start) is the cores' (Engine._step).  The
loop stops early on an interlock trip (after C(k)) or a mooring fault (in X(k)); what it did
up to there is in the output arrays.

The body with `radiation: convolution` is not compiled here (its history ring lives in
Python); the engine steps it one step at a time.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .actuator import _control_step, tracked_acceleration
from .body import EXCITATION_BLOCK, OBSERVED, _observe, _rk4_state_space
from .moordyn_c import monotonic_ns, moordyn_step
from .predictor import command_at, magnitude
from .rate_transition import led_motion

BODY_COLUMNS = OBSERVED + 1          # _observe's columns, then the wave elevation [m]
COMMAND_COLUMNS = 6                  # f (3) [N], f_tot [N], phase, latest target step
ACTUATOR_COLUMNS = 14                # τ_in, θ, θ̇, f_out, z, error, wrench (6), ż, |τ| asked
SAMPLE_COLUMNS = 6                   # the sample to the host: position, velocity (full)
# why a chunk ended before `stop`
COMPLETED, TRIPPED, MOORDYN_FAILED, NOT_FINITE, OVER_TENSION = 0, 1, 2, 3, 4


@njit(cache=True)
def _body_step(k, wrench, body, waves, noise, out):
    """B(k) into out (BODY_COLUMNS,)."""
    (dt, x, v, z, cg, inverse_mass, damping, stiffness, net_buoyancy, quadratic, a_r, index,
     gain, sigma, ring, count, y, alpha, fairlead) = body
    block0, forces, etas, flows = waves
    half = 2 * (k - 1)
    block = half // EXCITATION_BLOCK
    _rk4_state_space(dt, x, v, z, wrench, cg, forces[block - block0], flows[block - block0],
                     half - block * EXCITATION_BLOCK, inverse_mass, damping, stiffness,
                     net_buoyancy, quadratic, a_r, index, gain)
    _observe(x, v, noise, sigma, ring, count[0], y, alpha, fairlead, out[:OBSERVED])
    count[0] += 1
    half = 2 * k
    block = half // EXCITATION_BLOCK
    out[OBSERVED] = etas[block - block0, half - block * EXCITATION_BLOCK]


@njit(cache=True)
def _exchange(k, obs, host, queue, sample_out, answer_out):
    """X(k): RateTransition.fairlead_sample and Mooring.step, the answer queued.  Returns
    COMPLETED or the fault."""
    (step_address, system, origin, dt_int, exchange_every, latency, dt_con, lead,
     last_velocity, has_last, length_factor, velocity_factor, force_factor, fail_on_tension,
     clock_address, timespec, solve_ns, moordyn_t, moordyn_dt, force) = host
    position, velocity = obs[30:33].copy(), obs[33:36].copy()
    if lead > 0.0:
        previous = last_velocity.copy() if has_last[0] else velocity
        last_velocity[:] = velocity
        has_last[0] = True
        position, velocity = led_motion(position, velocity, previous, lead, exchange_every,
                                        dt_con)
    full_position = position * length_factor
    full_velocity = velocity * velocity_factor
    sample_out[:3] = full_position
    sample_out[3:] = full_velocity
    j = k // exchange_every
    x = origin + full_position
    moordyn_t[0] = j * dt_int
    moordyn_dt[0] = dt_int
    tic = monotonic_ns(clock_address, timespec)
    error = moordyn_step(step_address, system, x, full_velocity, force, moordyn_t, moordyn_dt)
    solve_ns[0] += monotonic_ns(clock_address, timespec) - tic
    if error != 0:
        return MOORDYN_FAILED
    answer_out[:] = force
    if not (np.isfinite(force[0]) and np.isfinite(force[1]) and np.isfinite(force[2])):
        return NOT_FINITE
    if magnitude(force) > fail_on_tension:
        return OVER_TENSION
    queue_push(queue, j * exchange_every + latency, force / force_factor)
    return COMPLETED


@njit(cache=True)
def queue_push(queue, step, target):
    """Queue a host answer (lab-scale target [N]) for the step it enters at."""
    steps, targets, state = queue
    slot = (state[0] + state[1]) % steps.shape[0]
    steps[slot] = step
    targets[slot] = target
    state[1] += 1


@njit(cache=True, nogil=True)        # the MCAP writer's thread runs meanwhile
def run_chunk(first, stop, wrench, body, waves, body_noise, host, queue, predictor, actuator,
              limits, carried, load_cell_noise, body_out, command_out, actuator_out,
              taus_out, sample_out, answer_out):
    """Steps first .. stop − 1 (first ≥ 1), row k − first of each output for step k (of
    sample_out and answer_out: the chunk's exchanges in order).  Returns (COMPLETED or why
    it stopped, the last step it worked on).

    wrench (6,): the line wrench about G of the step before `first`, updated in place.
    body: WecBody.loop_arrays(); waves: (index of the first block, the blocks' F, η, flow)
    covering the chunk; body_noise (n, 12), load_cell_noise (n, substeps): the sensors'
    draws for the chunk's steps in order.  host: the exchange's arrays and constants
    (Engine._host_arrays); queue: host answers waiting for their step (steps, lab-scale
    targets, [head, size]); predictor: (targets newest first (order + 1, 3), [latest]).
    actuator: Actuator.loop_arrays(); limits: Actuator.loop_limits(); carried: the
    actuator's previous command [N] and steps over the tracking bound, updated in place."""
    (state, history, p, m, tables, pc, mc, gains, pulley, fairlead, rest_length, arm_g,
     dt_con, dt_sub, lag, torque_limit, velocity_feedforward, friction_compensation,
     model_feedforward, velocity_lead, tracked, track) = actuator
    rating, tracking_limit, tracking_steps = limits
    stack, latest = predictor
    queue_steps, queue_targets, queue_state = queue
    exchange_every = host[4]
    exchanges = 0
    for k in range(first, stop):
        r = k - first
        obs = body_out[r]
        _body_step(k, wrench, body, waves, body_noise[r], obs)
        if k % exchange_every == 0:
            status = _exchange(k, obs, host, queue, sample_out[exchanges],
                               answer_out[exchanges])
            exchanges += 1
            if status != COMPLETED:
                return status, k
        while queue_state[1] > 0 and queue_steps[queue_state[0]] == k:
            for row in range(stack.shape[0] - 1, 0, -1):
                stack[row] = stack[row - 1]
            stack[0] = queue_targets[queue_state[0]]
            latest[0] += 1
            queue_state[0] = (queue_state[0] + 1) % queue_steps.shape[0]
            queue_state[1] -= 1
        force, phase = command_at(stack, latest[0], exchange_every, k)
        f_command = magnitude(force)
        c = command_out[r]
        c[:3] = force
        c[3], c[4], c[5] = f_command, phase, latest[0] * exchange_every

        disp, vel, angles = obs[24:27].copy(), obs[27:30].copy(), obs[3:6].copy()
        measured = obs[33:36].copy()
        acceleration = np.zeros(3)
        if track:                           # as Actuator.step
            acceleration = tracked_acceleration(tracked, k, measured, dt_con)
            measured = measured + velocity_lead * acceleration
        f_rate = (f_command - carried[0]) / dt_con
        carried[0] = f_command
        tau, f_out, z_end, requested, line_wrench, z_rate = _control_step(
            state, history, f_command, f_rate, disp, vel, measured, acceleration, angles,
            load_cell_noise[r], p, m, tables, pc, mc, gains, pulley, fairlead, rest_length,
            arm_g, dt_con, dt_sub, lag, torque_limit, velocity_feedforward,
            friction_compensation, model_feedforward, taus_out[r])
        wrench[:] = line_wrench
        error = f_command - f_out
        a = actuator_out[r]
        a[0], a[1], a[2], a[3], a[4], a[5] = tau, state[0], state[1], f_out, z_end, error
        a[6:12] = line_wrench
        a[12], a[13] = z_rate, requested
        carried[1] = carried[1] + 1 if abs(error) > tracking_limit else 0
        if not np.isfinite(f_command) or f_command > rating or requested > torque_limit \
                or carried[1] >= tracking_steps:
            return TRIPPED, k
    return COMPLETED, stop - 1
