"""`rths replay --verify`: re-execute node cores on their recorded inputs and compare their
outputs with the recorded ones, byte for byte.

Each node is checked on its own, fed only what the recording says it received (the
determinism contract, DESIGN §4, makes its output a function of those inputs and the
configuration):

    wec_body         step k, body_wrench of k−1          -> body_state k
    rate_transition  body_state k, fairlead_force        -> fairlead_state (every N),
                                                            force_command k
    mooring          fairlead_state                      -> fairlead_force
    actuator         force_command k, body_state k       -> actuator_state k, body_wrench k,
                                                            safe_stop event

Outputs are built with rths_nodes.messages and serialized as rclpy does, so equal numbers give
equal bytes.  A node stops at its first difference (its core state has diverged from the
run's); the others go on.  The configuration is the one recorded in the file (metadata
'rths_config'), optionally overridden by parameter files to check a recording against another
configuration.
"""
from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from .. import cdr
from .. import messages as msgs
from .. import topics as t
from ..actuator import Actuator
from ..body import WecBody
from ..config import (GLOBAL, NODES, ConfigError, RunConfig, check_consistency,
                      read_parameter_file, validate_section)
from ..mooring import Mooring, MooringError
from ..rate_transition import RateTransition
from .recording import Recording, RecordingError

log = logging.getLogger(__name__)

CORE_NODES = ('wec_body', 'rate_transition', 'mooring', 'actuator')
INPUTS = {
    'wec_body': (t.STEP, t.BODY_WRENCH),
    'rate_transition': (t.BODY_STATE, t.FAIRLEAD_FORCE),
    'mooring': (t.FAIRLEAD_STATE,),
    'actuator': (t.FORCE_COMMAND, t.BODY_STATE),
}
OUTPUTS = {
    'wec_body': (t.BODY_STATE,),
    'rate_transition': (t.FAIRLEAD_STATE, t.FORCE_COMMAND),
    'mooring': (t.FAIRLEAD_FORCE,),
    'actuator': (t.ACTUATOR_STATE, t.BODY_WRENCH),
}


# -- configuration ------------------------------------------------------------------------
def launcher_parameters(path: Path) -> Path:
    """Where scripts/rths_launch.sh leaves a run's full parameters: RUN_logs/parameters.yaml."""
    return path.with_name(path.stem + '_logs') / 'parameters.yaml'


def recorded_config(rec: Recording, overrides: Iterable[str | Path] = ()) -> RunConfig:
    """The run's merged configuration from the file's 'rths_config' metadata, with parameter
    files `overrides` merged over it key by key (as later files override earlier ones).

    A graph run's recorder holds only the shared and its own sections; the other nodes'
    parameters then come from the launcher's RUN_logs/parameters.yaml beside the recording,
    if it is there, or from `overrides`."""
    text = rec.metadata.get('rths_config', {}).get('yaml')
    if not text:
        raise RecordingError(f'{rec.path}: no rths_config metadata record: not an rths run '
                             'recording, or one made before configurations were recorded')
    sources = [s for s in rec.metadata.get('rths_run', {}).get('config_sources', '').split(';')
               if s and Path(s).is_file()]
    with tempfile.TemporaryDirectory(prefix='rths_verify_') as tmp:
        recorded = Path(tmp) / 'recorded.yaml'
        recorded.write_text(text)
        where = f'{rec.path} (recorded configuration)'
        try:
            merged = read_parameter_file(recorded)
        except ConfigError as exc:
            raise RecordingError(f'{where}: {exc}') from None
    absent = [n for n in (GLOBAL,) + NODES if n not in merged]
    beside = launcher_parameters(rec.path)
    if absent and beside.is_file():
        log.info('%s records only sections %s; the other nodes\' parameters come from %s',
                 rec.path, ', '.join(merged), beside)
        full = read_parameter_file(beside)
        for node, flat in merged.items():
            full.setdefault(node, {}).update(flat)
        merged = full
        where += f' + {beside}'
        sources.append(str(beside))
    for path in overrides:
        for node, flat in read_parameter_file(path).items():
            validate_section(node, flat, where=str(path), partial=True)
            merged.setdefault(node, {}).update(flat)
        where += f' + {path}'
    absent = [n for n in (GLOBAL,) + NODES if n not in merged]
    if absent:
        raise ConfigError(
            f'{where}: the recording holds no parameters for {", ".join(absent)} (a graph '
            f'recorder records only its own); pass the run\'s parameter file with --config '
            f'(scripts/rths_launch.sh writes it to {beside})')
    sections = {node: validate_section(node, flat, where) for node, flat in merged.items()}
    config = RunConfig(sections, sources + [str(p) for p in overrides])
    check_consistency(config, where)
    return config


