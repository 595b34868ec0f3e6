"""Validate a run's configuration and write the one parameter file every node is started
with (used by scripts/rths_launch.sh before it starts any node).

    python -m rths_nodes.launch_prep --config A.yaml [--config B.yaml] --out RUN.mcap \
        [--duration S] [--seed N] [--mode lockstep|realtime] --write MERGED.yaml
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import FILE_KEYS, ConfigError, load_config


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
                        help='parameter file; repeat to layer (default: config/default.yaml)')
    parser.add_argument('--duration', type=float, help='lab time to simulate [s]')
    parser.add_argument('--seed', type=int, help='waves and noise seed')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'))
    parser.add_argument('--out', required=True, help='MCAP file to write')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument('--write', required=True, help='merged parameter file to write')
    args = parser.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        print(f'rths: --duration must be > 0, got {args.duration}', file=sys.stderr)
        return 2
    try:
        config = load_config(args.config, overrides_from(args))
    except ConfigError as exc:
        print(f'rths: refusing to start: {exc}', file=sys.stderr)
        return 2
    # every file the nodes need, made absolute so they can be started from anywhere
    for node, keys in FILE_KEYS.items():
        for key in keys:
            config.sections[node][key] = str(config.resolve_path(config.sections[node][key]))
    config.sections['recorder']['output'] = str(Path(args.out).resolve())
    config.sections['recorder']['run_config'] = str(Path(args.write).resolve())
    Path(args.write).parent.mkdir(parents=True, exist_ok=True)
    Path(args.write).write_text(config.to_yaml())
    return 0


if __name__ == '__main__':
    sys.exit(main())
