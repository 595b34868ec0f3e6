"""Write the diagnosis: report.json, report.md with plots, and the improved model YAML."""
from __future__ import annotations

import json
import logging
import math
import os

import numpy as np
import yaml

from rths_nodes.actuator import feedforward_document

logger = logging.getLogger(__name__)


def _clean(x):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to strings."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else ('inf' if v > 0 else '-inf' if v < 0 else 'nan')
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    return x


def write_report(result: dict, out_dir: str, plots: bool = True) -> dict:
    """Write DIR/report.json, DIR/report.md (+ PNG plots) and DIR/model.yaml.

    Returns the paths written."""
    os.makedirs(out_dir, exist_ok=True)
    report = result['report']
    family = result['family']
    paths = {'json': os.path.join(out_dir, 'report.json'),
             'markdown': os.path.join(out_dir, 'report.md'),
             'model': os.path.join(out_dir, 'model.yaml')}
    with open(paths['model'], 'w') as fh:
        fh.write(f'# Improved {family.name} model written by `rths diagnose` '
                 f'(verdict: {report["verdict"]}).\n')
        yaml.safe_dump(_clean(report['final_model']['document']), fh, sort_keys=False)
    report = dict(report, model_yaml=paths['model'])
    feedforward = feedforward_document(_clean(report['final_model']['document']))
    if feedforward is not None:
        paths['feedforward'] = os.path.join(out_dir, 'feedforward.yaml')
        with open(paths['feedforward'], 'w') as fh:
            fh.write('# The improved model as the controller\'s feed-forward model, the plant '
                     'unchanged: layer it over the run\'s configuration (`rths diagnose`).\n')
            yaml.safe_dump(feedforward, fh, sort_keys=False)
        report['feedforward_yaml'] = paths['feedforward']
    figures = _plots(result, out_dir) if plots else {}
    report['plots'] = figures
    with open(paths['json'], 'w') as fh:
        json.dump(_clean(report), fh, indent=2)
    with open(paths['markdown'], 'w') as fh:
        fh.write(_markdown(report, figures))
    return paths


def _fmt(v) -> str:
    if isinstance(v, dict):
        return ', '.join(f'{k} {_fmt(x)}' for k, x in v.items())
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def _with_error(value: float, se: float | None) -> str:
    """`value ± se`, the standard error to two figures (the value alone without one)."""
    return f'{value:.4g}' if se is None else f'{value:.4g} ± {se:.2g}'