def config_differences(a: RunConfig, b: RunConfig) -> list[str]:
    """'node.key: a -> b' for every parameter that differs."""
    out = []
    for node in sorted(set(a.sections) | set(b.sections)):
        sa, sb = a.sections.get(node, {}), b.sections.get(node, {})
        for key in sorted(set(sa) | set(sb)):
            if sa.get(key) != sb.get(key):
                out.append(f'{node}.{key}: {sa.get(key)!r} -> {sb.get(key)!r}')
    return out


# -- comparing messages -------------------------------------------------------------------
def _fields(msg) -> dict[str, Any]:
    return {name: getattr(msg, name) for name in msg.get_fields_and_field_types()}


def payload(msg) -> bytes:
    """Serialized bytes of what rths_nodes.messages returns (bytes, or a message object)."""
    return msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg)


def first_field_difference(recorded, produced, prefix: str = '') -> tuple[str, Any, Any]:
    """(dotted field[, index], recorded value, re-executed value) of the first difference
    between two messages of the same type, in declaration order ('' if every field is equal,
    bit for bit)."""
    for name, a in _fields(recorded).items():
        b = getattr(produced, name)
        path = f'{prefix}{name}'
        if hasattr(a, 'get_fields_and_field_types'):
            found = first_field_difference(a, b, path + '.')
            if found[0]:
                return found
            continue
        if isinstance(a, (list, tuple, np.ndarray)):
            a_arr, b_arr = np.asarray(a), np.asarray(b)
            if a_arr.shape != b_arr.shape:
                return path, a, b
            for i, (x, y) in enumerate(zip(a_arr.ravel(), b_arr.ravel())):
                if x.tobytes() != y.tobytes():
                    return f'{path}[{i}]', x.item(), y.item()
            continue
        if isinstance(a, float) and isinstance(b, float):
            if np.float64(a).tobytes() != np.float64(b).tobytes():
                return path, a, b
        elif a != b:
            return path, a, b
    return '', None, None


@dataclass
class Difference:
    node: str
    step: int
    topic: str
    field: str                  # '' when a message is missing or extra
    recorded: Any
    reproduced: Any
    note: str = ''

    def text(self) -> str:
        if self.note:
            return f'{self.node}: step {self.step}, topic {self.topic}: {self.note}'
        return (f'{self.node}: first difference at step {self.step}, topic {self.topic}, '
                f'field {self.field}: recorded {self.recorded!r}, re-executed '
                f'{self.reproduced!r}')


@dataclass
class NodeResult:
    node: str
    steps: int = 0              # steps compared [-]
    messages: int = 0           # output messages compared byte for byte [-]
    difference: Difference | None = None
    skipped: str = ''           # why the node was not checked

    @property
    def identical(self) -> bool:
        return self.difference is None and not self.skipped

    def text(self) -> str:
        if self.skipped:
            return f'{self.node}: not verified ({self.skipped})'
        if self.difference is not None:
            return self.difference.text() + f' (identical before it: {self.steps} steps)'
        return f'{self.node}: identical ({self.steps} steps, {self.messages} messages)'


