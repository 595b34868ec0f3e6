#!/usr/bin/env python3
"""Speed benchmark (not a test): one prediction of the diagnosis's actuator kernel.

`actuator_mechanisms.simulate` over 10 s of a two-tone torque at 1 kHz on the fixed carriage
(Table-1 parameters, θ starting where the line carries the mean torque), for a few mechanism
sets, each at the substeps the diagnosis would use; beside it Eq. 3's own kernel
(`motor_model.simulate`, set-valued friction only), the floor a per-substep cost can reach.
Prints ms per prediction and ns per substep (best of 5, numba compilation excluded).

Last run (session 16, 2-core shared machine, explicit terms at the substep's midpoint):
set-valued 0.95 ms (24 ns per substep), Stribeck 4.73 ms (11 substeps, 43 ns each: a
predictor substep for the level), slack + Maxwell arm 0.99 ms, tanh law 28.6 ms (25
substeps, 114 ns each), LuGre 6.98 ms (4 substeps, 174 ns each); Eq. 3's own kernel 0.15 ms
(3.8 ns per substep).  Session 6, before the midpoint terms: 1.52, 2.37, 1.52, 26.1 and
4.64 ms; the kernel before da95c7e took 4.1, 54 and 151 ms (set-valued at 4, tanh at 25,
LuGre at 64 substeps).

`--convergence`: how far each strong mechanism of the concealed-effects sweep, simulated at
the diagnosis's automatic substeps (`families.actuator.auto_substeps`) and at twice them,
departs from the same simulation at 1024 substeps, over the sweep's 3-period excitation,
in units of the bench's noise (0.5 N, 2 µrad).  Measured in session 16: before the explicit
terms were taken at the substep's midpoint, the Maxwell arm on the moving carriage was off by
3.3 θ-σ at its 4 substeps, the strong Stribeck step on the fixed carriage by 8.1 θ-σ at 11
(first order: halving h halved it), and the strong cable damping on the moving carriage by
0.57 f-σ at 4 (the taut line's 6964 1/s pole unresolved).  Now: 0.020 θ-σ (4 substeps),
0.068 θ-σ (22; 0.358 at 11, see `actuator_mechanisms.STRIBECK_KAPPA`) and 0.048 f-σ (14);
every other strong mechanism is within 0.09 of the noise.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes import actuator_mechanisms as am  # noqa: E402
from rths_nodes import motor_model  # noqa: E402
from rths_nodes.diagnosis.families.actuator import auto_substeps  # noqa: E402

DT, N = 1e-3, 10_000
SETS = {
    'set-valued (no mechanism)': {},
    'Stribeck 1 N m at 0.02 rad/s': {'stribeck_friction': {'tau_s': 1.0, 'v_s': 0.02}},
    'slack + Maxwell arm': {'slack': {'length': 5e-4},
                            'cable_viscoelastic': {'k2': 1e5, 'tau_v': 0.05}},
    'tanh law, 2 mrad/s': {'regularised_friction': {'speed': 2e-3}},
    'LuGre, sigma0 2e4': {'presliding_friction': {'stiffness': 2e4, 'damping': 5.0}},
}


def best_of(f, *args, repeat: int = 5) -> float:
    """Shortest wall time [s] of f(*args) over `repeat` calls, after one warm-up call."""
    f(*args)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(*args)
        times.append(time.perf_counter() - t0)
    return min(times)


def convergence() -> None:
    """Print the departure table described in the module docstring."""
    from rths_nodes.diagnosis.concealed import DT as BENCH_DT, MAGNITUDES, NOISE, excitation
    params = motor_model.MotorCableParams()
    p = params.as_array()
    print(f'{"mechanism (strong)":22s} {"carriage":8s} {"auto":>4s} '
          f'{"f/σ":>7s} {"θ/σ":>7s} {"2×auto":>6s} {"f/σ":>7s} {"θ/σ":>7s}')
    for moving in (False, True):
        tau, z = excitation(3, np.random.default_rng(7), moving)
        z_dot = np.gradient(z, BENCH_DT)
        theta0 = -z[0] / params.pulley_radius
        for mech, (_, strong, where) in MAGNITUDES.items():
            if ('moving' if moving else 'fixed') not in where:
                continue
            m = am.mechanism_vector({mech: strong})
            ref = am.simulate(tau, z, z_dot, BENCH_DT, 1024, p, m, theta0, 0.0, True)
            n = auto_substeps(p, m, BENCH_DT, z_dot, moving)
            row = f'{mech:22s} {"moving" if moving else "fixed":8s}'
            for substeps in (n, 2 * n):
                sim = am.simulate(tau, z, z_dot, BENCH_DT, substeps, p, m, theta0, 0.0, True)
                f = np.sqrt(np.mean((sim[2] - ref[2]) ** 2)) / NOISE['f_out']
                th = np.sqrt(np.mean((sim[0] - ref[0]) ** 2)) / NOISE['theta']
                row += f' {substeps:{4 if substeps == n else 6}d} {f:7.3f} {th:7.3f}'
            print(row)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--convergence', action='store_true',
                        help='print the departure from a converged simulation instead')
    if parser.parse_args().convergence:
        convergence()
        return 0
    params = motor_model.MotorCableParams()
    p = params.as_array()
    t = np.arange(N) * DT
    tau = 26.0 + 1.5 * np.sin(2 * np.pi * 0.4 * t) + 1.0 * np.sin(2 * np.pi * 1.1 * t)
    z = np.zeros(N)
    theta0 = params.equilibrium_angle(26.0 / params.pulley_radius)
    print(f'{"mechanisms":32s} {"substeps":>8s} {"ms/prediction":>14s} {"ns/substep":>11s}')
    for name, mechanisms in SETS.items():
        m = am.mechanism_vector(mechanisms)
        n = auto_substeps(p, m, DT, z, False)     # the substeps the diagnosis would use
        s = best_of(am.simulate, tau, z, z, DT, n, p, m, theta0, 0.0, True)
        print(f'{name:32s} {n:8d} {s * 1e3:14.2f} {s / (N * n) * 1e9:11.1f}')
    s = best_of(motor_model.simulate, tau, z, DT, 4, p, theta0, 0.0)
    print(f'{"Eq. 3 kernel (motor_model)":32s} {4:8d} {s * 1e3:14.2f} {s / (N * 4) * 1e9:11.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
