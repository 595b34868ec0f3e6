"""rths_nodes.metrics on hand-made signals whose delay, gain and noise are known."""
import numpy as np
import pytest
from scipy import signal as sps

from rths_nodes import metrics

DT = 0.002


def band_limited(n=20000, seed=0, f_max=2.0):
    """Random signal band-limited to f_max [Hz] (so it can be delayed by a fraction of a
    sample exactly, in the frequency domain)."""
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, DT)
    spec[f > f_max] = 0.0
    return spec, f, n


def delayed(spec, f, n, delay):
    return np.fft.irfft(spec * np.exp(-2j * np.pi * f * delay), n)


@pytest.mark.parametrize('delay', [0.0, 0.006, 0.00674, -0.0031])
def test_j1_returns_the_delay_between_samples(delay):
    spec, f, n = band_limited()
    r, y = delayed(spec, f, n, 0.0), delayed(spec, f, n, delay)
    assert metrics.time_delay(r, y, DT) == pytest.approx(delay, abs=0.02 * DT)


def test_j2_and_j3_of_a_pure_gain_are_the_gain_error():
    spec, f, n = band_limited()
    r = delayed(spec, f, n, 0.0)
    r -= r.mean()
    assert metrics.nrms_error(r, 1.05 * r) == pytest.approx(5.0, rel=1e-9)
    assert metrics.peak_error(r, 0.9 * r) == pytest.approx(10.0, rel=1e-9)


def test_j2_and_j3_measure_a_force_against_its_swing_not_its_pretension():
    spec, f, n = band_limited()
    swing = delayed(spec, f, n, 0.0)
    swing -= swing.mean()
    r = 230.0 + swing                       # a line force about its pretension [N]
    y = 230.0 + 1.05 * swing
    assert metrics.nrms_error(r, y) == pytest.approx(5.0, rel=1e-9)
    assert metrics.peak_error(r, y) == pytest.approx(5.0, rel=1e-9)


def test_j2_of_white_noise_is_its_rms_over_the_signals():
    spec, f, n = band_limited()
    r = delayed(spec, f, n, 0.0)
    noise = 0.03 * np.std(r) * np.random.default_rng(5).standard_normal(n)
    expected = 100 * np.sqrt(np.mean(noise ** 2) / np.var(r))
    assert metrics.nrms_error(r, r + noise) == pytest.approx(expected, rel=1e-9)
    assert metrics.time_delay(r, r + noise, DT) == pytest.approx(0.0, abs=0.05 * DT)


def test_the_tracking_indicator_grows_for_a_lag_and_falls_for_a_lead():
    t = np.arange(0, 10, DT)
    r = np.sin(2 * np.pi * t)
    lag, lead = np.sin(2 * np.pi * (t - 0.01)), np.sin(2 * np.pi * (t + 0.01))
    ti_lag, ti_lead = metrics.tracking_indicator(r, lag), metrics.tracking_indicator(r, lead)
    assert ti_lag[-1] > 0 > ti_lead[-1]
    # over one period y = sin(ωt − φ) against r = sin ωt encloses an ellipse of area π sin φ
    periods = 10
    assert ti_lag[-1] == pytest.approx(periods * np.pi * np.sin(2 * np.pi * 0.01), rel=1e-3)
    assert metrics.tracking_indicator(r, r)[-1] == pytest.approx(0.0, abs=1e-12)


def test_significant_response_and_spectrum_of_a_sine():
    t = np.arange(0, 64, DT)
    x = 2.0 * np.sin(2 * np.pi * 0.5 * t)
    assert metrics.significant_response(x) == pytest.approx(4 * 2.0 / np.sqrt(2), rel=1e-3)
    f, psd = metrics.spectrum(x, DT)
    assert f[np.argmax(psd)] == pytest.approx(0.5, abs=f[1])
    # Parseval: the PSD integrates to the variance
    assert np.trapezoid(psd, f) == pytest.approx(2.0, rel=0.02)


def test_tracking_gives_every_figure_with_its_unit():
    spec, f, n = band_limited()
    r = delayed(spec, f, n, 0.0)
    y = 1.02 * delayed(spec, f, n, 0.004)
    out = metrics.tracking(r, y, DT).as_dict()
    assert out['j1_delay_ms'] == pytest.approx(4.0, abs=0.05)
    assert out['j2_nrms_percent'] > 2.0 and out['j3_peak_percent'] > 2.0
    assert out['tracking_indicator_final'] > 0 and out['samples'] == n


@pytest.mark.parametrize('r, y, message', [
    (np.zeros(10), np.zeros(10), 'constant'),
    (np.full(10, 230.0), np.full(10, 231.0), 'constant'),
    (np.ones(10), np.ones(9), 'same length'),
    (np.array([1.0, np.nan, 2.0]), np.ones(3), 'finite'),
])
def test_bad_signals_are_refused_naming_the_problem(r, y, message):
    with pytest.raises(ValueError, match=message):
        metrics.nrms_error(r, y)


def test_a_filtered_signal_has_the_filters_group_delay():
    """Independent check: a first-order low-pass at 20 Hz delays a 0.2-2 Hz signal by about
    its group delay 1/(2π·20) s = 8.0 ms (within the band's spread)."""
    spec, f, n = band_limited(f_max=1.0)
    r = delayed(spec, f, n, 0.0)
    b, a = sps.bilinear([1.0], [1 / (2 * np.pi * 20), 1.0], fs=1 / DT)
    y = sps.lfilter(b, a, r)
    assert metrics.time_delay(r, y, DT) == pytest.approx(1 / (2 * np.pi * 20), rel=0.05)
