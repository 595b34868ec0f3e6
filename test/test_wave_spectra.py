"""Sea states as WEC-Sim's users set them (issue 11, point 3), against the spectra's moments.

IEC TS 62600-2 / DNV-RP-C205 facts used as the independent references: Hs = 4√m0; for
Pierson–Moskowitz the energy period T_e = 2π m₋₁/m0 = (5/4)^(−1/4) Γ(5/4) T_p = 0.857 T_p and
the mean period T_m01 = 2π m0/m1 = (5/4)^(−1/4)/Γ(3/4) T_p = 0.772 T_p (m_n ∝ Γ(1 − n/4)),
JONSWAP γ = 3.3: T_e ≈ 0.90 T_p; the peak of S at ω_p = 2π/T_p.
"""
import math

import numpy as np
import pytest

from conftest import config_with
from rths_nodes.body import WecBody
from rths_nodes.waves import (WaveComponents, jonswap, pierson_moskowitz, sea_from_params,
                              spectral_moment)

HS, TP = 0.0833, 2.309                        # the default sea, lab scale [m, s]
W = np.linspace(0.05, 60.0, 200_000)


def test_pierson_moskowitz_moments_and_peak():
    s = pierson_moskowitz(W, HS, TP)
    m0, m1, m_1 = (spectral_moment(W, s, n) for n in (0, 1, -1))
    assert 4 * math.sqrt(m0) == pytest.approx(HS, rel=1e-3)
    wp = 2 * math.pi / TP
    assert W[np.argmax(s)] == pytest.approx(wp, rel=1e-3)
    te = 2 * math.pi * m_1 / m0
    tm01 = 2 * math.pi * m0 / m1
    assert te / TP == pytest.approx(math.gamma(1.25) * 1.25 ** -0.25, rel=2e-3)   # 0.8572
    assert tm01 / TP == pytest.approx(1.25 ** -0.25 / math.gamma(0.75), rel=2e-3)  # 0.7718


def test_jonswap_energy_period_and_peak():
    s = jonswap(W, HS, TP, 3.3)
    m0, m_1 = spectral_moment(W, s, 0), spectral_moment(W, s, -1)
    assert 4 * math.sqrt(m0) == pytest.approx(HS, rel=1e-3)
    assert W[np.argmax(s)] == pytest.approx(2 * math.pi / TP, rel=1e-3)
    assert 2 * math.pi * m_1 / m0 / TP == pytest.approx(0.90, abs=0.01)
    # the IEC normalisation C(γ) = 1 − 0.287 ln γ against the exact one, within 1 %
    pm = pierson_moskowitz(W, HS, TP)
    ratio = np.max(s) / (np.max(pm) * 3.3)
    assert ratio == pytest.approx(1 - 0.287 * math.log(3.3), rel=0.01)


@pytest.mark.parametrize('method', ['equal_spacing', 'equal_energy'])
@pytest.mark.parametrize('spectrum', ['jonswap', 'pierson_moskowitz'])
def test_components_carry_the_significant_height(spectrum, method):
    params = {'waves.spectrum': spectrum, 'waves.significant_height': HS,
              'waves.peak_period': TP, 'waves.gamma': 3.3, 'waves.components': 200,
              'waves.min_frequency': 0.5, 'waves.max_frequency': 30.0,
              'waves.discretisation': method}
    sea = sea_from_params(params, np.random.default_rng(3))
    hs = 4 * math.sqrt(np.sum(sea.amplitude ** 2) / 2)
    assert hs == pytest.approx(HS, rel=0.01)
    assert np.all((sea.omega > 0.5) & (sea.omega < 30.0))
    if method == 'equal_energy':
        assert np.ptp(sea.amplitude) == 0.0
        # components crowd where the energy is: the share of them within ±20 % of the peak
        # is the share of m0 there (to one component)
        wp = 2 * math.pi / TP
        near = (W > 0.8 * wp) & (W < 1.2 * wp)
        density = (jonswap(W, HS, TP, 3.3) if spectrum == 'jonswap'
                   else pierson_moskowitz(W, HS, TP))
        band = (W > 0.5) & (W < 30.0)
        share = np.trapezoid(density * near, W) / np.trapezoid(density * band, W)
        assert np.mean(np.abs(sea.omega / wp - 1) < 0.2) == pytest.approx(share, abs=1 / 200)
    same = sea_from_params(params, np.random.default_rng(3))
    other = sea_from_params(params, np.random.default_rng(4))
    assert np.array_equal(same.phase, sea.phase) and not np.array_equal(other.phase, sea.phase)


