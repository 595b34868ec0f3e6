"""The figures of a study's table: heat maps (response surfaces) of a figure over two of the
study's keys, and the distribution of a figure over the wave seeds; PNG files and one
self-contained HTML page holding all of them and the study's summary.

The study file's `plots:` section chooses them (the metric by its column name, with or
without the unit)::

    plots:
      heatmaps: [{metric: tension_max_full, x: sea.tp, y: sea.hs}]
      seeds:    [{metric: tension_max_full, x: sea.hs}]     # x optional

A heat map over keys that take few values (a grid) shows each cell's mean over every other
key (seeds included), the cell's value written in it; over keys that take many (a Latin
hypercube) it is a scatter of the points coloured by the figure.  A seed distribution shows,
for each value of x, the spread of the figure over the seeds (box and points), or a
histogram of every point without x.  Failed points are left out (and counted in the title).
Without a `plots:` section: the maximum tension over the first two keys, and over seeds
along the first key when seeds vary.
"""
from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from .plan import Study, StudyError, column
from .point import METRICS, TIMING

FEW_VALUES = 25           # at most this many distinct values per axis: a grid of cells
DEFAULT_METRIC = 'tension_max_full [N]'


def metric_column(name: str) -> str | None:
    """The table column a metric name means ('tension_max_full' or 'tension_max_full [N]')."""
    for col in METRICS + TIMING:
        if name == col or col.startswith(f'{name} ['):
            return col
    return None


def plan_plots(study: Study) -> list[tuple[str, dict]]:
    """The figures to draw: ('heatmap' | 'seeds', {metric, x, y}), metric a table column."""
    keys = study.keys
    spec = study.plots
    if not spec:
        free = [k for k in keys if k != 'seed']
        chosen = []
        if len(free) >= 2:
            chosen.append(('heatmap', {'metric': DEFAULT_METRIC, 'x': free[0], 'y': free[1]}))
        if 'seed' in keys:
            chosen.append(('seeds', {'metric': DEFAULT_METRIC, 'x': free[0] if free else None}))
        return chosen
    where = f'{study.path}: plots'
    unknown = set(spec) - {'heatmaps', 'seeds'}
    if unknown:
        raise StudyError(f'{where}: unknown key {sorted(unknown)[0]!r} (heatmaps, seeds)')
    chosen = []
    for kind, axes in (('heatmaps', ('x', 'y')), ('seeds', ('x',))):
        entries = spec.get(kind) or []
        if not isinstance(entries, list):
            raise StudyError(f'{where}.{kind} must be a list of {{metric, x, ...}} mappings')
        for i, entry in enumerate(entries):
            here = f'{where}.{kind}[{i}]'
            if not isinstance(entry, dict) or set(entry) - {'metric', *axes}:
                raise StudyError(f'{here} must be a mapping of metric, {", ".join(axes)}')
            metric = metric_column(str(entry.get('metric')))
            if metric is None:
                raise StudyError(f'{here}: unknown metric {entry.get("metric")!r} (one of '
                                 f'{", ".join(c.split(" [")[0] for c in METRICS + TIMING)})')
            found = {'metric': metric}
            for axis in axes:
                value = entry.get(axis)
                if value is None and kind == 'seeds':
                    found[axis] = None
                    continue
                if value not in keys or value == 'seed':
                    raise StudyError(f'{here}: {axis} = {value!r} is not a varied key of the '
                                     f'study (varied: {", ".join(keys)})')
                found[axis] = value
            if kind == 'heatmaps' and found['x'] == found['y']:
                raise StudyError(f'{here}: x and y are both {found["x"]!r}')
            if kind == 'seeds' and 'seed' not in keys:
                raise StudyError(f'{here}: a distribution over seeds needs the seed varied '
                                 '(seeds: [...] in the study file)')
            chosen.append(('heatmap' if kind == 'heatmaps' else 'seeds', found))
    return chosen


def check_plots(study: Study) -> None:
    """StudyError when the study file's plots section names something the table lacks."""
    plan_plots(study)


def _values(data: dict, name: str) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in data[name]], dtype=float)


def _ok(data: dict) -> np.ndarray:
    return np.array([not e for e in data['error']], dtype=bool)


