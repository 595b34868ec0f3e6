"""Check a run's command line and configuration, then write the one parameter file every
node is started with (scripts/rths_launch.sh calls this before it starts any node).

    python -m rths_nodes.cli.launch [--config A.yaml]... --out RUN.mcap [--force] \
        [--duration S] [--seed N] [--mode lockstep|realtime] --logs RUN_logs/

Everything is checked before anything is written: a mistake is one line naming it (exit 2)
and leaves no file or folder behind.  On success RUN_logs/parameters.yaml holds the merged,
validated configuration.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import OneLineParser
from ..config import FILE_KEYS, ConfigError, load_config
from ..command_paths import OutputPathError, check_output_file, check_output_folder


def overrides_from(args) -> dict:
    overrides: dict = {}
    if args.duration is not None:
        overrides.setdefault('clock', {})['duration'] = args.duration
    if getattr(args, 'mode', None):
        overrides.setdefault('/**', {})['mode'] = args.mode
    if args.seed is not None:
        overrides.setdefault('/**', {})['seed'] = args.seed
    return overrides


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', action='append', default=None, metavar='YAML',
                        help='parameter file layered over config/default.yaml; repeat to '
                             'layer more (default: config/default.yaml alone)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='lab time to simulate [s] (default: clock.duration, 60 s)')
    parser.add_argument('--seed', type=int, metavar='N',
                        help='seed of the waves and the sensor noise (default: seed, 1)')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'),
                        help='lockstep: as fast as the machine allows, deterministic; '
                             'realtime: paced at 2 ms of wall time per step (default: mode, '
                             'lockstep)')
    parser.add_argument('--out', required=True, metavar='RUN.mcap', help='MCAP file to write')
    parser.add_argument('--force', action='store_true',
                        help='overwrite --out if it exists (default: refuse)')


def checked_run_config(args, prog: str):
    """The validated RunConfig of a run's arguments, or None after printing the one-line
    refusal (the option named when the command line, not a file, holds the mistake)."""
    if args.duration is not None and not args.duration > 0:
        print(f'{prog}: --duration must be > 0 s, got {args.duration:g}', file=sys.stderr)
        return None
    try:
        check_output_file(args.out, args.force)
        return load_config(args.config, overrides_from(args))
    except (ConfigError, OutputPathError) as exc:
        print(f'{prog}: refusing to start: {exc}', file=sys.stderr)
        return None


def main(argv=None) -> int:
    parser = OneLineParser(prog='rths_launch', description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument('--logs', required=True, metavar='DIR',
                        help='folder for the nodes\' logs and the merged parameter file')
    args = parser.parse_args(argv)
    config = checked_run_config(args, parser.prog)
    if config is None:
        return 2
    logs = Path(args.logs)
    try:
        check_output_folder(logs, force=True, option='logs of')
    except OutputPathError as exc:
        print(f'{parser.prog}: refusing to start: {exc}', file=sys.stderr)
        return 2
    # every file the nodes need, made absolute so they can be started from anywhere
    for node, keys in FILE_KEYS.items():
        for key in keys:
            config.sections[node][key] = str(config.resolve_path(config.sections[node][key]))
    params = logs / 'parameters.yaml'
    config.sections['recorder']['output'] = str(Path(args.out).resolve())
    config.sections['recorder']['run_config'] = str(params.resolve())
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)
    params.write_text(config.to_yaml())
    return 0


if __name__ == '__main__':
    sys.exit(main())