@dataclass
class VerifyReport:
    path: Path
    results: list[NodeResult] = field(default_factory=list)
    config_changes: list[str] = field(default_factory=list)
    last_step: int = -1
    truncated: str | None = None

    @property
    def ok(self) -> bool:
        return all(r.identical for r in self.results if not r.skipped) and \
            any(not r.skipped for r in self.results)

    def first_difference(self) -> Difference | None:
        found = [r.difference for r in self.results if r.difference is not None]
        return min(found, key=lambda d: d.step) if found else None

    def text(self) -> str:
        lines = [f'verify {self.path}: steps 0..{self.last_step}']
        if self.config_changes:
            lines.append('configuration differs from the recorded one in: '
                         + '; '.join(self.config_changes))
        if self.truncated:
            lines.append(f'recording ends early ({self.truncated}); checked its complete steps')
        lines += ['  ' + r.text() for r in self.results]
        first = self.first_difference()
        if first is not None:
            lines.append(f'FAILED: first difference at step {first.step}, topic {first.topic}'
                         + (f', field {first.field}' if first.field else '')
                         + f' ({first.node})')
        elif self.ok:
            lines.append('OK: every re-executed output is byte-identical to the recording')
        return '\n'.join(lines)


# -- the node checks ----------------------------------------------------------------------
class _Check:
    """One node's core, its recorded inputs in, its outputs compared."""

    def __init__(self, node: str, config: RunConfig, types: dict[str, type]):
        self.node = node
        self.config = config
        self.schedule = config.schedule()
        self.types = types
        self.result = NodeResult(node)
        self.done = False

    @staticmethod
    def inputs(got: dict[str, Any], topic: str) -> list:
        """The recorded messages of `topic` at this step, decoded (fields as attributes, with
        the values rths_nodes.cdr.decode gives the node that receives them)."""
        return got['decoded'].get(topic, [])

    def message(self, topic: str, payload: bytes):
        """The installed message object (to name the field of a difference)."""
        return deserialize_message(payload, self.types[topic])

    def compare(self, step: int, topic: str, produced: list, recorded: list[bytes]) -> bool:
        """Compare messages of one topic at one step; record the first difference."""
        for i in range(max(len(produced), len(recorded))):
            if i >= len(recorded):
                return self._differ(step, topic, '', None, produced[i],
                                    f're-execution publishes a message the recording does not '
                                    f'have ({len(produced)} vs {len(recorded)} recorded)')
            if i >= len(produced):
                return self._differ(step, topic, '', recorded[i], None,
                                    f'the recording has a message re-execution does not publish '
                                    f'({len(recorded)} recorded vs {len(produced)})')
            data = payload(produced[i])
            if data != recorded[i]:
                name, a, b = first_field_difference(self.message(topic, recorded[i]),
                                                    self.message(topic, data))
                if not name:
                    return self._differ(step, topic, '(serialization)', None, None,
                                        'every field is equal but the bytes differ '
                                        '(alignment padding or encoding)')
                return self._differ(step, topic, name, a, b)
            self.result.messages += 1
        return True

    def _differ(self, step, topic, name, a, b, note='') -> bool:
        self.result.difference = Difference(self.node, step, topic, name, a, b, note)
        self.done = True
        return False

    def step(self, k: int, got: dict[str, list[bytes]]) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


class _BodyCheck(_Check):
    def __init__(self, *args):
        super().__init__(*args)
        self.core = WecBody.from_config(self.config)
        self.wrench = None

    def step(self, k, got):
        out = self.core.step(k, self.wrench)
        if self.compare(k, t.BODY_STATE, [msgs.body_state_msg(self.schedule, out)],
                        got.get(t.BODY_STATE, [])):
            self.result.steps += 1
        wrenches = got.get(t.BODY_WRENCH, [])
        self.wrench = np.array(self.inputs(got, t.BODY_WRENCH)[-1].wrench) \
            if wrenches else None


