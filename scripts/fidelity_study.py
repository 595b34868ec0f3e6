#!/usr/bin/env python3
"""What each part of the hybrid loop does to its accuracy: one engine run per variant of the
default case, each against the same reference solution (rths reference), in one table.

    .venv/bin/python scripts/fidelity_study.py [--duration 20] [--out runs/fidelity] [--realtime]

Variants switch one element of the loop off (or change it) at a time: the motion tracker's
sensor noise and its filter (moving average + low-pass, a delay of about 10 ms), the host
latency, the exchange period N, the load-cell noise, the force controller's gain, and all of
them at once, and the compensation the loop offers (higher force-feedback gains, the tracked
velocity extrapolated over the tracker's delay in the actuator and the tracked motion in what
the host sees, feed-forward through the whole actuator model), alone and together as the lab
settings of config/compensated.yaml. Columns: force tracking (true line force against the
command, J1 [ms], J2, J3 [%]) and the run against the reference (heave J2, J3, surge and
pitch J2, tension J2, J3 [%], and the difference of the tension's significant value 4σ [%]).
Then the default and the compensated loop in a severe sea (Hs 2 m). About 1 s of CPU per
10 s of lab time per row.  With --realtime, the default and the lab settings again as the
composed graph paced at 2 ms of wall time (`rths_launch.sh --composed --mode realtime`),
where the host latency is what the machine gives, with the late steps and overruns it
counted.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rths_nodes.command_paths import PROJECT_ROOT  # noqa: E402
from rths_nodes.config import load_config, read_parameter_file  # noqa: E402
from rths_nodes.engine import Engine  # noqa: E402
from rths_nodes.reference import ReferenceSolution  # noqa: E402
from rths_nodes.run_metrics import accuracy  # noqa: E402

TRACKER_NOISE = ('position_noise', 'angle_noise', 'velocity_noise', 'angular_velocity_noise')
NO_SENSOR_NOISE = {f'sensor.{k}': 0.0 for k in TRACKER_NOISE}


def tracker_noise(scale: float) -> dict:
    """The motion tracker's four noise levels times `scale` (wec_body keys)."""
    body = load_config().node('wec_body')
    return {f'sensor.{k}': scale * body[f'sensor.{k}'] for k in TRACKER_NOISE}
NO_FILTER = {'sensor.moving_average_window': 1, 'sensor.lowpass_cutoff': 1.0e4}
IDEAL_HOST = {'host_latency_steps': 0, 'exchange_every': 1}
LAB = read_parameter_file(PROJECT_ROOT / 'config' / 'compensated.yaml')   # what a lab picks


def lab(**more):
    """The lab settings (config/compensated.yaml) with more node sections layered on top."""
    merged = {node: dict(keys) for node, keys in LAB.items()}
    for node, keys in more.items():
        merged.setdefault(node, {}).update(keys)
    return merged


def tracker_at_20_hz(**actuator) -> dict:
    """The lab settings with the tracker's low-pass at its default 20 Hz and both leads at
    that filter's 10 ms delay (the lab settings before 2026-12-15), more actuator keys on top."""
    return lab(wec_body={'sensor.lowpass_cutoff': 20.0},
               actuator={'controller.velocity_lead': 0.010, **actuator},
               rate_transition={'motion_lead': 0.010})


VARIANTS = {
    'default': {},
    'no sensor noise': {'wec_body': NO_SENSOR_NOISE},
    'no tracking filter': {'wec_body': NO_FILTER},
    'no noise, no filter': {'wec_body': {**NO_SENSOR_NOISE, **NO_FILTER}},
    'predictor order 1': {'rate_transition': {'predictor_order': 1}},
    'predictor order 3': {'rate_transition': {'predictor_order': 3}},
    'host latency 0': {'/**': {'host_latency_steps': 0}},
    'host latency 4 (N - 1)': {'/**': {'host_latency_steps': 4}},
    'host latency 7 (> N)': {'/**': {'host_latency_steps': 7}},
    'N = 1, latency 0': {'/**': IDEAL_HOST},
    'no load-cell noise': {'actuator': {'load_cell_noise': 0.0}},
    'feedback gain 8': {'actuator': {'controller.feedback_gain': 8.0}},
    'velocity lead 10 ms': {'actuator': {'controller.velocity_lead': 0.010}},
    'gain 8 + lead 10 ms': {'actuator': {'controller.feedback_gain': 8.0,
                                         'controller.velocity_lead': 0.010}},
    'integral gain 160': {'actuator': {'controller.integral_gain': 160.0}},
    'motion lead 10 ms': {'rate_transition': {'motion_lead': 0.010}},
    'model feed-forward': {'actuator': {'controller.model_feedforward': True}},
    'lab settings': lab(),
    'lab + model feed-forward': lab(actuator={'controller.model_feedforward': True}),
    'lab, no load-cell noise': lab(actuator={'load_cell_noise': 0.0}),
    'lab, no load-cell noise, tracker noise x0.5': lab(actuator={'load_cell_noise': 0.0},
                                                      wec_body=tracker_noise(0.5)),
    'lab, no noise at all': lab(actuator={'load_cell_noise': 0.0}, wec_body=NO_SENSOR_NOISE),
    'lab, tracker at 20 Hz, leads 10 ms': tracker_at_20_hz(),
    'the same, no load-cell noise': tracker_at_20_hz(load_cell_noise=0.0),
    'lab, pulley 17.3 m deep': lab(actuator={'pulley_position': [0.0, 0.0, -17.3]}),
    'lab, ideal tracker, no leads': lab(wec_body={**NO_SENSOR_NOISE, **NO_FILTER},
                                        actuator={'load_cell_noise': 0.0,
                                                  'controller.velocity_lead': 0.0},
                                        rate_transition={'motion_lead': 0.0}),
    'all of the above ideal': {'wec_body': {**NO_SENSOR_NOISE, **NO_FILTER}, '/**': IDEAL_HOST,
                               'actuator': {'load_cell_noise': 0.0,
                                            'controller.feedback_gain': 8.0}},
}


