"""What a recording says about the run that made it (MCAP metadata records)."""
from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

from .config import RunConfig


def _version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return 'unknown'


def run_metadata(config: RunConfig, mode: str) -> dict[str, dict[str, str]]:
    """Metadata records: the merged configuration and the software that ran it."""
    g = config.sections['/**']
    return {
        'rths_run': {
            'mode': mode,
            'seed': str(g['seed']),
            'scale': repr(g['scale']),
            'dt_con_ns': str(g['dt_con_ns']),
            'exchange_every': str(g['exchange_every']),
            'host_latency_steps': str(g['host_latency_steps']),
            'config_sources': ';'.join(config.sources),
        },
        'rths_config': {'yaml': config.to_yaml()},
        'rths_software': {
            'rths_nodes': _version('rths_nodes'),
            'moordyn': _version('moordyn'),
            'rclpy': _version('ros-rclpy'),
            'python': platform.python_version(),
        },
    }
