"""What the bench data can and cannot tell: identifiability of the Eq. 3 parameters.

Three views, all reported:
  - statistical: relative standard errors and pairwise correlations of the estimates, and the
    singular values of the column-scaled Jacobian (a near-zero one is a parameter combination
    the data do not constrain);
  - sensitivity: the RMS change of the predicted load-cell force for a 10 % change of each
    parameter, beside the load-cell noise;
  - physics: the size of each parameter's torque in these recordings (r·k_motor·θ beside
    r²·k_cable·θ, b·θ̇ beside τ_c, I·θ̈ ...), and for each parameter that is not identifiable,
    the experiment that would identify it.
"""
from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from rths_nodes.sysid.greybox import simulate_recording

logger = logging.getLogger(__name__)

RSE_LIMIT = 0.10        # relative standard error above which an estimate is "not identified"
CORRELATION_LIMIT = 0.95


def experiment_for(name: str, mags: dict) -> str:
    """The test that would identify parameter `name` (mags: torque magnitudes in the data)."""
    fn = mags['resonance_hz']
    return {
        'motor_stiffness': (
            'Run a slow torque ramp/hold with the line detached or slack (k_cable out of the '
            'loop) and the encoder recorded: the motor spring is then the only spring, '
            'τ_in − τ_c = r·k_motor·θ.  Here r·k_motor·θ is only '
            f'{mags["motor_spring_torque"]:.2g} N m beside r²·k_cable·θ = '
            f'{mags["cable_spring_torque"]:.3g} N m (ratio {mags["motor_to_cable"]:.1e}).  A test '
            'with the carriage driven (z(t) recorded) separates θ from z as well, but only helps '
            'if θ then moves far enough for r·k_motor·θ to exceed the friction.'),
        'inertia': (
            f'Excite near the motor/line resonance (≈ {fn:.3g} Hz here): a small-amplitude chirp '
            'or multisine to about twice that frequency.  In the 0.2–1.25 Hz band I·θ̈ is only '
            f'{mags["inertia_torque"]:.2g} N m; otherwise keep the datasheet/CAD value.'),
        'viscous_damping': (
            'Larger motor speeds: a multisine of larger torque amplitude or higher frequency '
            f'(here b·θ̇ is {mags["viscous_torque"]:.2g} N m rms beside τ_c = '
            f'{mags["coulomb_friction"]:.3g} N m).'),
        'coulomb_friction': (
            'Slow torque reversals (triangle wave) that stop and restart the motor: the '
            'breakaway torque is τ_c.'),
        'cable_stiffness': (
            'Record the motor encoder θ: f_out = k_cable·(z + r·θ) gives k_cable directly.  From '
            'f_out alone it enters only through I/k_cable and b/k_cable (the static gain is 1/r '
            'whatever k_cable is).'),
        'pulley_radius': 'Measure the drum diameter (with the line wound on it).',
    }[name]


def magnitudes(params, recordings, substeps: int = 2) -> dict:
    """Size of each torque of Eq. 3 in these recordings, simulated with params."""
    p = params
    theta_all, w_all, acc_all = [], [], []
    for rec in recordings:
        theta, w, _ = simulate_recording(p, rec, substeps)
        theta_all.append(theta)
        w_all.append(w)
        acc_all.append(np.gradient(w, rec.dt))
    theta = np.concatenate(theta_all)
    w = np.concatenate(w_all)
    acc = np.concatenate(acc_all)
    r = p.pulley_radius
    cable = r * r * p.cable_stiffness * float(np.mean(np.abs(theta)))
    motor = r * p.motor_stiffness * float(np.mean(np.abs(theta)))
    return {
        'cable_spring_torque': cable,
        'motor_spring_torque': motor,
        'motor_to_cable': motor / cable if cable > 0 else float('inf'),
        'viscous_torque': p.viscous_damping * float(np.sqrt(np.mean(w ** 2))),
        'inertia_torque': p.inertia * float(np.sqrt(np.mean(acc ** 2))),
        'coulomb_friction': p.coulomb_friction,
        'rms_speed': float(np.sqrt(np.mean(w ** 2))),
        'resonance_hz': float(np.sqrt(p.rotational_stiffness / p.inertia) / (2.0 * np.pi)),
        'stick_fraction': float(np.mean(w == 0.0)),
    }


def sensitivity(params, recordings, names, substeps: int = 2, relative: float = 0.1) -> dict:
    """RMS change of f_pred [N] when each parameter in names grows by `relative`."""
    def forces(p):
        return np.concatenate([simulate_recording(p, rec, substeps)[2] for rec in recordings])
    base = forces(params)
    result = {}
    for n in names:
        changed = replace(params, **{n: getattr(params, n) * (1.0 + relative)})
        result[n] = float(np.sqrt(np.mean((forces(changed) - base) ** 2)))
    return result


def assess(result, jac: np.ndarray, recordings, options) -> dict:
    """Identifiability report for a GreyBoxResult (see module docstring)."""
    from rths_nodes.sysid.greybox import PARAMETERS
    p = result.params
    mags = magnitudes(p, recordings, options.substeps)
    considered = tuple(dict.fromkeys(tuple(options.free) + ('inertia',)))
    sens = sensitivity(p, recordings, considered, options.substeps)
    scaled = jac / np.maximum(np.linalg.norm(jac, axis=0), 1e-300)
    sv = np.linalg.svd(scaled, compute_uv=False) if jac.size else np.array([])
    per = {}
    for n in PARAMETERS:
        entry = {'status': 'fixed', 'sensitivity_rms_force_per_10pct': sens.get(n)}
        if n in result.free:
            rse = result.se_corrected[n] / abs(getattr(p, n))
            entry.update(status='identified' if rse <= RSE_LIMIT else 'not identified',
                         relative_se=result.se[n] / abs(getattr(p, n)),
                         relative_se_corrected=rse)
        elif n in result.held:
            entry['status'] = 'not identifiable (held at prior)'
        if entry['status'] != 'identified' and n in considered:
            entry['experiment'] = experiment_for(n, mags)
        if entry['status'] == 'fixed' and n not in considered:
            entry.pop('sensitivity_rms_force_per_10pct')
        per[n] = entry
    pairs = []
    names = list(result.free)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            c = float(result.correlation[i, j])
            if abs(c) > CORRELATION_LIMIT:
                pairs.append({'parameters': [names[i], names[j]], 'correlation': c})
    flagged = [n for n, e in per.items() if e['status'].startswith('not')]
    for n in flagged:
        logger.warning('not identifiable from these data: %s. %s', n, per[n].get('experiment'))
    return {
        'parameters': per,
        'flagged': flagged,
        'strong_correlations': pairs,
        'singular_values': [float(s) for s in sv],
        'condition_number': float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else float('inf'),
        'magnitudes': mags,
        'load_cell_noise_estimate': result.sigma_f,
        'rse_limit': RSE_LIMIT,
    }
