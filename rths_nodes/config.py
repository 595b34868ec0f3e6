"""Run configuration: ROS 2 parameter files, validated before anything starts.

A configuration is one or more YAML files in ROS 2 parameter-file form::

    /**:                      # parameters every node shares (scale, timing, seed)
      ros__parameters: {...}
    wec_body:
      ros__parameters: {...}

Later files override earlier ones key by key, so `config/default.yaml` followed by an
identified `actuator.yaml` is a complete run.  `load_config` merges and validates against
SCHEMA: an unknown key, a missing key, a wrong type or a non-physical value raises
ConfigError naming the node and the key.  Nested mappings are flattened to dotted keys
('motor.inertia'), which is how ROS 2 names nested parameters.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from .froude import FroudeScaling
from .timing import Schedule
from .waves import DISCRETISATIONS as WAVE_DISCRETISATIONS
from .waves import SPECTRA as WAVE_SPECTRA

GLOBAL = '/**'
NODES = ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder')
ROS_BUILTIN_PARAMETERS = {'use_sim_time', 'start_type_description_service'}


def _config_dir() -> Path:
    """config/ beside the package (source tree, develop install) or the installed share."""
    here = Path(__file__).resolve().parent.parent / 'config'
    if (here / 'default.yaml').is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('rths_nodes')) / 'config'
    except (ImportError, LookupError, OSError):
        return here


CONFIG_DIR = _config_dir()


class ConfigError(ValueError):
    """A configuration that must not run; the message names the file, node and key."""


@dataclass(frozen=True)
class Spec:
    kind: str                       # 'float', 'int', 'str', 'bool', 'vector', 'matrix', 'strings'
    unit: str
    check: Callable[[Any], bool] | None = None
    requirement: str = ''
    shape: tuple[int, ...] = ()


def _positive(v):
    return v > 0


def _non_negative(v):
    return v >= 0


def _f(unit, check=None, requirement=''):
    return Spec('float', unit, check, requirement)


def _pos(unit):
    return Spec('float', unit, _positive, 'must be > 0')


def _nonneg(unit):
    return Spec('float', unit, _non_negative, 'must be >= 0')


def _int(unit, check=None, requirement=''):
    return Spec('int', unit, check, requirement)


# how the body radiates (body.py): Cummins' memory as a fitted state space or the direct
# convolution, or the coefficients at one frequency
RADIATION_MODELS = ('constant', 'state_space', 'convolution')
# real time: what the force command does while the host's answer is late (rate_transition)
LATE_HOST_POLICIES = ('predict', 'hold', 'wait')

SCHEMA: dict[str, dict[str, Spec]] = {
    GLOBAL: {
        'scale': Spec('float', '-', lambda v: v >= 1.0, 'must be >= 1 (lab is the small model)'),
        'rho_lab': _pos('kg/m^3'),
        'rho_full': _pos('kg/m^3'),
        'gravity': _pos('m/s^2'),
        'dt_con_ns': _int('ns', _positive, 'must be > 0'),
        'exchange_every': _int('-', lambda v: v >= 1, 'must be >= 1'),
        'host_latency_steps': _int('steps', _non_negative, 'must be >= 0'),
        'controller_substeps': _int('-', lambda v: v >= 1, 'must be >= 1'),
        'seed': _int('-', _non_negative, 'must be >= 0'),
        'mode': Spec('str', '-', lambda v: v in ('lockstep', 'realtime'),
                     "must be 'lockstep' or 'realtime'"),
        'fairlead': Spec('vector', 'm', None, '', (3,)),
        'centre_of_gravity_z': _f('m', lambda v: v < 0, 'must be below the waterline (< 0)'),
        'participants': Spec('strings', '-', lambda v: len(v) > 0 and len(set(v)) == len(v),
                             'must be a non-empty list of distinct node names'),
    },
    'clock': {
        'duration': _pos('s'),
        'step_timeout': _pos('s'),
        'startup_timeout': _pos('s'),
        'progress_every': _pos('s'),
        'recorder_lag_steps': _int('steps', _non_negative, 'must be >= 0'),
        'clock_publish_every': _int('steps', lambda v: v >= 1, 'must be >= 1'),
    },
    'wec_body': {
        'mass': _pos('kg'),
        'displaced_volume': _pos('m^3'),
        'radius': _pos('m'),
        'draft': _pos('m'),
        'inertia': Spec('vector', 'kg m^2', lambda v: all(x > 0 for x in v),
                        'all three must be > 0', (3,)),
        'added_mass': Spec('matrix', 'kg, kg m, kg m^2', None, '', (6, 6)),
        'radiation_damping': Spec('matrix', 'N s/m, N s, N m s', None, '', (6, 6)),
        'reference_frequency': _pos('rad/s'),
        'heave_drag_coefficient': _nonneg('-'),
        'radiation': Spec('str', '-', lambda v: v in RADIATION_MODELS,
                          'must be ' + ', '.join(repr(m) for m in RADIATION_MODELS)),
        'hydro_database': Spec('str', '-', None, ''),
        'radiation_kernel_length': _pos('s'),
        'radiation_fit_tolerance': Spec('float', '-', lambda v: 0 < v < 0.5,
                                        'must be between 0 and 0.5'),
        'viscous.drag_coefficient': Spec('vector', '-', lambda v: all(x >= 0 for x in v),
                                         'all six must be >= 0', (6,)),
        'viscous.characteristic_area': Spec('vector', 'm^2, m^2, m^2, m^5, m^5, m^5',
                                            lambda v: all(x >= 0 for x in v),
                                            'all six must be >= 0', (6,)),
        'viscous.linear_damping': Spec('matrix', 'N s/m, N s, N m s', None, '', (6, 6)),
        'viscous.relative_velocity': Spec('bool', '-'),
        'viscous.flow_depth': _f('m', lambda v: v <= 0, 'must be at or below the waterline (<= 0)'),
        'excitation_file': Spec('str', '-', None, ''),
        'waves.spectrum': Spec('str', '-', lambda v: v in WAVE_SPECTRA,
                               'must be ' + ', '.join(repr(m) for m in WAVE_SPECTRA)),
        'waves.discretisation': Spec('str', '-', lambda v: v in WAVE_DISCRETISATIONS,
                                     'must be ' + ', '.join(repr(m) for m in WAVE_DISCRETISATIONS)),
        'waves.scale': Spec('str', '-', lambda v: v in ('lab', 'full'), "must be 'lab' or 'full'"),
        'waves.elevation_file': Spec('str', 'path'),
        'waves.significant_height': _nonneg('m'),
        'waves.peak_period': _pos('s'),
        'waves.gamma': Spec('float', '-', lambda v: v >= 1.0, 'must be >= 1'),
        'waves.components': _int('-', lambda v: v >= 1, 'must be >= 1'),
        'waves.min_frequency': _pos('rad/s'),
        'waves.max_frequency': _pos('rad/s'),
        'waves.ramp_time': _nonneg('s'),
        'sensor.position_noise': _nonneg('m'),
        'sensor.angle_noise': _nonneg('rad'),
        'sensor.velocity_noise': _nonneg('m/s'),
        'sensor.angular_velocity_noise': _nonneg('rad/s'),
        'sensor.moving_average_window': _int('samples', lambda v: v >= 1, 'must be >= 1'),
        'sensor.lowpass_cutoff': _pos('Hz'),
        'initial_heave': _f('m'),
    },
    'rate_transition': {
        'predictor_order': _int('-', lambda v: 1 <= v <= 3, 'must be 1, 2 or 3'),
        'motion_lead': _nonneg('s'),
        'late_host': Spec('str', '-', lambda v: v in LATE_HOST_POLICIES,
                          'must be ' + ', '.join(repr(p) for p in LATE_HOST_POLICIES)),
    },
    'mooring': {
        'input_file': Spec('str', '-', None, ''),
        'fail_on_tension': _pos('N'),
        'added_delay': _nonneg('s'),
    },
    'actuator': {
        'motor.inertia': _pos('kg m^2'),
        'motor.viscous_damping': _nonneg('N m s/rad'),
        'motor.coulomb_friction': _nonneg('N m'),
        'motor.cable_stiffness': _pos('N/m'),
        'motor.motor_stiffness': _nonneg('N/rad'),
        'motor.pulley_radius': _pos('m'),
        'controller.feedback_gain': _nonneg('-'),
        'controller.integral_gain': _nonneg('1/s'),
        'controller.friction_compensation': Spec('bool', '-'),
        'controller.velocity_feedforward': Spec('bool', '-'),
        'controller.velocity_lead': _nonneg('s'),
        'controller.model_feedforward': Spec('bool', '-'),
        'controller.feedforward_model': Spec('str', '-', lambda v: v in ('plant', 'given'),
                                             "must be 'plant' or 'given'"),
        'limits.load_cell_rating': _pos('N'),
        'limits.torque_limit': _pos('N m'),
        'limits.tracking_error': _pos('N'),
        'limits.tracking_error_steps': _int('steps', lambda v: v >= 1, 'must be >= 1'),
        'pulley_position': Spec('vector', 'm', None, '', (3,)),
        'load_cell_noise': _nonneg('N'),
    },
    'recorder': {
        'output': Spec('str', 'path'),
        'run_config': Spec('str', 'path'),
        'chunk_size': _int('bytes', lambda v: v >= 1024, 'must be >= 1024'),
    },
}


def flatten(mapping: dict, prefix: str = '') -> dict[str, Any]:
    """{'motor': {'inertia': 1}} -> {'motor.inertia': 1}."""
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _coerce(node: str, key: str, spec: Spec, value: Any, where: str):
    def fail(why):
        raise ConfigError(f'{where}: {node}.{key} = {value!r} {why} [{spec.unit}]')

    if spec.kind == 'float':
        if isinstance(value, str):      # YAML 1.1 reads '4.0e6' as a string; ROS reads a double
            try:
                value = float(value)
            except ValueError:
                fail('is not a number')
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail('is not a number')
        value = float(value)
        if not math.isfinite(value):
            fail('is not finite')
    elif spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            fail('is not an integer')
    elif spec.kind == 'str':
        if not isinstance(value, str):
            fail('is not a string')
    elif spec.kind == 'bool':
        if not isinstance(value, bool):
            fail('is not true/false')
    elif spec.kind == 'strings':
        if not (isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)):
            fail('is not a list of strings')
        value = list(value)
    elif spec.kind in ('vector', 'matrix'):
        # ROS 2 parameters have no nested arrays: a matrix is its rows, concatenated.
        size = math.prod(spec.shape)
        if not (isinstance(value, (list, tuple)) and len(value) == size):
            fail(f'must be a list of {size} numbers'
                 + (f' (a {spec.shape[0]}x{spec.shape[1]} matrix, row by row)'
                    if spec.kind == 'matrix' else ''))
        for x in value:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                fail(f'has a non-numeric or non-finite element {x!r}')
        value = [float(x) for x in value]
    if spec.check is not None and not spec.check(value):
        fail(spec.requirement)
    return value


def _mechanism_parameter(key: str, value: Any, where: str, shown: str = '') -> float:
    """actuator.mechanisms.<mechanism>.<parameter> (written by `rths diagnose`); errors name
    the key as `shown` (default: key)."""
    key_shown = shown or key
    from .actuator_mechanisms import PARAMS, mechanism_vector
    parts = key.split('.')
    if len(parts) != 3 or parts[1] not in PARAMS or parts[2] not in PARAMS[parts[1]]:
        known = '; '.join(f'{m}: {", ".join(p)}' for m, p in PARAMS.items())
        raise ConfigError(f'{where}: unknown key actuator.{key_shown} (mechanisms and their '
                          f'parameters: {known})')
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{where}: actuator.{key_shown} = {value!r} is not a number')
    try:
        mechanism_vector({parts[1]: {parts[2]: value}})
    except ValueError as exc:
        raise ConfigError(f'{where}: actuator.{key_shown}: {exc}') from None
    return float(value)


def _feedforward_parameter(key: str, value: Any, schema: dict, where: str) -> float:
    """actuator.feedforward.motor.<parameter> or actuator.feedforward.mechanisms.<m>.<p>:
    the controller's model (`controller.feedforward_model: given`)."""
    inner = key[len('feedforward.'):]
    if inner.startswith('mechanisms.'):
        return _mechanism_parameter(inner, value, where, key)
    if inner not in schema or not inner.startswith('motor.'):
        raise ConfigError(f'{where}: unknown key actuator.{key} (the controller\'s model: '
                          'feedforward.motor.<Eq. 3 parameter> or '
                          'feedforward.mechanisms.<mechanism>.<parameter>)')
    return _coerce('actuator', key, schema[inner], value, where)


