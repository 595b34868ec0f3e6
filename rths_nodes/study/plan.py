"""A study file and the points it expands to.

A study file (YAML) names the configuration every point starts from, the keys that vary and
how, and what the table and figures show::

    config: [my_actuator.yaml]        # parameter files over config/default.yaml (optional)
    fixed: {clock.duration: 10.0}     # overrides every point shares (optional)
    grid:                             # exactly one of grid | points | lhs
      sea.hs: [1.0, 2.0]
      sea.tp: [6.0, 8.0, 10.0]
    seeds: [1, 2, 3]                  # every point once per seed (optional)
    analysis: {discard: 5.0}          # see ANALYSIS
    plots: {heatmaps: [...], seeds: [...]}   # see rths_nodes.study.plots

`points:` is a list of mappings (each a point), `lhs:` a seeded Latin hypercube
(scipy.stats.qmc) ``{samples: 64, seed: 1, ranges: {key: [low, high]}}`` (integer keys
are drawn uniformly from low..high inclusive).  A key is any configuration key, dotted as
ROS 2 names it (`wec_body.waves.gamma`, `actuator.controller.feedback_gain`; the shared
ones bare: `seed`, `host_latency_steps`), or one of the full-scale keys of DERIVED (the sea
state at full scale and the tether regenerated for a water depth or line material).

A study file that cannot run (unknown key, a value of the wrong type or out of range, an
empty axis, a bad range) raises StudyError: one line naming the file and the key.  What only
a whole point can reveal (keys that contradict each other, a line that cannot hold the
pretension) fails that point alone, recorded in its row.

Each point is keyed by a hash of everything its run depends on: the merged configuration,
the text of the files it reads (the MoorDyn input, the excitation table) and the analysis
settings; the same point in any study, in any order, has the same key.
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..command_paths import input_file
from ..config import (FILE_KEYS, GLOBAL, SCHEMA, ConfigError, RunConfig, check_consistency,
                      load_config, validate_section)
from . import tether

ROW_VERSION = 1     # bump when a row's figures change meaning: every stored point is rerun

# full-scale study keys -> (unit, wec_body key it sets or None, Froude quantity)
DERIVED: dict[str, tuple[str, str | None, str | None]] = {
    'sea.hs': ('m', 'waves.significant_height', 'length'),      # significant height, full
    'sea.tp': ('s', 'waves.peak_period', 'time'),               # peak period, full
    'sea.gamma': ('-', 'waves.gamma', None),                    # JONSWAP peak enhancement
    'sea.spectrum': ('-', 'waves.spectrum', None),              # jonswap | regular | calm
    'line.water_depth': ('m', None, None),                      # anchor depth, full
    'line.ea': ('N', None, None),                               # tether axial stiffness
    'line.mass': ('kg/m', None, None),                          # tether mass per metre (dry)
}

# analysis settings: name -> (default, unit, meaning)
ANALYSIS = {
    'discard': (0.0, 's', 'lab time at the start left out of every statistic (the transient)'),
    'slack_fraction': (0.1, '-', 'slack: full-scale tension below this fraction of the '
                                 'design pretension'),
    'snap_factor': (1.5, '-', 'snap: a slack episode whose re-tensioning peaks above this '
                              'multiple of the design pretension'),
}

TOP_KEYS = ('description', 'config', 'fixed', 'grid', 'points', 'lhs', 'seeds', 'analysis',
            'plots')
DESIGNS = ('grid', 'points', 'lhs')


class StudyError(ValueError):
    """A study file that cannot run; the message names the file and the key."""


@dataclass(frozen=True)
class Point:
    """One point of a study: its parameters, its key and what a worker needs to run it (or
    why it cannot run)."""

    index: int
    params: dict[str, Any]
    key: str                       # hash of the merged configuration, files and analysis
    task: dict | None              # point.run_point's argument; None when `error`
    error: str = ''


@dataclass
class Study:
    path: Path
    configs: list[Path]
    fixed: dict[str, Any]
    design: str
    assignments: list[dict[str, Any]]       # one mapping of key -> value per point
    analysis: dict[str, float]
    plots: dict = field(default_factory=dict)
    description: str = ''
    base: Any = field(default=None, repr=False)          # the RunConfig points start from
    contents: dict = field(default_factory=dict, repr=False)  # file -> bytes, made once

    @property
    def keys(self) -> list[str]:
        """Every varied key, in the study file's order."""
        return list(dict.fromkeys(k for a in self.assignments for k in a))


