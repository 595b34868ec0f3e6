"""The mooring layer against a published dynamic result: Lowe & Langley (OMAE 2006), a 170 m
flexible jumper whose fairlead moves sinusoidally (10 m, 27 s) along x, y or z; fairlead
tension digitised from the paper (data/lowe_langley_2006, MoorDyn's own test data).

This drives rths_nodes.mooring.Mooring exactly as the rate transition does: the fairlead's
start-of-step displacement and velocity each integration step, the force at the end back.
"""
import math

import numpy as np
import pytest

from rths_nodes.data_files import DATA_DIR
from rths_nodes.mooring import Mooring
from rths_nodes.rate_transition import FairleadSample
from rths_nodes.timing import Schedule

DATA = DATA_DIR / 'lowe_langley_2006'
AMPLITUDE, PERIOD, DT = 10.0, 27.0, 0.005   # [m], [s], integration step [s]


def smoothstep(u):
    u = min(max(u, 0.0), 1.0)
    return u ** 3 * (6 * u * u - 15 * u + 10)


def run_case(axis, tmp_path, duration):
    # scale 1, one control step per exchange of 5 ms: Δt_int = 0.005 s
    schedule = Schedule(dt_con_ns=5_000_000, exchange_every=1, host_latency_steps=0, scale=1.0)
    mooring = Mooring(DATA / 'line.txt', schedule, workdir=tmp_path)
    position = np.zeros(3)
    mooring.start(FairleadSample(0, 0, position.copy(), np.zeros(3)))
    times, tensions = [], []
    for j in range(int(round((duration + PERIOD) / DT))):
        t = j * DT
        end = t + DT
        target = smoothstep(end / PERIOD) * AMPLITUDE * math.sin(2 * math.pi * end / PERIOD)
        velocity = np.zeros(3)
        velocity[axis] = (target - position[axis]) / DT    # reach the target at the step's end
        answer = mooring.step(FairleadSample(j, j, position.copy(), velocity))
        position[axis] = target
        times.append(t + DT - PERIOD)                      # reference clock starts after ramp
        tensions.append(answer.tension / 1e3)
    mooring.close()
    return np.array(times), np.array(tensions)


@pytest.mark.parametrize('case, axis', [(1, 0), (2, 1), (3, 2)])
def test_fairlead_tension_matches_the_published_curve(case, axis, tmp_path):
    reference = np.loadtxt(DATA / f'case{case}.csv', delimiter=',')
    t, tension = run_case(axis, tmp_path, reference[-1, 0] + DT)
    ours = np.interp(reference[:, 0], t, tension)
    error = np.abs(ours - reference[:, 1])
    # MoorDyn's own acceptance for this case: 1 kN at every reference point
    # (measured here: max 0.53 / 0.33 / 0.81 kN, RMS 0.15 / 0.12 / 0.36 kN for cases 1-3)
    worst = int(np.argmax(error))
    assert error[worst] < 1.0, f'{error[worst]:.2f} kN off at t = {reference[worst, 0]} s'
    assert np.sqrt(np.mean(error ** 2)) < 0.5
