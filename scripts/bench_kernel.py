#!/usr/bin/env python3
"""Speed benchmark (not a test): one prediction of the diagnosis's actuator kernel.

`actuator_mechanisms.simulate` over 10 s of a two-tone torque at 1 kHz on the fixed carriage
(Table-1 parameters, θ starting where the line carries the mean torque), for a few mechanism
sets, each at the substeps the diagnosis would use; beside it Eq. 3's own kernel
(`motor_model.simulate`, set-valued friction only), the floor a per-substep cost can reach.
Prints ms per prediction and ns per substep (best of 5, numba compilation excluded).

Last run (session 6, 2-core machine, after da95c7e): set-valued 1.52 ms (38 ns per substep),
Stribeck 2.37 ms, slack + Maxwell arm 1.52 ms, tanh law 26.1 ms (25 substeps, 105 ns each),
LuGre 4.64 ms (4 substeps, 116 ns each); Eq. 3's own kernel 0.13 ms (3.3 ns per substep).
Measured on a bench recording with fixed substeps, the kernel before da95c7e took 4.1, 54 and
151 ms (set-valued at 4, tanh at 25, LuGre at 64 substeps) where it now takes 1.6, 22 and
69 ms.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes import actuator_mechanisms as am  # noqa: E402
from rths_nodes import motor_model  # noqa: E402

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


def main() -> int:
    params = motor_model.MotorCableParams()
    p = params.as_array()
    t = np.arange(N) * DT
    tau = 26.0 + 1.5 * np.sin(2 * np.pi * 0.4 * t) + 1.0 * np.sin(2 * np.pi * 1.1 * t)
    z = np.zeros(N)
    theta0 = params.equilibrium_angle(26.0 / params.pulley_radius)
    speed = 0.01                  # the fixed carriage's creep [rad/s], as the family takes it
    print(f'{"mechanisms":32s} {"substeps":>8s} {"ms/prediction":>14s} {"ns/substep":>11s}')
    for name, mechanisms in SETS.items():
        m = am.mechanism_vector(mechanisms)
        n = am.substeps_from_rate(am.smooth_friction_rate(p, m, speed), DT, 4)
        s = best_of(am.simulate, tau, z, z, DT, n, p, m, theta0, 0.0, True)
        print(f'{name:32s} {n:8d} {s * 1e3:14.2f} {s / (N * n) * 1e9:11.1f}')
    s = best_of(motor_model.simulate, tau, z, DT, 4, p, theta0, 0.0)
    print(f'{"Eq. 3 kernel (motor_model)":32s} {4:8d} {s * 1e3:14.2f} {s / (N * 4) * 1e9:11.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