def unit_of(key: str) -> str:
    """The unit of a study key (full scale for DERIVED keys)."""
    if key in DERIVED:
        return DERIVED[key][0]
    node, name = split_key(key)
    spec = SCHEMA[node].get(name)
    return spec.unit if spec is not None else '-'


def column(key: str) -> str:
    """The table column of a study key: the key and its unit."""
    return f'{key} [{unit_of(key)}]'


def split_key(key: str) -> tuple[str, str]:
    """'actuator.controller.feedback_gain' -> ('actuator', 'controller.feedback_gain');
    'seed' and '/**.seed' -> ('/**', 'seed')."""
    if key.startswith(GLOBAL + '.'):
        return GLOBAL, key[len(GLOBAL) + 1:]
    head, _, rest = key.partition('.')
    if rest and head in SCHEMA:
        return head, rest
    return GLOBAL, key


def _check_key(where: str, key: Any) -> str:
    if not isinstance(key, str):
        raise StudyError(f'{where}: key {key!r} is not a string')
    if key in DERIVED:
        return key
    node, name = split_key(key)
    if name in SCHEMA[node] or (node == 'actuator' and name.startswith('mechanisms.')):
        return key[len(GLOBAL) + 1:] if key.startswith(GLOBAL + '.') else key
    known = [*DERIVED, *(name if node == GLOBAL else f'{node}.{name}'
                         for node, names in SCHEMA.items() for name in names)]
    close = difflib.get_close_matches(key, known, n=1)
    raise StudyError(f'{where}: unknown key {key!r}'
                     + (f' (did you mean {close[0]}?)' if close else
                        f' (a configuration key such as wec_body.waves.gamma or seed, or one '
                        f'of {", ".join(DERIVED)})'))


def _check_value(where: str, key: str, value: Any) -> Any:
    """Type and range of one value, as the configuration checks them (StudyError)."""
    if key in DERIVED:
        unit, body_key, quantity = DERIVED[key]
        if body_key and not quantity:           # not scaled: checked as its lab key
            node, name = 'wec_body', body_key
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise StudyError(f'{where}: {key} = {value!r} must be a number > 0 [{unit}]')
            return float(value)
    else:
        node, name = split_key(key)
    try:
        return validate_section(node, {name: value}, where, partial=True)[name]
    except ConfigError as exc:                 # named as the study file names it
        raise StudyError(str(exc).replace(f'{node}.{name} =', f'{key} =')) from None


def _axis(where: str, key: str, values: Any) -> list:
    if not isinstance(values, list) or not values:
        raise StudyError(f'{where}: {key} must be a non-empty list of values')
    checked = [_check_value(where, key, v) for v in values]
    if len({json.dumps(v) for v in checked}) != len(checked):
        raise StudyError(f'{where}: {key} repeats a value')
    return checked


def _mapping(where: str, value: Any, what: str) -> dict:
    if not isinstance(value, dict):
        raise StudyError(f'{where}: {what} must be a mapping')
    return value


def _grid(where: str, grid: Any) -> list[dict]:
    grid = _mapping(where, grid, 'grid')
    if not grid:
        raise StudyError(f'{where}: grid has no keys')
    axes = {_check_key(f'{where}: grid', k): _axis(f'{where}: grid', k, v)
            for k, v in grid.items()}
    return [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]


def _points(where: str, points: Any) -> list[dict]:
    if not isinstance(points, list) or not points:
        raise StudyError(f'{where}: points must be a non-empty list of mappings')
    out = []
    for i, point in enumerate(points):
        here = f'{where}: points[{i}]'
        point = _mapping(here, point, 'each point')
        if not point:
            raise StudyError(f'{here}: is empty')
        out.append({_check_key(here, k): _check_value(here, _check_key(here, k), v)
                    for k, v in point.items()})
    return out


def _is_int_key(key: str) -> bool:
    if key in DERIVED:
        return False
    node, name = split_key(key)
    spec = SCHEMA[node].get(name)
    return spec is not None and spec.kind == 'int'


