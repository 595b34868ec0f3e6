"""Noise floor that survives fast dynamics (issue 9, point 3): two estimates, a warning when
they disagree, never the second difference alone."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from rths_nodes.diagnosis import locate

FS = 1000.0               # sampling rate [Hz]


def _second_difference_mad(y: np.ndarray) -> float:
    """The floor used before: 1.4826·MAD of y[n] − (y[n−1] + y[n+1])/2, over √1.5."""
    d = y[1:-1] - 0.5 * (y[:-2] + y[2:])
    return 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(1.5)


def _oscillator(n: int, seed: int) -> np.ndarray:
    """Position [m] of a lightly damped oscillator (f_n = FS/10 = 100 Hz, ζ = 0.02, exact ZOH
    discretisation by scipy) driven by white noise low-passed at 150 Hz."""
    wn = 2 * np.pi * FS / 10
    A, B, C, D = signal.tf2ss([wn ** 2], [1.0, 2 * 0.02 * wn, wn ** 2])
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), 1 / FS, method='zoh')
    u = signal.sosfilt(signal.butter(4, 150.0, fs=FS, output='sos'),
                       np.random.default_rng(seed).standard_normal(n))
    _, y, _ = signal.dlsim((Ad, Bd, Cd, Dd, 1 / FS), u)
    return y.ravel()


def test_floor_of_a_lightly_damped_oscillator_at_a_tenth_of_the_sampling_rate():
    """Known white noise (2 % of the response's standard deviation) on the oscillator's output.
    Measured (seed 1, 20000 samples): the second-difference MAD is 7.8× the true σ (before);
    the spectrum above the dynamics gives 1.01× and the high-order smooth fit 1.02× (after)."""
    y = _oscillator(20000, seed=1)
    truth = 0.02 * float(np.std(y))
    measured = y + truth * np.random.default_rng(2).standard_normal(y.size)
    old = _second_difference_mad(measured)
    assert old > 3.0 * truth                      # the old floor counted signal as noise
    floor = locate.estimate_floor(measured, None)
    assert len(floor.estimates) == 2 and 'second difference' not in floor.method
    for name, sigma in floor.estimates.items():
        assert abs(sigma / truth - 1.0) < 0.2, (name, sigma / truth)
    assert abs(floor.sigma / truth - 1.0) < 0.2
    assert floor.warning == ''


def test_repeated_periods_leave_out_the_transient_and_agree_with_the_non_excited_lines():
    """A periodic multisine (lines 1…6 of a 2000-sample period, 4 periods) through the same
    oscillator with a start-up transient: the period spread without the first period and the
    non-excited lines of the period average both give σ within 10 %."""
    rng = np.random.default_rng(5)
    L, P = 2000, 4
    k = np.arange(1, 7)
    t = np.arange(L)
    period = np.sum(np.sin(2 * np.pi * k[:, None] * t / L + rng.uniform(0, 6, k.size)[:, None]),
                    axis=0)
    u = np.tile(period, P)
    y = signal.lfilter([0.05], [1.0, -0.95], u)                    # transient from rest
    y[:200] += np.linspace(3.0, 0.0, 200)                          # and a settling offset
    sigma = 0.01
    measured = y + sigma * rng.standard_normal(y.size)
    per = locate.detect_period(u)
    assert per is not None and per.length == L and per.periods == P
    floor = locate.estimate_floor(measured, per, u)
    assert 'repeated periods (3 ×' in floor.method
    assert set(floor.estimates) == {floor.method, 'non-excited lines of the period average'}
    for value in floor.estimates.values():
        assert abs(value / sigma - 1.0) < 0.1


def test_disagreeing_estimates_are_reported_with_a_warning():
    """Noise that is not white (low-passed at FS/20): the period spread sees all of it, the
    non-excited lines above the harmonics see almost none: the estimates differ > 2×."""
    rng = np.random.default_rng(7)
    L, P = 2000, 3
    period = np.sin(2 * np.pi * 3 * np.arange(L) / L)
    u = np.tile(period, P)
    noise = signal.sosfiltfilt(signal.butter(4, FS / 20, fs=FS, output='sos'),
                               rng.standard_normal(u.size))
    floor = locate.estimate_floor(u + noise, locate.detect_period(u), u)
    values = sorted(floor.estimates.values())
    assert values[-1] > 2.0 * values[0]
    assert 'disagree' in floor.warning and floor.method in floor.warning


def test_a_wide_ranging_encoder_is_still_seen_as_quantised():
    """A moving carriage sweeps θ over more distinct encoder counts than there are samples
    (here 0.25 rad at 2^20 counts per revolution in 10 000 samples): still a grid, so its
    floor is step/√12, never the zero spread of exactly repeating counts (which gave a floor
    of 1e-300 and an overflowing residual on every moving-carriage recording)."""
    step = 2 * np.pi / 2 ** 20
    t = np.arange(10_000) * 1e-3
    theta = np.round(0.125 * np.sin(2 * np.pi * 0.2 * t) / step) * step
    assert locate.quantisation_step(theta) == pytest.approx(step, rel=1e-6)
    assert locate.quantisation_step(theta + 1e-9 * np.random.default_rng(0).standard_normal(
        t.size)) == 0.0