class _RateTransitionCheck(_Check):
    def __init__(self, *args):
        super().__init__(*args)
        self.core = RateTransition.from_config(self.config)
        self.answers = {}

    def step(self, k, got):
        for received in self.inputs(got, t.FAIRLEAD_FORCE):
            answer = msgs.mooring_answer(received)
            self.answers[answer.target_step] = answer
        body = self.inputs(got, t.BODY_STATE)[-1]
        sample = self.core.fairlead_sample(k, body.measured_fairlead_position,
                                           body.measured_fairlead_velocity)
        produced = [msgs.fairlead_state_msg(self.schedule, sample)] if sample else []
        if not self.compare(k, t.FAIRLEAD_STATE, produced, got.get(t.FAIRLEAD_STATE, [])):
            return
        for target in self.core.needed_answers(k):
            if target not in self.answers:
                self._differ(k, t.FAIRLEAD_FORCE, '', None, None,
                             f'the host answer for target step {target} is not in the recording')
                return
            self.core.receive(self.answers.pop(target))
        command = msgs.force_command_msg(self.schedule, self.core.command(k))
        if self.compare(k, t.FORCE_COMMAND, [command], got.get(t.FORCE_COMMAND, [])):
            self.result.steps += 1


class _MooringCheck(_Check):
    def __init__(self, *args, workdir: Path):
        super().__init__(*args)
        self.core = Mooring.from_config(self.config, workdir)
        self.recorded_fault: dict[int, str] = {}

    def step(self, k, got):
        states = got.get(t.FAIRLEAD_STATE, [])
        faults = [e for e in got.get('events', []) if e.node == 'mooring' and e.kind == 'fault']
        if not states:
            return
        sample = msgs.fairlead_sample(self.inputs(got, t.FAIRLEAD_STATE)[-1])
        try:
            new = [self.core.start(sample)] if sample.exchange == 0 else []
            new.append(self.core.step(sample))
        except MooringError as exc:
            if faults:      # the run faulted here too (MoorDyn's text names local paths)
                self.result.steps += 1
                self.done = True
            else:
                self._differ(k, t.EVENT, '', None, str(exc),
                             f'MoorDyn faults on re-execution but did not in the run: {exc}')
            return
        if faults:
            self._differ(k, t.EVENT, '', faults[0].reason, None,
                         'the run recorded a mooring fault that re-execution does not raise')
            return
        produced = [msgs.fairlead_force_msg(self.schedule, a) for a in new]
        if self.compare(k, t.FAIRLEAD_FORCE, produced, got.get(t.FAIRLEAD_FORCE, [])):
            self.result.steps += 1

    def close(self):
        self.core.close()


class _ActuatorCheck(_Check):
    def __init__(self, *args):
        super().__init__(*args)
        self.core = Actuator.from_config(self.config)

    def step(self, k, got):
        cmd = self.inputs(got, t.FORCE_COMMAND)[-1]
        body = self.inputs(got, t.BODY_STATE)[-1]
        out = self.core.step(k, cmd.f_tot, body.fairlead_position, body.fairlead_velocity,
                             body.measured_fairlead_velocity, body.position[3:])
        if not (self.compare(k, t.ACTUATOR_STATE, [msgs.actuator_state_msg(self.schedule, out)],
                             got.get(t.ACTUATOR_STATE, []))
                and self.compare(k, t.BODY_WRENCH, [msgs.body_wrench_msg(self.schedule, out)],
                                 got.get(t.BODY_WRENCH, []))):
            return
        stops = [e for e in got.get('event_bytes', []) if e[0].node == 'actuator'
                 and e[0].kind == 'safe_stop']
        produced = [msgs.event_msg(self.schedule, k, 'actuator', 'safe_stop', out.safe_stop)] \
            if out.safe_stop else []
        if not self.compare(k, t.EVENT, produced, [b for _, b in stops]):
            return
        self.result.steps += 1
        if out.safe_stop:
            self.done = True


CHECKS = {'wec_body': _BodyCheck, 'rate_transition': _RateTransitionCheck,
          'mooring': _MooringCheck, 'actuator': _ActuatorCheck}