def test_regular_wave_height_and_period():
    sea = WaveComponents.regular(0.05, 1.5)
    t = np.linspace(0, 1.5, 3001)
    eta = [sea.elevation(x) for x in t]
    assert max(eta) - min(eta) == pytest.approx(0.05, rel=1e-6)
    assert sea.omega[0] == pytest.approx(2 * math.pi / 1.5)


def test_elevation_record_is_reproduced_at_its_samples():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 40.0, 0.05)
    eta = sum(a * np.cos(2 * math.pi * k / 40.0 * t + p) for a, k, p in
              zip(rng.uniform(0.001, 0.01, 30), range(10, 40), rng.uniform(0, 6.28, 30)))
    sea = WaveComponents.from_elevation(t, eta, 0.0, 1e9)
    rebuilt = np.array([sea.elevation(x) for x in t])
    assert np.abs(rebuilt - eta).max() < 1e-9


def test_full_scale_sea_is_converted_by_froude(tmp_path):
    """Hs 1 m, Tp 8 s at full scale is the default lab sea (0.0833 m, 2.309 s) at 1:12, the
    ramp time too; an elevation record at full scale likewise."""
    full = config_with(wec_body={'waves.scale': 'full', 'waves.significant_height': 1.0,
                                 'waves.peak_period': 8.0, 'waves.min_frequency': 1.0 / 12 ** .5,
                                 'waves.max_frequency': 10.0 / 12 ** .5})
    lab = config_with(wec_body={'waves.significant_height': 1.0 / 12,
                                'waves.peak_period': 8.0 / 12 ** .5})
    a, b = WecBody.from_config(full).excitation, WecBody.from_config(lab).excitation
    assert a.ramp_time == pytest.approx(b.ramp_time / 12 ** .5)     # 5 s full = 1.44 s lab
    a, b = a.sea, b.sea
    assert np.allclose(a.omega, b.omega, rtol=1e-12) and np.allclose(a.amplitude, b.amplitude)
    t = np.arange(0.0, 60.0, 0.5)                                  # full scale
    record = tmp_path / 'eta.csv'
    np.savetxt(record, np.column_stack([t, 0.6 * np.cos(2 * math.pi * t / 10.0)]),
               delimiter=',', header='time,elevation', comments='')
    cfg = config_with(wec_body={'waves.spectrum': 'elevation_file', 'waves.scale': 'full',
                                'waves.elevation_file': str(record),
                                'waves.min_frequency': 0.1, 'waves.max_frequency': 3.0})
    sea = WecBody.from_config(cfg).excitation.sea
    k = np.argmax(sea.amplitude)
    assert sea.amplitude[k] == pytest.approx(0.6 / 12, rel=1e-9)
    assert sea.omega[k] == pytest.approx(2 * math.pi / (10.0 / 12 ** .5), rel=1e-9)


def test_default_sea_is_unchanged():
    """The default JONSWAP sea keeps today's components bit for bit (recordings stay
    comparable): drawn by WaveComponents.irregular with the same generator."""
    cfg = config_with()
    body = WecBody.from_config(cfg)
    p = cfg.node('wec_body')
    seeds = np.random.SeedSequence(p['seed']).spawn(2)
    rng = np.random.Generator(np.random.PCG64(seeds[0]))
    direct = WaveComponents.irregular(p['waves.significant_height'], p['waves.peak_period'],
                                      p['waves.gamma'], p['waves.components'],
                                      p['waves.min_frequency'], p['waves.max_frequency'], rng)
    assert np.array_equal(body.excitation.sea.phase, direct.phase)
    assert np.array_equal(body.excitation.sea.amplitude, direct.amplitude)


@pytest.mark.parametrize('key,value,message', [
    ('waves.spectrum', 'bretschneider', "wec_body.waves.spectrum = 'bretschneider' must be"),
    ('waves.discretisation', 'random', "wec_body.waves.discretisation = 'random' must be"),
    ('waves.scale', 'model', "wec_body.waves.scale = 'model' must be 'lab' or 'full'"),
])
def test_bad_wave_keys_are_named(key, value, message):
    from rths_nodes.config import ConfigError
    with pytest.raises(ConfigError, match=message.replace('.', r'\.')) as e:
        config_with(wec_body={key: value})
    assert '\n' not in str(e.value)


def test_elevation_spectrum_needs_its_file():
    from rths_nodes.config import ConfigError
    with pytest.raises(ConfigError, match=r'wec_body\.waves\.elevation_file = .*no such file'):
        config_with(wec_body={'waves.spectrum': 'elevation_file',
                              'waves.elevation_file': 'nowhere.csv'})
    with pytest.raises(ConfigError, match=r'wec_body\.waves\.elevation_file'):
        config_with(wec_body={'waves.spectrum': 'elevation_file'})
