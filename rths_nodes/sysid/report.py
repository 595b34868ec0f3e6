"""Outputs of the identification: actuator configuration, JSON report, parameter table, plots.

The configuration is a ROS 2 parameter file exactly like config/actuator.yaml (same keys under
`actuator: ros__parameters: motor:`, nothing else), so the actuator node loads it unchanged;
uncertainty and diagnostics go in the JSON report.  Plots use matplotlib's Agg backend.
"""
from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import fields

import numpy as np

from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.greybox import LABELS, SYMBOLS, UNITS

logger = logging.getLogger(__name__)

_COMMENTS = {
    'inertia': 'I, motor + drum [kg m^2]',
    'viscous_damping': 'b [N m s/rad]',
    'coulomb_friction': 'tau_c [N m]',
    'cable_stiffness': 'k_cable, effective dynamic stiffness of the line [N/m]',
    'motor_stiffness': 'k_motor [N/rad]',
    'pulley_radius': 'r [m]',
}


def load_actuator_yaml(path: str) -> MotorCableParams:
    """MotorCableParams from an actuator parameter file (`actuator.ros__parameters.motor`)."""
    import yaml
    with open(path, encoding='utf-8') as fh:
        doc = yaml.safe_load(fh)
    try:
        motor = doc['actuator']['ros__parameters']['motor']
    except (KeyError, TypeError):
        raise ValueError(f'{path}: no actuator.ros__parameters.motor section') from None
    names = {f.name for f in fields(MotorCableParams)}
    unknown = sorted(set(motor) - names)
    if unknown:
        raise ValueError(f'{path}: unknown key(s) in motor: {unknown}')
    missing = sorted(names - set(motor))
    if missing:
        raise ValueError(f'{path}: missing key(s) in motor: {missing}')
    try:
        return MotorCableParams(**{k: float(v) for k, v in motor.items()})
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{path}: {exc}') from exc


def load_actuator_mechanisms(path: str) -> dict[str, dict[str, float]]:
    """The `actuator.ros__parameters.mechanisms` section of an actuator parameter file
    ({name: {parameter: value}}, as `rths diagnose` writes it; {} when there is none),
    checked against the mechanism library."""
    import yaml

    from rths_nodes.actuator_mechanisms import mechanism_vector
    with open(path, encoding='utf-8') as fh:
        doc = yaml.safe_load(fh)
    found = ((doc.get('actuator') or {}).get('ros__parameters') or {}).get('mechanisms') or {}
    try:
        mechanism_vector(found)
    except (TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f'{path}: mechanisms: {exc}') from None
    return found


def write_actuator_yaml(params: MotorCableParams, path: str, status: dict,
                        source: str = '') -> None:
    """Write params as an actuator parameter file; status[name] is a short comment
    ('estimated ± se', 'fixed', 'held at prior: not identifiable')."""
    lines = ['# Motor/cable proxy parameters (Eq. 3) identified by `rths sysid fit`.']
    if source:
        lines.append(f'# Data: {source}')
    lines += ['# Uncertainties, correlations and identifiability: see the JSON report beside '
              'this file.', 'actuator:', '  ros__parameters:', '    motor:']
    for f in fields(MotorCableParams):
        value = getattr(params, f.name)
        text = f'      {f.name}: {value!r}'
        lines.append(f'{text:<40} # {_COMMENTS[f.name]}; {status.get(f.name, "fixed")}')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('\n'.join(lines) + '\n')


def parameter_table(result) -> list[dict]:
    """Rows of Table 1's layout (Parameter, Value, Units) with SE and status added."""
    rows = []
    ident = result.identifiability.get('parameters', {})
    for f in fields(MotorCableParams):
        n = f.name
        rows.append({'parameter': LABELS[n], 'symbol': SYMBOLS[n], 'key': n,
                     'value': getattr(result.params, n), 'units': UNITS[n],
                     'se': result.se_corrected.get(n), 'prior': getattr(result.prior, n),
                     'status': ident.get(n, {}).get('status', 'fixed')})
    return rows