def heatmap(data: dict, metric: str, x: str, y: str):
    """A figure of `metric` over keys x and y (see the module docstring)."""
    from matplotlib.figure import Figure
    ok = _ok(data)
    xs, ys = np.array(data[column(x)], dtype=object), np.array(data[column(y)], dtype=object)
    z = _values(data, metric)
    fig = Figure(figsize=(7, 5.2))
    ax = fig.subplots()
    ux, uy = sorted(set(xs[ok]), key=_order), sorted(set(ys[ok]), key=_order)
    failed = int((~ok).sum())
    note = f' ({failed} failed points left out)' if failed else ''
    if ux and uy and len(ux) <= FEW_VALUES and len(uy) <= FEW_VALUES:
        grid = np.full((len(uy), len(ux)), math.nan)
        for j, vy in enumerate(uy):
            for i, vx in enumerate(ux):
                cell = ok & (xs == vx) & (ys == vy)
                if cell.any():
                    grid[j, i] = float(np.mean(z[cell]))
        image = ax.imshow(grid, origin='lower', aspect='auto', cmap='viridis')
        ax.set_xticks(range(len(ux)), [str(v) for v in ux])
        ax.set_yticks(range(len(uy)), [str(v) for v in uy])
        for j in range(len(uy)):
            for i in range(len(ux)):
                if math.isfinite(grid[j, i]):
                    ax.text(i, j, f'{grid[j, i]:.6g}', ha='center', va='center', fontsize=7,
                            color='w')
        others = [k for k in data if k.endswith(']') and k not in (column(x), column(y))
                  and _is_parameter(k)]
        title = metric + (f'\nmean over {", ".join(o.split(" [")[0] for o in others)}'
                          if others else '')
    else:
        image = ax.scatter(xs[ok].astype(float), ys[ok].astype(float), c=z[ok], s=30,
                           cmap='viridis')
        title = metric
    fig.colorbar(image, ax=ax, label=metric)
    ax.set(xlabel=column(x), ylabel=column(y), title=title + note)
    return fig


def _order(value):
    return (0, value, '') if isinstance(value, (int, float)) else (1, 0, str(value))


def _is_parameter(name: str) -> bool:
    return name != 'point [-]' and name not in METRICS + TIMING


def seed_distribution(data: dict, metric: str, x: str | None):
    """The spread of `metric` over seeds, per value of x (or one histogram)."""
    from matplotlib.figure import Figure
    ok = _ok(data)
    z = _values(data, metric)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    seeds = len(set(np.array(data[column('seed')], dtype=object)[ok]))
    title = f'{metric} over {seeds} seeds'
    if x is None:
        ax.hist(z[ok], bins=max(5, min(30, int(ok.sum() ** 0.5) + 1)))
        ax.set(xlabel=metric, ylabel='points [-]')
    else:
        xs = np.array(data[column(x)], dtype=object)
        ux = sorted(set(xs[ok]), key=_order)
        if len(ux) <= FEW_VALUES:
            groups = [z[ok & (xs == v)] for v in ux]
            ax.boxplot(groups, positions=range(len(ux)))
            for i, g in enumerate(groups):
                ax.plot(np.full(g.size, i), g, '.', alpha=0.5, color='C1')
            ax.set_xticks(range(len(ux)), [str(v) for v in ux])
        else:
            ax.plot(xs[ok].astype(float), z[ok], '.', alpha=0.6)
        ax.set(xlabel=column(x), ylabel=metric)
        title += ', all other keys pooled' if len(data) else ''
    failed = int((~ok).sum())
    ax.set_title(title + (f' ({failed} failed points left out)' if failed else ''))
    return fig


def figures(study: Study, data: dict) -> dict:
    """name -> matplotlib Figure for every planned plot, from the table as columns."""
    made = {}
    for kind, spec in plan_plots(study):
        short = spec['metric'].split(' [')[0]
        if kind == 'heatmap':
            name = f'heatmap_{short}_{spec["x"]}_{spec["y"]}'
            made[name] = heatmap(data, spec['metric'], spec['x'], spec['y'])
        else:
            name = f'seeds_{short}' + (f'_{spec["x"]}' if spec['x'] else '')
            made[name] = seed_distribution(data, spec['metric'], spec['x'])
    return made


def write(study: Study, table, directory: str | Path, summary: str) -> list[Path]:
    """plots/NAME.png for every figure and report.html (summary and figures inline) in
    `directory`; returns the paths written."""
    import io
    data = table.to_pydict()
    directory = Path(directory)
    (directory / 'plots').mkdir(parents=True, exist_ok=True)
    written, parts = [], ['<!DOCTYPE html><html><head><meta charset="utf-8">',
                          f'<title>rths study {html.escape(study.path.name)}</title></head>'
                          '<body>', f'<h1>rths study {html.escape(str(study.path))}</h1>',
                          f'<p>{html.escape(study.description)}</p>' if study.description
                          else '', f'<pre>{html.escape(summary)}</pre>']
    for name, fig in figures(study, data).items():
        buffer = io.BytesIO()
        fig.savefig(buffer, format='png', dpi=110, bbox_inches='tight')
        path = directory / 'plots' / f'{name.replace(".", "_")}.png'
        path.write_bytes(buffer.getvalue())
        written.append(path)
        parts.append(f'<h2>{html.escape(name)}</h2><img alt="{html.escape(name)}" '
                     f'src="data:image/png;base64,{base64.b64encode(buffer.getvalue()).decode()}">')
    parts.append('</body></html>')
    page = directory / 'report.html'
    page.write_text('\n'.join(parts))
    return [*written, page]