def _markdown(r: dict, figures: dict) -> str:
    unit = r['units'].get(r['primary_output'], '')
    lines = [f'# Model-mismatch diagnosis: {r["verdict"].replace("_", " ")}', '',
             f'Family `{r["family"]}`, nominal model `{r["model_source"]}`.', '',
             f'Estimation data: {", ".join(r["data"]["estimation"])}  ',
             f'Validation (held out): {", ".join(r["data"]["validation"])}', '',
             f'Noise floor of {r["primary_output"]}: {r["noise_floor_primary"]:.4g} {unit}.', '',
             *_floor_lines(r),
             '## Baseline', '',
             f'RMSE estimation {_fmt(r["baseline"]["rmse"])}; held-out '
             f'{_fmt(r["baseline"]["validation_rmse"])} (nominal as given: '
             f'{_fmt(r["baseline"]["validation_rmse_nominal_as_given"])}); residual / floor '
             f'{r["baseline"]["normalised_rms_estimation"]:.3g} (estimation), '
             f'{r["baseline"]["normalised_rms_validation"]:.3g} (held out).', '']
    lines += _parameter_lines(r)
    loc = r['location']
    lines += ['## Where the baseline misses', '',
              f'Significant time segments: {len(loc["time"])}; significant regimes: '
              f'{len(loc["regime"])}.', '']
    for g in loc['regime'][:8]:
        lines.append(f'- {g["output"]}, {g["regime"]}: mean {g["mean_over_floor"]:+.3g} σ '
                     f'(z = {g["z"]:.3g}, p = {g["p_bias"]:.2g}), mean square '
                     f'{g["mean_square_over_floor"]:.3g} σ² (p = {g["p_mean_square"]:.2g})')
    for f in loc['frequency']:
        cls = '; '.join(f'{k}: ' + ', '.join(f'{a} {_fmt(b)}' for a, b in v.items())
                        for k, v in f['classes'].items())
        lines.append(f'- spectrum of {f["output"]} ({f["method"]}): {cls}')
    lines.append('')
    for key in ('time', 'frequency', 'regime'):
        if key in figures:
            lines += [f'![{key}]({os.path.basename(figures[key])})', '']
    lines += ['## Findings', '']
    if not r['findings']:
        lines += ['Nothing significant is missing: no library mechanism improves the held-out '
                  'fit significantly.', '']
    for i, f in enumerate(r['findings'], 1):
        ev = f['evidence']
        lines += [f'### {i}. {f["mechanism"]} — {f["description"]}', '',
                  'Parameters in the final model: ' + ', '.join(
                      f'{k} = ' + _with_error(v.get('final_value', v['value']),
                                              v.get('standard_error')) + f' {v["unit"]}'
                      for k, v in f['parameters'].items()) + '  ',
                  f'Held-out RMSE {_fmt(f["validation_rmse_before"])} → '
                  f'{_fmt(f["validation_rmse_after"])}  ',
                  f'Evidence: ΔBIC = {ev["delta_bic"]:.1f} (threshold {ev["bic_threshold"]}), '
                  f'held-out sign-flip test p = {ev["held_out_p"]:.2g}.  ',
                  f'Why: {ev["why"]}', '']
        for g in f['located']['regimes'][:3]:
            lines.append(f'- acts in {g["where"]}: mean square {g["ms_before"]:.3g} → '
                         f'{g["ms_after"]:.3g} σ²')
        for c in f['confusable_with']:
            lines.append(f'- cannot be told from **{c["mechanism"]}** on these data '
                         f'(ΔBIC {c["delta_bic"]:.1f}, contribution correlation '
                         f'{c["contribution_correlation"]:.2f}); to separate them: '
                         f'{c["separating_experiment"]}')
        key = f'overlay_{f.get("step", i)}'
        if key in figures:
            lines += ['', f'![overlay {i}]({os.path.basename(figures[key])})']
        lines.append('')
    if r['rejected']:
        rj = r['rejected'][0]
        lines += [f'Next best candidate, rejected: {rj["mechanism"]} (ΔBIC '
                  f'{rj["delta_bic"]:.1f}, held-out p = {rj["held_out_p"]:.2g}).', '']
    for pr in r.get('pruned', []):
        lines += [f'Removed again after later terms were in: {pr["mechanism"]} ({pr["why"]}).',
                  '']
    if r['not_revealable']:
        lines += ['Not revealable by these recordings: ' + '; '.join(
            f'{k} ({v})' for k, v in r['not_revealable'].items()), '']
    lines += _verdict_lines(r)
    lines += ['## Final model', '', f'Held-out RMSE {_fmt(r["final"]["validation_rmse"])}; '
              f'written to `{os.path.basename(r["model_yaml"])}`.', '', final_line(r), '']
    return '\n'.join(lines)


COMPARISON_SHOWN = 0.1    # relative difference from which the final line gives both ratios


def final_line(r: dict) -> str:
    """The line every report ends with: final held-out residual ÷ noise floor, per output,
    and beside it the ratio to the comparison floor the verdict tests where the two differ by
    more than COMPARISON_SHOWN (a moving carriage's θ: 2.6× the encoder's floor, 1.05× that
    floor with the noise the measured carriage position carries in added to it)."""
    tested = r.get('floor_test', {}).get('outputs', {})
    parts = []
    for o, v in r['final']['residual_over_floor'].items():
        text = f'{o} {v:.3g}'
        c = tested.get(o, {}).get('level', {}).get('residual_over_floor')
        if c is not None and abs(c - v) > COMPARISON_SHOWN * max(abs(v), 1e-300):
            text += f' ({c:.3g} over the comparison floor the verdict tests)'
        parts.append(text)
    return 'Final held-out residual ÷ noise floor: ' + ', '.join(parts)


def _floor_lines(r: dict) -> list[str]:
    lines = []
    for key, v in r['noise_floor'].items():
        lines.append(f'- floor of {key}: ' + ', '.join(f'{m} {x:.4g}'
                                                      for m, x in v['estimates'].items()) +
                     f'; used: {v["method"]}')
    lines += [f'- **warning**: {w}' for w in r.get('warnings', [])]
    return lines + ['']