def validate_section(node: str, flat: dict[str, Any], where: str = 'configuration',
                     partial: bool = False) -> dict[str, Any]:
    """Check one node's flat parameters against SCHEMA; returns coerced values."""
    if node not in SCHEMA:
        raise ConfigError(f'{where}: unknown node section {node!r}; known: '
                          f'{", ".join(SCHEMA)}')
    schema = SCHEMA[node]
    out = {}
    for key, value in flat.items():
        if key in ROS_BUILTIN_PARAMETERS:
            continue
        if node == 'actuator' and key.startswith('mechanisms.'):
            out[key] = _mechanism_parameter(key, value, where)
            continue
        if node == 'actuator' and key.startswith('feedforward.'):
            out[key] = _feedforward_parameter(key, value, schema, where)
            continue
        if key not in schema:
            raise ConfigError(f'{where}: unknown key {node}.{key} (known keys of {node}: '
                              f'{", ".join(sorted(schema))})')
        out[key] = _coerce(node, key, schema[key], value, where)
    if not partial:
        missing = sorted(set(schema) - set(out))
        if missing:
            raise ConfigError(f'{where}: missing key {node}.{missing[0]}'
                              + (f' (and {", ".join(missing[1:])})' if len(missing) > 1 else ''))
    return out


def read_parameter_file(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """One YAML parameter file -> {node: flat parameters}; structural errors name the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'cannot read configuration {path}: {exc.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    sections = {}
    for node, body in data.items():
        node = str(node).lstrip('/') if node != GLOBAL else GLOBAL
        if not isinstance(body, dict) or set(body) != {'ros__parameters'} \
                or not isinstance(body['ros__parameters'], dict):
            raise ConfigError(f'{path}: section {node!r} must hold exactly one mapping '
                              "'ros__parameters'")
        sections[node] = flatten(body['ros__parameters'])
    return sections


@dataclass
class RunConfig:
    """A merged, validated run configuration."""

    sections: dict[str, dict[str, Any]]
    sources: list[str]

    def node(self, name: str) -> dict[str, Any]:
        """Parameters of one node, shared ('/**') ones included."""
        return {**self.sections[GLOBAL], **self.sections[name]}

    def schedule(self) -> Schedule:
        g = self.sections[GLOBAL]
        return Schedule(g['dt_con_ns'], g['exchange_every'], g['host_latency_steps'],
                        g['scale'], g['controller_substeps'])

    def froude(self) -> FroudeScaling:
        g = self.sections[GLOBAL]
        return FroudeScaling(g['scale'], g['rho_full'], g['rho_lab'])

    def resolve_path(self, value: str) -> Path:
        """A file named in the configuration: absolute, or relative to the config directory."""
        candidate = Path(value)
        if candidate.is_absolute():
            return candidate
        for source in reversed(self.sources):
            here = Path(source).resolve().parent / candidate
            if here.exists():
                return here
        return CONFIG_DIR / candidate

    def to_yaml(self) -> str:
        """The merged configuration as one parameter file (what each node is started with)."""
        def nest(flat):
            tree: dict = {}
            for key, value in flat.items():
                parts = key.split('.')
                cursor = tree
                for part in parts[:-1]:
                    cursor = cursor.setdefault(part, {})
                cursor[parts[-1]] = value
            return tree
        data = {node: {'ros__parameters': nest(flat)} for node, flat in self.sections.items()}
        return yaml.safe_dump(data, sort_keys=False)


def load_config(paths: list[str | os.PathLike] | None = None,
                overrides: dict[str, dict[str, Any]] | None = None) -> RunConfig:
    """Merge parameter files (default: config/default.yaml) and validate every section."""
    paths = [CONFIG_DIR / 'default.yaml'] if not paths else [Path(p) for p in paths]
    merged: dict[str, dict[str, Any]] = {}
    for path in paths:
        for node, flat in read_parameter_file(path).items():
            validate_section(node, flat, where=str(path), partial=True)
            merged.setdefault(node, {}).update(flat)
    for node, flat in (overrides or {}).items():
        merged.setdefault(node, {}).update(flat)
    where = ' + '.join(str(p) for p in paths)
    for node in (GLOBAL,) + NODES:
        if node not in merged:
            raise ConfigError(f'{where}: missing section {node!r}')
    sections = {node: validate_section(node, flat, where) for node, flat in merged.items()}
    config = RunConfig(sections, [str(p) for p in paths])
    check_consistency(config, where)
    return config


FILE_KEYS = {'wec_body': ('excitation_file', 'hydro_database'), 'mooring': ('input_file',)}


def check_node_files(config: RunConfig, node: str, where: str) -> None:
    """Every file a node's parameters name must exist."""
    for key in FILE_KEYS.get(node, ()):
        value = config.sections[node][key]
        if not config.resolve_path(value).is_file():
            raise ConfigError(f'{where}: {node}.{key} = {value!r}: no such file '
                              f'(looked in {config.resolve_path(value).parent})')


def check_consistency(config: RunConfig, where: str) -> None:
    """Relations between keys that no single key can check."""
    g = config.sections[GLOBAL]
    body = config.sections['wec_body']
    cylinder = math.pi * body['radius'] ** 2 * body['draft']
    if abs(cylinder - body['displaced_volume']) > 0.01 * body['displaced_volume']:
        raise ConfigError(f'{where}: wec_body.displaced_volume = {body["displaced_volume"]} m^3 '
                          f'differs from pi*radius^2*draft = {cylinder:.6g} m^3 by more than 1 %')
    buoyancy_excess = g['rho_lab'] * body['displaced_volume'] - body['mass']
    if buoyancy_excess <= 0:
        raise ConfigError(f'{where}: wec_body.mass = {body["mass"]} kg leaves no net buoyancy '
                          f'(rho_lab*displaced_volume = {g["rho_lab"] * body["displaced_volume"]} '
                          'kg): a taut tether needs a buoyant body')
    if body['waves.min_frequency'] >= body['waves.max_frequency']:
        raise ConfigError(f'{where}: wec_body.waves.min_frequency must be below '
                          'wec_body.waves.max_frequency')
    if body['waves.spectrum'] == 'elevation_file' and not (
            config.resolve_path(body['waves.elevation_file']).is_file()
            and body['waves.elevation_file']):
        raise ConfigError(f'{where}: wec_body.waves.elevation_file = '
                          f'{body["waves.elevation_file"]!r}: no such file (waves.spectrum is '
                          "'elevation_file')")
    for node in ('wec_body', 'mooring'):
        check_node_files(config, node, where)
    participants = g['participants']
    unknown = [p for p in participants if p not in NODES or p == 'clock']
    if unknown:
        raise ConfigError(f'{where}: /**.participants names {unknown[0]!r}, which is not a '
                          'participating node')