def format_table(rows: list[dict]) -> str:
    """Plain-text parameter table."""
    head = f'{"Parameter":<36}{"Value":>14}  {"± SE":>11}  {"Units":<10}  Status'
    out = [head, '-' * len(head)]
    for r in rows:
        se = '' if r['se'] is None else f'{r["se"]:.3g}'
        out.append(f'{r["parameter"]:<36}{r["value"]:>14.6g}  {se:>11}  {r["units"]:<10}  '
                   f'{r["status"]}')
    return '\n'.join(out)


def stiffness_comparison(k_dynamic: float, se_dynamic: float | None, ramp) -> dict:
    """Dynamic (grey-box) versus static (ramp) line stiffness with propagated uncertainty."""
    out = {'k_dynamic': k_dynamic, 'se_dynamic': se_dynamic}
    if ramp is None:
        out['note'] = 'no ramp recording given (--ramp): static stiffness unknown'
        return out
    se_d = se_dynamic if se_dynamic is not None else float('nan')
    ratio = k_dynamic / ramp.k
    out.update(k_static=ramp.k, se_static=ramp.se_k,
               ratio=ratio, se_ratio=ratio * math.hypot(se_d / k_dynamic, ramp.se_k / ramp.k),
               difference=k_dynamic - ramp.k, se_difference=math.hypot(se_d, ramp.se_k),
               ramp_file=ramp.path)
    return out


def to_jsonable(obj):
    """Numpy-aware conversion for json.dump (NaN/inf become strings)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else str(v)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(report: dict, path: str) -> None:
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(to_jsonable(report), fh, indent=2, ensure_ascii=False)
        fh.write('\n')


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_ramp(rec, fit, path: str, max_points: int = 4000) -> None:
    """Force–deformation curve with the linear fit after the toe (paper's Fig. 4)."""
    plt = _pyplot()
    x = fit.pulley_radius * rec.theta
    step = max(1, x.shape[0] // max_points)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(x[::step] * 1e3, rec.f_out[::step], 'k.', ms=2, label='load cell')
    xs = np.linspace(fit.toe_end_x, x.max(), 50)
    ax.plot(xs * 1e3, fit.k * (xs - fit.x0), 'r-', lw=1.6,
            label=f'f = {fit.k:.4g}·(x − {fit.x0 * 1e3:.3g} mm), RMSE {fit.rmse:.3g} N')
    ax.axvline(fit.toe_end_x * 1e3, color='0.5', ls=':', lw=1, label='end of toe region')
    ax.set_xlabel('cable deformation x = r·θ [mm]')
    ax.set_ylabel('load-cell force f_out [N]')
    ax.set_title(os.path.basename(rec.path))
    ax.legend(loc='upper left', fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_trajectory(rec, f_pred: np.ndarray, pulley_radius: float, path: str,
                    window: tuple[float, float] | None = None) -> None:
    """Command force f_in = τ_in/r, prediction and measurement over time (paper's Fig. 5)."""
    plt = _pyplot()
    t = rec.t - rec.t[0]
    keep = np.ones_like(t, dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(8, 5.2), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 1]})
    ax.plot(t[keep], rec.tau_in[keep] / pulley_radius, 'k-', lw=1.0, label='command f_in = τ_in/r')
    ax.plot(t[keep], rec.f_out[keep], 'r-', lw=0.6, alpha=0.8, label='load cell f_out')
    ax.plot(t[keep], f_pred[keep], 'b--', lw=1.2, label='model f_pred')
    ax.set_ylabel('force [N]')
    ax.set_title(os.path.basename(rec.path))
    ax.legend(fontsize=8, loc='upper right')
    ax.grid(alpha=0.3)
    ax_e.plot(t[keep], f_pred[keep] - rec.f_out[keep], 'g-', lw=0.5)
    ax_e.set_ylabel('f_pred − f_out [N]')
    ax_e.set_xlabel('time [s]')
    ax_e.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