def _lhs(where: str, lhs: Any) -> list[dict]:
    from scipy.stats import qmc
    lhs = _mapping(where, lhs, 'lhs')
    unknown = set(lhs) - {'samples', 'seed', 'ranges'}
    if unknown:
        raise StudyError(f'{where}: lhs: unknown key {sorted(unknown)[0]!r} (samples, seed, '
                         'ranges)')
    samples, seed = lhs.get('samples'), lhs.get('seed')
    for name, value in (('samples', samples), ('seed', seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (name == 'samples'):
            raise StudyError(f'{where}: lhs.{name} = {value!r} must be an integer '
                             f'>= {int(name == "samples")}')
    ranges = _mapping(where, lhs.get('ranges'), 'lhs.ranges')
    if not ranges:
        raise StudyError(f'{where}: lhs.ranges has no keys')
    bounds = {}
    for key, pair in ranges.items():
        key = _check_key(f'{where}: lhs.ranges', key)
        here = f'{where}: lhs.ranges.{key}'
        if not (isinstance(pair, list) and len(pair) == 2):
            raise StudyError(f'{here} must be [low, high]')
        low, high = (_check_value(here, key, v) for v in pair)
        if isinstance(low, (str, bool, list)) or not low < high:
            raise StudyError(f'{here} = {pair!r} must be two numbers, low < high')
        bounds[key] = (low, high)
    unit = qmc.LatinHypercube(d=len(bounds), rng=seed).random(samples)
    out = []
    for row in unit:
        point = {}
        for u, (key, (low, high)) in zip(row, bounds.items()):
            if _is_int_key(key):
                point[key] = min(int(low + math.floor(u * (high - low + 1))), int(high))
            else:
                point[key] = float(low + u * (high - low))
        out.append(point)
    return out


def _config_files(where: str, study_dir: Path, value: Any) -> list[Path]:
    value = [] if value is None else value
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise StudyError(f'{where}: config must be a list of parameter files')
    out = []
    for name in value:
        beside = study_dir / name
        try:
            out.append(beside if beside.is_file() else input_file(name, f'{where}: config'))
        except FileNotFoundError as exc:
            raise StudyError(str(exc)) from None
    return out


def load_study(path: str | Path) -> Study:
    """Read and check a study file (StudyError naming the key when it cannot run)."""
    path = Path(path)
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise StudyError(f'cannot read study file {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise StudyError(f'{where}: not valid YAML: {" ".join(str(exc).split())}') from None
    data = _mapping(where, data, 'a study file')
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise StudyError(f'{where}: unknown key {unknown[0]!r} (known: {", ".join(TOP_KEYS)})')
    designs = [d for d in DESIGNS if d in data]
    if len(designs) != 1:
        raise StudyError(f'{where}: give exactly one of grid, points, lhs '
                         f'({"none" if not designs else " and ".join(designs)} given)')
    design = designs[0]
    assignments = {'grid': _grid, 'points': _points, 'lhs': _lhs}[design](where, data[design])
    fixed = {}
    for key, value in _mapping(where, data.get('fixed') or {}, 'fixed').items():
        key = _check_key(f'{where}: fixed', key)
        fixed[key] = _check_value(f'{where}: fixed', key, value)
    if 'seeds' in data:
        seeds = _axis(f'{where}: seeds', 'seed', data['seeds'])
        if any('seed' in a for a in assignments) or 'seed' in fixed:
            raise StudyError(f'{where}: seeds: seed is also set by {design} or fixed')
        assignments = [{**a, 'seed': s} for a in assignments for s in seeds]
    varied = {k for a in assignments for k in a}
    both = sorted(varied & set(fixed))
    if both:
        raise StudyError(f'{where}: {both[0]} is both fixed and varied')
    for key, (_, body_key, _) in DERIVED.items():
        twin = f'wec_body.{body_key}'
        if body_key and key in varied | set(fixed) and twin in varied | set(fixed):
            raise StudyError(f'{where}: {key} (full scale) and {twin} (lab scale) set the '
                             'same parameter; give one')
    analysis = {}
    given = _mapping(where, data.get('analysis') or {}, 'analysis')
    for name in given:
        if name not in ANALYSIS:
            raise StudyError(f'{where}: analysis: unknown key {name!r} (known: '
                             f'{", ".join(ANALYSIS)})')
    for name, (default, unit, _) in ANALYSIS.items():
        value = given.get(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 \
                or not math.isfinite(value):
            raise StudyError(f'{where}: analysis.{name} = {value!r} must be a number >= 0 '
                             f'[{unit}]')
        analysis[name] = float(value)
    study = Study(path, _config_files(where, path.parent, data.get('config')), fixed, design,
                  assignments, analysis, _mapping(where, data.get('plots') or {}, 'plots'),
                  str(data.get('description') or ''))
    try:       # the configuration every point starts from must load on its own
        point_config(study, {})
    except (ConfigError, ValueError) as exc:
        raise StudyError(f'{where}: fixed: {exc}') from None
    from .plots import check_plots
    check_plots(study)
    return study


def _merged(base, overrides: dict[str, dict[str, Any]], where: str):
    """`base` (a RunConfig) with `overrides` applied and checked as load_config checks a
    file's (without reading the files again)."""
    merged = {node: {**flat, **overrides.get(node, {})} for node, flat in base.sections.items()}
    config = RunConfig({node: validate_section(node, flat, where)
                        for node, flat in merged.items()}, base.sources)
    check_consistency(config, where)
    return config


def point_config(study: Study, params: dict[str, Any]):
    """The merged configuration of one point and the files it reads: (RunConfig,
    {file key: contents (bytes)}); ConfigError or ValueError when the point cannot run."""
    if study.base is None:
        study.base = load_config(study.configs or None)
    where = f'{study.path} point {params}' if params else str(study.path)
    values = {**study.fixed, **params}
    overrides: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        if key not in DERIVED:
            node, name = split_key(key)
            overrides.setdefault(node, {})[name] = value
    config = _merged(study.base, overrides, where)
    sea = {k: v for k, v in values.items() if k.startswith('sea.')}
    if sea:
        froude = config.froude()
        for key, value in sea.items():
            _, body_key, quantity = DERIVED[key]
            overrides.setdefault('wec_body', {})[body_key] = \
                float(froude.to_lab(value, quantity)) if quantity else value
        config = _merged(study.base, overrides, where)
    files = {}
    for node, keys in FILE_KEYS.items():
        for file_key in keys:
            source = config.resolve_path(config.sections[node][file_key])
            if source not in study.contents:
                study.contents[source] = source.read_bytes()
            files[f'{node}.{file_key}'] = study.contents[source]
    line = {k[len('line.'):]: v for k, v in values.items() if k.startswith('line.')}
    if line:
        pretension = tether.design_pretension_full(config)
        cached = ('line', files['mooring.input_file'], pretension, tuple(sorted(line.items())))
        if cached not in study.contents:      # regenerated once per distinct line
            text, _ = tether.regenerate(files['mooring.input_file'].decode(), pretension,
                                        **line)
            study.contents[cached] = text.encode()
        files['mooring.input_file'] = study.contents[cached]
    return config, files


def point_key(sections: dict, files: dict[str, bytes], analysis: dict) -> str:
    """The hash a point's result is stored under [hex, 16 characters]."""
    digests = {name: hashlib.sha256(data).hexdigest() for name, data in files.items()}
    blob = json.dumps({'version': ROW_VERSION, 'sections': sections, 'files': digests,
                       'analysis': analysis}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def prepare(study: Study, record: bool = False) -> list[Point]:
    """Every point of the study with its key and its task (the configuration and the text of
    every file it reads, so a worker on another machine needs nothing else)."""
    from .point import make_task
    points = []
    for index, params in enumerate(study.assignments):
        try:
            config, files = point_config(study, params)
        except (ConfigError, ValueError) as exc:
            blob = json.dumps({'version': ROW_VERSION, 'study': str(study.path.resolve()),
                               'params': params}, sort_keys=True, default=str)
            points.append(Point(index, params, 'x' + hashlib.sha256(blob.encode())
                                .hexdigest()[:15], None, str(exc)))
            continue
        task = make_task(config, files, study.analysis, record)
        points.append(Point(index, params, task['key'], task))
    return points