def verify(path: str | Path, nodes: Iterable[str] | None = None,
           overrides: Iterable[str | Path] = (), workdir: str | Path | None = None
           ) -> VerifyReport:
    """Re-execute `nodes` (default: every core the run had) on the recording's inputs.

    `overrides`: parameter files merged over the recorded configuration.  `workdir`: where
    MoorDyn may write its files (a temporary directory if None)."""
    rec = Recording(path)
    nodes = list(nodes) if nodes is not None else None
    for node in nodes or ():
        if node not in CORE_NODES:
            raise ValueError(f'--node {node!r}: not a node with a numerical core; choose from '
                             f'{", ".join(CORE_NODES)}')
    recorded = recorded_config(rec)
    config = recorded_config(rec, overrides) if overrides else recorded
    report = VerifyReport(rec.path, config_changes=config_differences(recorded, config))
    participants = config.sections[GLOBAL]['participants']
    have = {c.topic for c in rec.channels.values()}
    wanted = nodes or [n for n in CORE_NODES if n in participants]
    needed = sorted({n for node in wanted for n in INPUTS[node] + OUTPUTS[node]} | {t.EVENT})
    missing = [n for n in needed if n not in have]
    if missing:
        raise RecordingError(f'{rec.path}: cannot verify without topic(s) {", ".join(missing)}')
    types = {n: rec.message_type(n) for n in needed}
    with tempfile.TemporaryDirectory(prefix='rths_verify_moordyn_') as tmp:
        workdir = Path(workdir) if workdir else Path(tmp)
        checks = []
        for node in wanted:
            if node not in participants:
                report.results.append(NodeResult(node, skipped='not a participant of this run'))
                continue
            extra = {'workdir': workdir / node} if node == 'mooring' else {}
            checks.append(CHECKS[node](node, config, types, **extra))
        report.results += [c.result for c in checks]
        try:
            _run_checks(rec, checks, needed, types, report)
        finally:
            for c in checks:
                c.close()
    report.truncated = rec.truncated
    return report


class _Row:
    """One message of a topic decoded in bulk, read like rths_nodes.cdr.decode's result:
    fields as attributes, numbers as Python scalars, arrays as tuples."""

    __slots__ = ('_fields', '_row')

    def __init__(self, fields: dict[str, list], row: int):
        self._fields, self._row = fields, row

    def __getattr__(self, name: str):
        try:
            return self._fields[name][self._row]
        except KeyError:
            raise AttributeError(f'decoded message has no field {name!r}') from None


def _as_python(columns: dict[str, np.ndarray]) -> dict[str, list]:
    """Bulk-decoded columns as lists of Python scalars, and of tuples for array fields."""
    return {name: [tuple(v) for v in values.tolist()] if values.ndim > 1 else values.tolist()
            for name, values in columns.items()}


def _run_checks(rec, checks, needed, types, report) -> None:
    rec.load(needed)                         # one read, every input and output topic
    columns = {n: _as_python(rec.columns(n)) for n in needed if n != t.EVENT}
    expect = 0
    last_complete = None
    for k, messages in rec.steps(needed):
        if rec.truncated is not None:
            # the read has finished on a cut file: its incomplete tail is left out rather
            # than reported as a difference
            if last_complete is None:
                last_complete = rec.account.last_complete_step()
            if k > last_complete:
                return
        got: dict[str, Any] = {'decoded': {}}
        for m in messages:
            got.setdefault(m.topic, []).append(m.data)
            if m.topic in columns:
                got['decoded'].setdefault(m.topic, []).append(_Row(columns[m.topic], m.row))
        events = [cdr.decode(t.TOPICS[t.EVENT].type_name, b) for b in got.get(t.EVENT, [])]
        got['events'] = events
        got['event_bytes'] = list(zip(events, got.get(t.EVENT, [])))
        if k != expect:
            for c in checks:
                if not c.done:
                    c._differ(expect, '', '', None, None,
                              f'the recording has no messages for step {expect}')
            return
        expect = k + 1
        for c in checks:
            if not c.done:
                try:
                    c.step(k, got)
                except (ValueError, KeyError, IndexError) as exc:
                    c._differ(k, '', '', None, None, f're-execution stopped: {exc!r}')
        report.last_step = k
        if all(c.done for c in checks):
            return


__all__ = ['CORE_NODES', 'Difference', 'NodeResult', 'VerifyReport', 'config_differences',
           'first_field_difference', 'recorded_config', 'verify']