# the second sea: Hs 2 m, Tp 8 s at full scale (where this body pitches past 30 degrees)
SEVERE_SEA = {'wec_body': {'waves.significant_height': 0.1667}}
SEVERE_VARIANTS = ('default', 'feedback gain 8', 'gain 8 + lead 10 ms', 'lab settings')


def study(sea: dict, names, out: Path, duration: float, tag: str) -> None:
    """One table: each variant of `names` in sea `sea`, against that sea's reference."""
    base = {'clock': {'duration': duration}}
    for node, keys in sea.items():
        base.setdefault(node, {}).update(keys)
    reference = out / f'reference{tag}.mcap'
    reference.unlink(missing_ok=True)
    ReferenceSolution(load_config(overrides=base), reference, 1, out / f'md_ref{tag}').run()
    print(f'{"variant":<44} {"force J1 ms":>11} {"force J2 %":>10} {"force J3 %":>10} '
          f'{"heave J2 %":>10} {"heave J3 %":>10} {"surge J2 %":>10} {"pitch J2 %":>10} '
          f'{"tension J2 %":>12} {"tension J3 %":>12} {"tension 4σ %":>12}')
    for i, name in enumerate(names):
        overrides = {k: dict(v) for k, v in base.items()}
        for node, keys in VARIANTS[name].items():
            overrides.setdefault(node, {}).update(keys)
        path = out / f'variant{tag}{i}.mcap'
        path.unlink(missing_ok=True)
        Engine(load_config(overrides=overrides), path, out / f'md{tag}{i}').run()
        r = accuracy(path, reference)
        force, ref = r['force_tracking']['true'], r['against_reference']
        print(f'{name:<44} {force["j1_delay_ms"]:>11.2f} {force["j2_nrms_percent"]:>10.2f} '
              f'{force["j3_peak_percent"]:>10.2f} '
              f'{ref["heave"]["j2_nrms_percent"]:>10.2f} {ref["heave"]["j3_peak_percent"]:>10.2f} '
              f'{ref["surge"]["j2_nrms_percent"]:>10.2f} '
              f'{ref["pitch"]["j2_nrms_percent"]:>10.2f} '
              f'{ref["tension_full"]["j2_nrms_percent"]:>12.2f} '
              f'{ref["tension_full"]["j3_peak_percent"]:>12.2f} '
              f'{ref["tension_full"]["significant_difference_percent"]:>+12.2f}', flush=True)


def realtime(names, out: Path, duration: float) -> None:
    """The variants `names` as the composed graph in real time, against the default sea's
    reference (written by `study` first)."""
    print(f'{"variant":<44} {"force J1 ms":>11} {"force J2 %":>10} {"heave J2 %":>10} '
          f'{"tension J2 %":>12} {"late steps":>10} {"overruns":>8}')
    for i, name in enumerate(names):
        layer = out / f'realtime{i}.yaml'
        overrides = {'clock': {'duration': duration}, **VARIANTS[name]}
        layer.write_text(load_config(overrides=overrides).to_yaml())
        path = out / f'realtime{i}.mcap'
        done = subprocess.run(['bash', str(PROJECT_ROOT / 'scripts' / 'rths_launch.sh'),
                               '--composed', '--mode', 'realtime', '--config', str(layer),
                               '--out', str(path), '--force'], capture_output=True, text=True)
        if done.returncode != 0:
            print(f'{name:<44} failed: {done.stderr.strip().splitlines()[-1:]}', flush=True)
            continue
        r = accuracy(path, out / 'reference.mcap')
        force, ref, host = r['force_tracking']['true'], r['against_reference'], r['host']
        print(f'{name:<44} {force["j1_delay_ms"]:>11.2f} {force["j2_nrms_percent"]:>10.2f} '
              f'{ref["heave"]["j2_nrms_percent"]:>10.2f} '
              f'{ref["tension_full"]["j2_nrms_percent"]:>12.2f} '
              f'{host.get("host_late_steps", 0):>10d} {host.get("overruns", 0):>8d}', flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=20.0, help='lab time per run [s]')
    parser.add_argument('--out', default='runs/fidelity', help='folder for the recordings')
    parser.add_argument('--realtime', action='store_true',
                        help='also run the default and the lab settings in real time')
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    print('Sea Hs 1 m, Tp 8 s (the default):')
    study({}, list(VARIANTS), out, args.duration, '')
    print('\nSea Hs 2 m, Tp 8 s:')
    study(SEVERE_SEA, SEVERE_VARIANTS, out, args.duration, '_severe')
    if args.realtime:
        print('\nReal time (composed graph, 2 ms slots; Hs 1 m):')
        realtime(('default', 'lab settings'), out, args.duration)
    print(f'({len(VARIANTS) + len(SEVERE_VARIANTS)} runs of {args.duration:g} s in '
          f'{time.perf_counter() - start:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