def _parameter_lines(r: dict) -> list[str]:
    lines = ['### Parameters before physics', '']
    for name, v in r['baseline'].get('identifiability', {}).items():
        if v.get('re_estimated_with'):
            lines.append(f'- {name}: re-estimated once {v["re_estimated_with"]} was in, which '
                         f'determines it (without it: {v["why"]})')
        else:
            lines.append(f'- {name}: '
                         f'{"re-estimated" if v["identifiable"] else "not re-estimated"}'
                         f' ({v["why"]})')
    for name, h in r['baseline'].get('held_at_model_value', {}).items():
        again = (f'; re-estimated again once {h["released_with"]} was in'
                 if h['released_with'] else '')
        lines.append(f'- **held at the model value**: {name} {h["model_value"]:.4g} (the fit '
                     f'pushed it to {h["pushed_to"]:.4g}: {h["why"]}{again})')
    for c in r.get('parameter_changes', []):
        lines.append(f'- **parameter_change**: {c["text"]} {c["unit"]}')
        for alt in c.get('may_stand_in_for', []):
            lines.append(f'  - may stand in for {alt["mechanism"]} (ΔBIC {alt["delta_bic"]:.1f} '
                         f'on the estimation data, held-out p = {alt["held_out_p"]:.2g}); to '
                         f'separate them: {alt["separating_experiment"]}')
    for c in r.get('re_estimated_unchanged', []):
        lines.append(f'- unchanged within {3:g} standard errors: {c["text"]} {c["unit"]}')
    se = r.get('standard_errors')
    if se and se['conditional_on_model_form'] and (r.get('parameter_changes') or
                                                   r.get('re_estimated_unchanged')):
        lines.append(f'- **standard errors conditional**: {se["note"]}')
    for m, why in r.get('represented_by_nominal', {}).items():
        lines.append(f'- {m} not tried as missing physics: {why}')
    return lines + ['']


def _verdict_lines(r: dict) -> list[str]:
    test = r['floor_test']
    lines = ['## Verdict', '', f'**{r["verdict"]}**: the final held-out residual is '
             f'{"" if test["at_floor"] else "not "}at the noise floor (level within the '
             f'floor\'s band or {test["floor_tolerance"]:g}× it, residual white and '
             f'uncorrelated with the input, each at {test["alpha_each"]:.2g}).', '']
    for o, t in test['outputs'].items():
        lines.append(f'- {o}: residual ÷ comparison floor {t["level"]["residual_over_floor"]:.3g}'
                     f' (p = {t["level"]["p"]:.2g}); whiteness p = {t["whiteness"]["p"]:.2g}, '
                     f'slow structure {t["whiteness"]["slow_structure_share"]:.2g}; input '
                     f'correlation max {t["input_correlation"]["max_abs_correlation"]:.2g} '
                     f'(p = {t["input_correlation"]["p"]:.2g}) → '
                     f'{"at the floor" if t["at_floor"] else "above the floor"}')
    for key, v in r.get('comparison_floor', {}).items():
        if v['over_output_floor'] > 1.0:
            lines.append(f'- comparison floor of {key}: {v["over_output_floor"]:.3g}× the '
                         f'output noise floor ({v["method"]})')
    lines.append('')
    u = r.get('unexplained')
    if u:
        lines += ['### Unexplained mismatch', '',
                  f'Located in {u["location"]["time_segments"]} time segments and '
                  f'{u["location"]["regimes"]} regimes above the floor.']
        for g in u['location']['top_regimes'][:3]:
            lines.append(f'- {g["output"]}, {g["regime"]}: mean {g["mean_over_floor"]:+.3g} σ,'
                         f' mean square {g["mean_square_over_floor"]:.3g} σ²')
        box = u.get('black_box')
        if box:
            lines.append(f'- black box ({box["model"]}):')
            for o, b in box['outputs'].items():
                lines.append(f'  - {o}: explains {100 * b["held_out_share"]:.3g} % of the '
                             f'held-out mean square ({100 * b["share_of_excess_over_floor"]:.3g}'
                             f' % of the excess over the floor); residual ÷ floor '
                             f'{b["residual_over_floor_before"]:.3g} → '
                             f'{b["residual_over_floor_after"]:.3g}')
        c = u.get('closest_mechanism')
        if c:
            lines.append(f'- closest library mechanism: {c["mechanism"]} (ΔBIC '
                         f'{c["delta_bic"]:.1f}, held-out p = {c["held_out_p"]:.2g})')
        lines += [f'- to tell them apart: {u["separating_experiment"]}', '']
    return lines


def _plots(result: dict, out_dir: str) -> dict:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figures = {}
    detail = result['location']['detail']
    family = result['family']
    primary = family.primary
    d0 = [d for d in detail if d['output'] == primary][0]
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.plot(d0['t'], d0['residual'], lw=0.5, color='k')
    ax.axhline(3 * d0['sigma'], color='r', ls='--', lw=0.8, label='±3 σ noise floor')
    ax.axhline(-3 * d0['sigma'], color='r', ls='--', lw=0.8)
    for s in d0['segments']:
        if s['significant']:
            ax.axvspan(s['t_start'], s['t_end'], color='orange', alpha=0.25)
    ax.set_xlabel('t [s]')
    ax.set_ylabel(f'residual {primary} [{family.units.get(primary, "")}]')
    ax.set_title('Baseline residual; shaded: segments above the floor (Bonferroni 1 %)')
    ax.legend(loc='upper right', fontsize=7)
    figures['time'] = _save(fig, out_dir, 'residual_time.png')
    fr = d0['frequency']
    fig, ax = plt.subplots(figsize=(9, 3.2))
    if 'line_F' in fr:
        f, F, exc = fr['f'], fr['line_F'], fr['excited_mask']
        ax.semilogy(f[~exc][1:], F[~exc][1:], '.', ms=2, color='0.6', label='not excited')
        ax.semilogy(f[exc], F[exc], 'o', ms=3, color='C0', label='excited')
        ax.set_ylabel('line power / period-to-period spread')
    else:
        ax.semilogy(fr['f'][1:], fr['psd_ratio'][1:], lw=0.7)
        ax.set_ylabel('residual PSD / white floor')
    ax.set_xscale('log')
    ax.axhline(1.0, color='r', lw=0.8)
    ax.set_xlabel('f [Hz]')
    if ax.get_legend_handles_labels()[1]:     # no labelled lines: no legend (and no warning)
        ax.legend(fontsize=7)
    figures['frequency'] = _save(fig, out_dir, 'residual_frequency.png')
    regs = d0['regimes']
    if regs:
        fig, ax = plt.subplots(figsize=(9, max(3, 0.18 * len(regs))))
        zs = [g['z'] for g in regs]
        colors = ['C3' if g['significant'] else '0.6' for g in regs]
        ax.barh(range(len(regs)), zs, color=colors)
        ax.set_yticks(range(len(regs)), [g['regime'] for g in regs], fontsize=6)
        ax.set_xlabel('mean residual / (σ/√n_eff)  (red: significant)')
        figures['regime'] = _save(fig, out_dir, 'residual_regimes.png')
    steps = result['steps']
    split = result['split']
    ds = split.validation[0]
    for i in range(1, len(steps)):
        before, after = steps[i - 1], steps[i]
        pb = family.predict(ds, before['nominal'], before['mechanisms']).outputs[primary]
        pa = family.predict(ds, after['nominal'], after['mechanisms']).outputs[primary]
        y = ds.measured[primary]
        fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
        axs[0].plot(ds.t, y, lw=0.6, color='k', label='measured')
        axs[0].plot(ds.t, pb, lw=0.8, ls='--', color='C0', label=f'before ({before["model"]})')
        axs[0].plot(ds.t, pa, lw=0.8, color='C3', label=f'after (+ {after["model"]})')
        axs[0].legend(fontsize=7)
        axs[0].set_ylabel(f'{primary} [{family.units.get(primary, "")}]')
        axs[1].plot(ds.t, y - pb, lw=0.5, color='C0', label='residual before')
        axs[1].plot(ds.t, y - pa, lw=0.5, color='C3', label='residual after')
        axs[1].legend(fontsize=7)
        axs[1].set_xlabel('t [s] (held-out recording)')
        figures[f'overlay_{i}'] = _save(fig, out_dir, f'overlay_{i}_{after["model"]}.png')
    return figures


def _save(fig, out_dir, name):
    import matplotlib.pyplot as plt
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
